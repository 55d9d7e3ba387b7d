# pfavatar configuration. Every option, its default, and what it does.
# Resolution per subject and stage: <stage section> <- profiles.<profile>.<stage> <- subjects.<s>.overrides.<stage>.
# Validated at workflow load: an unknown key or a bad value stops with a message naming it.

subjects:
  demo:
    album: "{results}/data/synth/demo/images"  # album folder, relative to the repository root (default data/<subject>/images); {results} = paths.results
    class_word: woman               # the class noun in captions and prior prompts
    attributes: []                  # extra caption words, e.g. ["red jacket", "long black hair"]
    profile: demo                   # a profile below: small, fast settings
    overrides: {}                   # per-stage overrides for this subject, e.g. {pose: {min_visibility: 0.6}}

paths:
  results: results                # where every output goes (relative to the repository root, or absolute)

profiles:
  demo:                             # small, fast settings: the whole demo runs in minutes on a laptop CPU
    synth: {n_photos: 12, gender: 1.0}

# ---- stage 1 preprocessing (issue 2) ----
ingest:
  max_side: 1024            # longer side of working copies; larger photos are downscaled
  min_side: 128             # photos whose shorter side is below this are rejected as too small
  min_images: 3             # the chain stops with a clear message below this many usable photos

segment:
  backend: mediapipe_pose   # mediapipe_pose | mediapipe_selfie | sam (transformers SAM from sam_path)
  sam_path: ""              # local transformers SAM folder (backend: sam)
  threshold: 0.5            # mask probability above which a pixel is the person
  min_person_fraction: 0.02 # a mask smaller than this share of the image = no person
  dominance_ratio: 0.6      # second person / largest person area above this = no dominant one (rejected)
  min_detection_confidence: 0.5  # MediaPipe person/face detection confidence
  feather_px: 0             # blur radius of the mask edge in the masked RGBA image

pose:
  min_visibility: 0.5       # BlazePose visibility below which a joint is omitted from the pose map
  min_detection_confidence: 0.5  # MediaPipe person detection confidence
  hands: true               # detect hand landmarks and draw them (OpenPose hand layout)
  min_hand_confidence: 0.5  # MediaPipe hand detection confidence
  hand_wrist_max_dist: 0.25 # a hand is kept if its wrist is this close to the body wrist (x image diagonal)
  masked_input: false       # detect on the person-masked photo (helps in heavy clutter)
  min_keypoints: 4          # photos with fewer visible body joints are rejected

crops:
  enabled: true             # head crops as extra samples (false = the paper's "without head data" ablation)
  size: 512                 # output side in pixels (the training resolution)
  scale: 3.2                # crop side / face extent (ear-to-ear or eye span)
  min_face_px: 24           # faces smaller than this in the photo give no crop
  min_face_keypoints: 3     # a visible face needs the nose and at least this many face points

captions:
  token: sks                # rare identifier token bound to the subject
  prefix: a photo of        # caption start
  view_phrases: true        # add view (front/back/side) and framing (full body/...) phrases from keypoints
  side_ratio: 0.45          # shoulder width / torso length below which a view is "side"
  file: captions.yaml       # per-image overrides {image file stem: caption}, next to the album folder
  captioner: none           # none | openai (OpenAI-compatible endpoint) | local_vlm (local transformers folder)
  endpoint: ""              # OpenAI-compatible base URL, e.g. http://localhost:8000/v1 (captioner: openai)
  model: ""                 # model name (openai) or local model folder (local_vlm)
  api_key_env: OPENAI_API_KEY  # environment variable holding the API key (openai)
  query: "Describe this person's outfit, hairstyle and visible accessories in at most 15 words, as a comma-separated list of attributes. No sentence, no pose, no background."  # question asked to the captioner
  timeout_s: 60.0           # captioner request timeout in seconds

# ---- body model, cameras, synthetic albums (issue 3) ----
body:
  model: anny                  # body model backend: anny (ships with pip; SMPL-X backend not implemented yet)
  shape: {}                    # shape parameters (Anny phenotypes gender/age/muscle/weight/height/proportions in [0,1]); missing = 0.5
  arm_angle_deg: 45.0          # canonical A-pose: arms this far below horizontal
  leg_angle_deg: 5.0           # canonical A-pose: each leg this far from vertical
  prior_pose_scale: 0.8        # CPPL prior skeletons: fraction of the joint limits random poses use
  prior_elevation_deg: [-5.0, 30.0]  # CPPL prior skeletons: camera elevation range (degrees)
  prior_radius: [2.4, 3.2]     # CPPL prior skeletons: camera distance range (m)
  prior_fov_deg: [35.0, 45.0]  # CPPL prior skeletons: vertical field of view range (degrees)

synth:                         # synthetic OOTD albums -> data/synth/<name>/ (a subject of that name gets its profile/overrides)
  seed: 0                      # base seed; the album name is hashed into it
  n_photos: 16                 # album photos
  width: 384                   # photo width (px)
  height: 512                  # photo height (px)
  gt_size: 512                 # ground-truth canonical views at yaw 0/90/180/270 (square px)
  texture_size: 1024           # baked UV texture size (px)
  supersample: 2               # antialiasing factor of the renders (1-4)
  framing: [0.45, 0.2, 0.2, 0.15]  # P(full body, knees up, upper body, face close-up)
  views: [0.65, 0.25, 0.1]     # P(front-ish, side, back) camera azimuth
  walk_probability: 0.3        # chance a photo uses the walk cycle instead of a random standing pose
  occluder_probability: 0.3    # chance of an object in front of the person
  pose_scale: 0.5              # fraction of the joint limits used by random standing poses
  gender: -1.0                 # -1 = random; else Anny gender (0 male .. 1 female)
  class_word: ""               # "" = woman/man from the gender (recorded in gt/subject.json)

# ---- ControlBooth (issue 4) ----
# SECTION controlbooth

# ---- NeRF (issue 5) ----
# SECTION nerf

# ---- BoothAvatar and outputs (issue 6) ----
# SECTION boothavatar
