# pfavatar configuration. Every option, its default, and what it does.
# Resolution per subject and stage: <stage section> <- profiles.<profile>.<stage> <- subjects.<s>.overrides.<stage>.
# Validated at workflow load: an unknown key or a bad value stops with a message naming it.

subjects:
  demo:
    album: data/synth/demo/images   # album folder, relative to the repository root (default data/<subject>/images)
    class_word: woman               # the class noun in captions and prior prompts
    attributes: []                  # extra caption words, e.g. ["red jacket", "long black hair"]
    profile: demo                   # a profile below: small, fast settings
    overrides: {}                   # per-stage overrides for this subject, e.g. {pose: {min_visibility: 0.6}}

profiles:
  demo: {}

# ---- stage 1 preprocessing (issue 2) ----
ingest: {}
segment: {}
pose: {}
crops: {}
captions: {}

# ---- body model, cameras, synthetic albums (issue 3) ----
# SECTION body

# ---- ControlBooth (issue 4) ----
# SECTION controlbooth

# ---- NeRF (issue 5) ----
# SECTION nerf

# ---- BoothAvatar and outputs (issue 6) ----
# SECTION boothavatar
