# pfavatar configuration. Every option, its default, and what it does.
# Resolution per subject and stage: <stage section> <- profiles.<profile>.<stage> <- subjects.<s>.overrides.<stage>.
# Validated at workflow load: an unknown key or a bad value stops with a message naming it.

subjects:
  demo:
    album: "{results}/data/synth/demo/images"  # album folder, relative to the repository root (default data/<subject>/images); {results} = paths.results
    class_word: woman               # the class noun in captions and prior prompts
    attributes: []                  # extra caption words, e.g. ["red jacket", "long black hair"]
    profile: demo                   # a profile below: small, fast settings
    height_m: 1.61                  # the person's stature in metres, as its owner types it (photos show absolute size only through the cameras' heights, to 5-10 %); lands in bodyfit.height_m, the body fit holds it. 0 = unknown
    overrides: {}                   # per-stage overrides for this subject, e.g. {pose: {min_visibility: 0.6}}
  # The synth5 benchmark set: five synthetic subjects that differ in gender, age, weight, height,
  # outfit pattern, framing mix and occluders (everything else is drawn from the album name).
  synth5_a:                         # young, slim, short woman; striped outfit; full-body photos, no occluders
    album: "{results}/data/synth/synth5_a/images"
    class_word: woman
    profile: demo
    overrides: {synth: {gender: 1.0, shape: {age: 0.7, weight: 0.3, height: 0.3}, pattern: stripes, framing: [0.8, 0.2, 0.0, 0.0], occluder_probability: 0.0}}
  synth5_b:                         # old, heavy, tall man; checked outfit; the default framing mix and occluders
    album: "{results}/data/synth/synth5_b/images"
    class_word: man
    profile: demo
    overrides: {synth: {gender: 0.0, shape: {age: 0.95, weight: 0.8, height: 0.75}, pattern: checks, framing: [0.45, 0.2, 0.2, 0.15], occluder_probability: 0.3}}
  synth5_c:                         # middle-aged, average-weight, tall woman; dotted outfit; mostly partial framings, many occluders
    album: "{results}/data/synth/synth5_c/images"
    class_word: woman
    profile: demo
    overrides: {synth: {gender: 0.85, shape: {age: 0.85, weight: 0.55, height: 0.8}, pattern: dots, framing: [0.25, 0.25, 0.3, 0.2], occluder_probability: 0.5}}
  synth5_d:                         # young, slim, average-height man; plain outfit; full body and knees up, most photos occluded
    album: "{results}/data/synth/synth5_d/images"
    class_word: man
    profile: demo
    overrides: {synth: {gender: 0.15, shape: {age: 0.67, weight: 0.25, height: 0.5}, pattern: solid, framing: [0.6, 0.3, 0.1, 0.0], occluder_probability: 0.6}}
  synth5_e:                         # adult, heavier, short woman; striped outfit; many face close-ups, few occluders
    album: "{results}/data/synth/synth5_e/images"
    class_word: woman
    profile: demo
    overrides: {synth: {gender: 0.7, shape: {age: 0.75, weight: 0.7, height: 0.2}, pattern: stripes, framing: [0.3, 0.2, 0.2, 0.3], occluder_probability: 0.15}}
  realsize:                         # the chain at SD 1.5 size (random weights) on CPU: CI's slow step runs avatar/realsize
    album: "{results}/data/synth/realsize/images"
    class_word: woman
    profile: realsize_smoke

paths:
  results: results                # where every output goes (relative to the repository root, or absolute)
  data: data                      # albums of subjects without an album path: <data>/<subject>/images (any such folder is a subject)

bench:                            # benchmark sets: snakemake --cores 2 bench/<set> -> bench/<set>/table.md + table.csv; tables/<set> -> the paper's tables
  sets:                           # set name -> its subjects (each under subjects:); one table row per subject, plus their mean
    synth5: [synth5_a, synth5_b, synth5_c, synth5_d, synth5_e]
  variants: [full, no_head_data, dreambooth, vanilla_sds, no_geo, single_resolution, no_album]  # the ablations snakemake tables/<set> runs (each under variants:); [] = every variant
  tracks: [blind, height, gt_body]  # what the body fit is given (each under variants:): a row group each in bench/<set> and tables/<set>

variants:                         # ablation overlays of section settings, applied last (subject settings <- variant); only
                                  # bodyfit, diffusion, priors, controlbooth, nerf, boothavatar, render, evaluate may change (the
                                  # sections of the stages a variant runs again: pfavatar.stages). A stage whose settings and
                                  # upstream settings a variant leaves alone is shared with the default run.
                                  # The ablations skip the body-only baseline renders: the same fitted body for every variant,
                                  # so the default run's figure serves them all.
  full: {}                          # the method as configured (= the default outputs)
  no_head_data:                     # ControlBooth without the head crops
    controlbooth: {use_head_data: false}
    render: &ablation_render {evaluate_body_init: false}
  dreambooth:                       # vanilla DreamBooth: no ControlNet, class-prompt priors
    controlbooth: {pose_conditioning: false}
    render: *ablation_render
  vanilla_sds:                      # SDS without skeleton conditioning (not 3D-SDS)
    boothavatar: {sds: {skeleton: false}}
    render: *ablation_render
  no_geo:                           # without L_geo
    boothavatar: {geo: {enabled: false}}
    render: *ablation_render
  single_resolution:                # one fixed render resolution (the schedule's last) instead of the multi-resolution schedule
    boothavatar: {train: {resolution: 512}}
    render: *ablation_render
    profiles: {demo: {boothavatar: {train: {resolution: 64}}}}  # per-profile settings of a variant (the demo's last is 64)
  no_album:                         # without the album photometric term (beyond the paper)
    boothavatar: {album: {enabled: false}}
    render: *ablation_render
  # Tracks (bench.tracks): what the body fit is given. On a subject without height_m, `blind` is the default run.
  blind:                            # nothing given: what an anonymous album gets
    bodyfit: {height_m: 0.0}
  height:                           # a synthetic album's true stature, as its owner would type it (to the centimetre)
    bodyfit: {given: stature}
    render: &track_render {turntable: false, rigged: false, page: false, mesh: false}  # benchmark rows: views and scores, not the take-away files
  gt_body:                          # a synthetic album's true body shape; poses and cameras fitted (the paper's and PuzzleAvatar's protocol)
    bodyfit: {given: shape}
    render: *track_render
  oracle:                           # a synthetic album's true shape, poses and cameras (separates fitting error from fusion error)
    bodyfit: {source: ground_truth}
    render: *track_render
  gt_placement:                     # gt_body with each photo's camera-to-pelvis placement from the truth (the fitted joint rotations kept): what the placement error costs
    bodyfit: {given: shape, source: ground_truth_placement}
    render: *track_render
  gt_articulation:                  # gt_body with each photo's joint rotations from the truth (the fitted placement kept): what the articulation error costs
    bodyfit: {given: shape, source: ground_truth_articulation}
    render: *track_render

profiles:
  demo:                             # small, fast settings: the whole demo runs in minutes on a laptop CPU
    synth: {n_photos: 12, gender: 1.0}
    diffusion: {base_model: tiny, controlnet: tiny}
    priors: {num_images: 16, resolution: 64, steps: 10}
    nerf:
      field: {hash_grid: {n_levels: 12, log2_table_size: 15, max_resolution: 512}, hidden_dim: 32}
      export: {turntable_frames: 24, turntable_size: 256, mesh_resolution: 128}
    bodyfit: {global_iters: 40, pose_iters: 100, refine_iters: 80}
    boothavatar:
      train: {steps: 125, resolution: {kind: step, points: [[0.0, 32], [0.5, 64]]}, unet_resolution: 64, checkpoint_every: 60, validate_every: 125, validation_size: 96, log_every: 10}
      weights: {sds: 0.002}
      album: {rays_per_step: 512}
      geo: {num_points: 8000, batch: 1024}
    controlbooth: {max_steps: 100, resolution: 64, learning_rate: 1.0e-3, text_encoder_lr: 1.0e-3, sample_steps: 10, checkpoint_every: 50}
    tryon:
      train: {steps: 60, resolution: {kind: step, points: [[0.0, 32], [0.5, 64]]}, unet_resolution: 64, checkpoint_every: 30, log_every: 10}
      weights: {sds: 0.002}
      preserve: {num_points: 20000, batch: 2048}
    synth_video: {seconds: 1.0, fps: 8.0}
    animate: {size: 256}            # the demo's videos at half the default size (4x faster on a CPU)
    reenact: {size: 256}
  realsize_smoke:                   # the real SD 1.5 / OpenPose ControlNet architectures (random weights) at minimum settings: every dtype, device and shape path of real use, on CPU
    synth: {n_photos: 4, gender: 1.0, framing: [1.0, 0.0, 0.0, 0.0], occluder_probability: 0.0, supersample: 1, texture_size: 512, gt_size: 128}
    crops: {size: 128}
    diffusion: {base_model: random-sd15, controlnet: random-sd15, mixed_precision: bf16}  # bf16 autocast: the GPU's mixed-precision path
    priors: {num_images: 2, resolution: 64, steps: 2, batch_size: 2}
    controlbooth: {max_steps: 2, resolution: 64, gradient_checkpointing: true, checkpoint_every: 1, sample_steps: 2, sample_views: [front]}
    nerf:
      field: {hash_grid: {n_levels: 8, log2_table_size: 14, max_resolution: 256}, hidden_dim: 32, mesh_prior: {grid_resolution: 64}}
      export: {turntable_frames: 4, turntable_size: 64, mesh_resolution: 64}
    bodyfit: {global_iters: 10, pose_iters: 10, refine_iters: 10, refine_rounds: 1}
    boothavatar:
      train: {steps: 3, resolution: {kind: step, points: [[0.0, 32], [0.5, 64]]}, unet_resolution: 64, checkpoint_every: 2, validate_every: 2, validation_size: 32, log_every: 1}
      album: {rays_per_step: 256}
      geo: {num_points: 2000, batch: 512}
    render: {view_size: 128, evaluate_body_init: false}

# ---- stage 1 preprocessing ----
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
  refine: none              # none | grabcut: snap the segmenter's uncertain mask border to the photo's edges (on synth5: mask IoU against the true masks 0.926 -> 0.948, yet the avatars' GT views 0.05 dB worse, the demo's 0.39 dB; see docs/method.md)
  refine_iterations: 3      # GrabCut iterations
  refine_grow: 0.006        # how far the refined mask may reach beyond the segmenter's (x the image's longer side; free growth took a wall of the outfit's colour)

pose:
  min_visibility: 0.5       # BlazePose visibility below which a joint is omitted from the pose map
  min_detection_confidence: 0.5  # MediaPipe person detection confidence
  hands: true               # detect hand landmarks and draw them (OpenPose hand layout)
  min_hand_confidence: 0.5  # MediaPipe hand detection confidence
  hand_wrist_max_dist: 0.25 # a hand is kept if its wrist is this close to the body wrist (x image diagonal)
  masked_input: false       # detect on the person-masked photo (helps in heavy clutter)
  min_keypoints: 4          # photos with fewer visible body joints are rejected
  face_confidence: 0.6      # a BlazeFace face this sure, over the head keypoints, marks the photo as showing the face: the body fit's facing cue (1 = no face detection)
  face_mesh: true           # record which way that face points (Face Mesh on a crop of twice its box): the body fit turns the head to it (bodyfit.face_direction_weight); a face Face Mesh cannot find there is not counted as seen (the heads of such detections were turned 51-172 degrees)
  flip_test: false          # also detect on the mirrored photo and average the two detections, matched side to side (median keypoint error 11-13 % lower on synthetic albums; synth5's height track: held-out photos 13.09 against 13.10 dB, GT views 23.68 dB both, rotation error 15.1 against 14.3 degrees)
  flip_max_disagreement: 0.1  # ... unless they disagree by more than this fraction of the person's size: then the plain detection alone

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

# ---- body model, cameras, synthetic albums ----
body:
  model: anny                  # body model backend: anny (ships with pip) or smplx (needs the user's licensed SMPL-X files)
  shape: {}                    # shape: Anny phenotypes gender/age/muscle/weight/height/proportions in [0,1] (missing = 0.5), or SMPL-X betas beta0.. (missing = 0)
  smplx_path: ""               # SMPL-X only: model file or folder (SMPLX_<GENDER>.npz/.pkl, or in smplx/), relative to the repo root or absolute
  smplx_gender: neutral        # SMPL-X only: neutral, male or female (which file of the folder)
  smplx_num_betas: 10          # SMPL-X only: shape coefficients (betas) used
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
  shape: {}                    # fixed Anny phenotypes age/muscle/weight/height/proportions in [0,1] (age 0.67 young adult .. 1 old); missing = random
  pattern: ""                  # pattern of the top and bottom: solid | stripes | checks | dots; "" = random

# ---- ControlBooth ----
diffusion:                  # the diffusion backend shared by priors, controlbooth and BoothAvatar's SDS
  base_model: stable-diffusion-v1-5/stable-diffusion-v1-5  # hub id, local diffusers folder (relative to the repo root or absolute), or "tiny" (random test-sized model)
  controlnet: lllyasviel/control_v11p_sd15_openpose        # OpenPose ControlNet: hub id, local diffusers folder, or "tiny"
  revision: ""              # hub revision of both models ("" = default branch)
  variant: ""               # weight file variant, e.g. "fp16" ("" = full-precision files)
  device: auto              # the one device of every torch stage (diffusion, BoothAvatar, render, try-on, animate, reenact, evaluation): auto (cuda when available, else cpu) | cpu | cuda | cuda:N; an absent CUDA is an error, never a silent CPU run
  mixed_precision: auto     # auto (bf16 on CUDA, fp32 on CPU) | no | bf16 | fp16; trainable weights stay fp32
  builtin_cache: cache/diffusion  # where the built-in random backends ("tiny", "random-sd15") are built once (relative to results/)

priors:                     # CPPL prior images: frozen base model + ControlNet, shared per class word and setting -> priors/<class>_<hash>/
  num_images: 200           # prior images per class word and setting
  resolution: 512           # square image size (use the training resolution)
  steps: 30                 # sampler steps per image
  sampler: euler_ancestral  # euler_ancestral | ddpm (ancestral samplers, as in the paper)
  guidance_scale: 7.5       # classifier-free guidance scale
  controlnet_scale: 1.0     # ControlNet residual scale
  prompts:                  # class prompt templates, cycled; {view} becomes "front view" / "side view" / "back view"
    - "a photo of a {class_word}, {view}, full body"
    - "a full body photo of a {class_word}, {view}, plain background"
  negative_prompt: "lowres, blurry, bad anatomy, cropped, extra limbs"  # negative prompt of the guidance
  poses: body               # body (the body model's random-pose skeleton maps from random views: rule prior_poses with the `body` section -> priors_poses/<num_images>_<resolution>_<seed>/) or a folder of skeleton PNGs (relative to results/; <name>.json sidecars may give {"view": ...})
  batch_size: 4             # images per sampler call
  seed: 0                   # seed of poses, noise and sampling

controlbooth:               # stage 1: personalize the pose-aware model on the album -> controlbooth/<subject>/
  max_steps: 500            # optimizer steps (each: batch_size album + batch_size prior samples)
  batch_size: 1             # album samples per step; as many prior samples join them in the batch
  resolution: 512           # square training resolution (crops around the person mask)
  finetune: lora            # lora (pytorch_lora_weights.safetensors) | full (unet/ + text_encoder/ folders)
  lora_rank: 16             # LoRA rank of the UNet and text-encoder attention projections
  lora_alpha: 16.0          # LoRA alpha (scale = alpha / rank)
  lora_dropout: 0.0         # LoRA dropout
  learning_rate: 1.0e-4     # UNet learning rate (use about 2e-6 with finetune: full)
  train_text_encoder: true  # also adapt the text encoder
  text_encoder_lr: 5.0e-5   # text-encoder learning rate
  lr_warmup_steps: 0        # linear learning-rate warm-up, then constant
  weight_decay: 1.0e-2      # AdamW weight decay
  max_grad_norm: 1.0        # gradient clipping (0 = off)
  lambda_cppl: 1.0          # weight of the Condition Prior Preservation Loss (0 = L_rec only, no priors)
  snr_gamma: 0.0            # Min-SNR weighting gamma, on each half's own timesteps (0 = off)
  masked_loss: false        # restrict L_rec to the person mask
  background: white         # white (person composited on white, as the paper) | keep (the photo as shot)
  crop_margin: 0.1          # margin around the person bbox of each square crop, per side
  use_head_data: true       # head crops as extra instance data (false = the paper's "without head data" ablation)
  pose_conditioning: true   # false = the paper's vanilla DreamBooth ablation: no ControlNet, class-prompt priors
  gradient_checkpointing: false  # trade compute for memory
  checkpoint_every: 100     # resumable checkpoint every N steps, in results/work/controlbooth/<subject>/ (0 = never); removed once the stage has finished
  checkpoints_keep: 2       # how many checkpoints to keep
  seed: 0                   # seed of LoRA init, batch draws, noise and timesteps
  sample_views: [front, side, back, apose]  # novel poses and views of the sample grid
  sample_prompt: "a photo of {token} {class_word}, {view}, full body"  # sample grid prompt
  sample_steps: 30          # sampler steps of the sample grid
  sample_sampler: dpmpp_2m  # euler_ancestral | ddpm | ddim | dpmpp_2m
  sample_guidance: 7.5      # sample grid guidance scale
  sample_seed: 1            # sample grid seed (the same for the personalized and the base model)

# ---- NeRF ----
nerf:                       # the avatar's Instant-NGP field, occupancy grid, renderer and exports (used by boothavatar)
  field:
    hash_grid:
      n_levels: 16              # resolution levels of the multi-resolution hash encoding
      features_per_level: 2     # feature channels stored per table entry
      log2_table_size: 17       # entries per level = 2**this (Instant-NGP uses 19; 17 keeps CPU Adam fast)
      base_resolution: 16       # grid resolution of the coarsest level (over the longest bbox side)
      max_resolution: 1024      # grid resolution of the finest level (1024 over ~2 m: ~2 mm cells)
      backend: auto             # auto: tiny-cuda-nn on CUDA when importable (envs/requirements-cuda.txt), else pure torch; or torch / tcnn (an error without both)
    hidden_dim: 64              # width of the density and colour MLPs
    geo_feature_dim: 15         # features passed from the density MLP to the colour MLP
    density_activation: trunc_exp  # raw + prior bias -> density: trunc_exp or softplus
    precision: fp32             # the MLPs' compute: fp32 | bf16 | fp16 (autocast; weights, Adam state and densities stay fp32; fp16 on CUDA only). bf16 is the fast choice on a recent GPU
    mesh_prior:
      sigma_inside: 100.0       # density (1/m) inside the body mesh at initialization: ~opaque through 5 cm
      shell_width: 0.003        # metres: width of the smooth sigmoid shell around the mesh surface
      surface_offset: 0.003     # metres the shell is moved inward, so the untrained field renders its mesh's own silhouette: centred on the surface, the shell's outer half turns a grazing ray half opaque 3-5 mm outside it (silhouette IoU against the mesh's raster on synth5's bodies at 512 px: 0.95-0.96 centred, 0.97-0.98 moved 2.5-3.5 mm; 0 = centred)
      min_log_bias: -8.0        # floor of the log-density bias far outside the body (keeps growth possible)
      grid_resolution: 128      # SDF/bias grid cells along the longest bbox side (trilinearly sampled)
      padding: 0.12             # metres added around the mesh bbox to form the field's bbox (hair, clothes)
  occupancy:
    resolution: 64              # cells along the longest bbox side (other sides proportional)
    threshold: 1.0              # density (1/m) above which a cell is occupied (alpha ~0.01 at a 1 cm step)
    decay: 0.95                 # EMA decay of each cell's density between updates (Instant-NGP)
    dilation: 1                 # occupied cells grown by this many cells so the field can grow and nothing thin is culled
    update_every: 16            # training steps between grid updates
    warmup_steps: 256           # before this step every cell is re-evaluated; afterwards a random quarter
  render:
    step_size: 0.01             # metres between samples along a ray (uniform marching through the bbox)
    max_steps: 512              # cap on candidate samples per ray
    early_stop_transmittance: 0.001  # stop a ray once its transmittance drops below this (0: never)
    march_block: 16             # samples per ray evaluated per early-termination round
    chunk_rays: 32768           # rays rendered per chunk (bounds memory at any resolution)
    train_background: random    # background while training: random (solid colour per step), white or black
    export_background: [1.0, 1.0, 1.0]  # RGB background of exported renders
  export:
    turntable_frames: 60        # frames of the turntable video (one revolution)
    turntable_fps: 20           # frames per second of the turntable mp4
    turntable_size: 512         # turntable frame width and height in pixels
    orbit_elevation_deg: 5.0    # camera elevation of orbit renders
    orbit_radius: 3.0           # metres from the body centre
    orbit_fov_deg: 40.0         # vertical field of view of orbit renders
    mesh_resolution: 192        # marching-cubes cells along the longest bbox side
    mesh_density_level: 20.0    # iso-level of density (1/m) for the extracted surface

# ---- the album body fit ----
bodyfit:                    # the album body fit (rule bodyfit -> bodyfit/<subject>/, before BoothAvatar; reenact's per-frame fit starts from it): one shape, per-photo pose + camera, on keypoints and masks
  source: fitted        # fitted | ground_truth (a synthetic album's true poses, cameras and shape: the oracle; refused for real albums)
  height_m: 0.0         # the person's stature, crown to sole (m), held by the fit while the rest of the shape is fitted; 0 = unknown. Usually set as subjects.<s>.height_m
  given: nothing        # nothing | stature | shape: what a synthetic album's ground truth gives a fitted run (its stature to the cm, or its whole body shape); refused for real albums
  unknown_stature: cameras  # cameras | typical | fitted: without height_m, read the stature off how high the fitted cameras stand (a phone held by someone else is near camera_height_m whoever it photographs; a mirror selfie's, at the chest, is not: for a selfie album give height_m or use typical) and fit again holding it; or hold the typical adult's of the class word; or let the fit move it from there (it stays within millimetres)
  stature_prior_sd: 0.1  # spread of log stature around the typical adult that the cameras' estimate is weighed against (calibration albums cal_1-24: 4.4 % rms error against 12.3 % for the typical adult)
  fov_deg: 50.0         # vertical field of view assumed for the photos (degrees)
  yaw_starts: 4         # facing hypotheses tried per photo
  mirror_hypotheses: true  # also try each photo's keypoints with left and right swapped (detectors often swap them on back views)
  hypothesis_margin: 0.5   # hypotheses whose keypoint loss is within this fraction of the best are decided by the album's colours on the shared body
  colour_min_turn_deg: 90.0  # ... if they turn the body at least this far from the keypoints' best: a depth flip (front for back, left for right), which keypoints cannot see; a checked or striped outfit paints nearly as well a quarter turn off (0 = every close hypothesis)
  face_direction_weight: 0.03  # the posed head turned to the direction the detected face points (pose.face_mesh): a robust chord between them beside the keypoint term (0 = off)
  face_direction_scale: 0.5  # Geman-McClure scale of that chord (0.5 = 29 degrees)
  face_refit_deg: 45.0      # a photo whose fitted head ends farther than this from where its detected face points is fitted again from every facing hypothesis with the face chord's scale widened to face_refit_scale, and the new fit kept where its head ends nearer the face (fit.json: facing.face_refit_from_deg): past its scale the chord gives up on the face, and keypoints the detector drew frontal keep the head frontal (180 = never)
  face_refit_scale: 1.0     # the face chord's scale in that refit (1.0 = 60 degrees)
  face_away_deg: 160.0  # a photo that shows the face (pose.face_confidence) is never fitted with the head facing farther than this from its camera (180 = no such rule)
  max_colour_disagreement: 2.0  # photos whose colours disagree with the other photos' by more than this x the album's median are dropped
  global_iters: 60      # Adam iterations on the camera only
  pose_iters: 150       # then on camera + body pose (keypoints)
  refine_iters: 120     # per refinement round: camera + pose (+ shape) on keypoints and silhouettes
  refine_rounds: 2      # refinement rounds (the linearised shape model is rebuilt between rounds; 0 = keypoints only)
  fit_shape: true       # fit the shared body shape (false: keep body.shape over the typical adult of the class word)
  lr: 0.03              # Adam learning rate (cosine-decayed)
  shape_lr: 0.002       # Adam learning rate of the shape, in metres of mean vertex motion per step
  pose_prior: 0.02      # weight of the pose prior towards the canonical pose
  joint_limit_weight: 10.0  # weight of a pose's excess over human anatomy: ball joints outside their ranges, elbows bent backward, knees forward or sideways (0 = no limits)
  joint_limit_margin_deg: 10.0  # how far past those ranges a joint goes for free (degrees)
  twist_prior: 0.001     # weight of the squared turn of the chest against the pelvis (radians, about the vertical): without it a stride seen at an angle fits as well by a turned pelvis under a counter-turned chest
  fit_girth: false      # after the refinement, the girth parameter (Anny's weight) moved until the fitted bodies cover as much of the photos as their masks (the median area ratio; pfavatar/body/girth.py). synth5 height track: GT views 23.92 -> 23.99 dB, held-out photos (psnr_union) 15.11 -> 15.04 dB
  shape_prior: 0.02     # weight of the squared distance of the shape from its starting value
  silhouette_weight: 1.0  # weight of the silhouette chamfer relative to the keypoint term (synth5 height track, held-out photos by psnr_union: 5 -> 15.11 dB, 1 -> 15.29, better on all five subjects; inside the masks alone, which a render hugging the mask games, 5 had looked better)
  silhouette_vertices: 2500  # body vertices projected for the silhouette term
  contour_points: 300   # mask contour pixels per photo in the silhouette term
  mask_resolution: 256  # longer side at which masks are compared (px)
  robust_scale: 0.3     # Geman-McClure scale of keypoint residuals (x the person's 2D size)
  roll_weight: 0.0      # each camera's roll against the body's vertical, squared sine: phones are held level and the person stands, while keypoints leave the sideways lean free where the spine bends (0 = off)
  camera_height_m: 1.35 # a hand-held camera's height above the ground (m): the centre of the camera-height prior, and what the cameras' stature estimate scales them to
  camera_height_sd: 0.2 # its spread (m)
  camera_height_weight: 0.0  # weight of each camera's squared z-score of height above the body's ground, in photos showing neither ankle and no face close-up: there it sets the pitch the keypoints hardly see (0 = off)
  close_up_shoulders: false  # fit a face close-up to the detector's neck and shoulders too (false: they only place its start; its face keypoints, face box and mask fit it, since the detector draws a cut-off body's shoulders 8-15 cm in)
  face_box_weight: 1.0  # face close-ups (no keypoint below the shoulders): the face's projected width held to the detected face box's, squared log ratio (0 = off)
  world_weight: 0.0     # the detector's 3D bone directions (BlazePose world keypoints) beside the keypoint term; 0.01, about the ratio of their noises, was neutral on synth5 (0 = 2D only)
  world_scale: 0.5      # Geman-McClure scale of a bone's direction error (chord between unit vectors; 0.5 = 29 degrees)
  shoulder_widening: 0.035  # the detector draws a turned chest's shoulders this much x |sin 2 turn| x the torso's 2D length farther apart than they project (about 7 % of their width at 45 degrees); the model's are widened alike, else the fit turns such bodies squarer to the camera (0 = off)
  silhouette_scale: 0.05  # Geman-McClure scale of silhouette distances (x the person's 2D size)
  min_confidence: 0.3   # keypoints below this confidence are ignored
  min_keypoints: 6      # photos with fewer usable keypoints are not used
  max_error: 0.05       # photos whose mean keypoint error exceeds this fraction of the person's height are dropped
  min_silhouette_iou: 0.65  # photos whose fitted body overlaps the person mask less than this are dropped (on 24 calibration albums the one used photo between 0.6 and 0.65 was 89 degrees off, the next ones up 42 and 16)
  shape_step: 0.05      # finite-difference step of the shape linearisation
  seed: 0               # seed of the vertex and contour subsets of the silhouette term

# ---- BoothAvatar and outputs ----
boothavatar:                # stage 2: distil the canonical NeRF avatar -> boothavatar/<subject>/ (resumable state in work/boothavatar/<subject>/)
  personalized: true        # SDS with ControlBooth's weights (false: the base model)
  train:
    steps: 3000             # optimizer steps
    seed: 0                 # seed of every random draw (cameras, timesteps, noise, ray batches)
    lr: 0.01                # Adam learning rate of hash grid and MLPs; schedulable: a number or {kind: linear|step|cosine, points: [[where, value], ...], unit: fraction|step}
    resolution: {kind: step, points: [[0.0, 64], [0.25, 128], [0.5, 256], [0.75, 512]]}  # NeRF render side (px) over training: multi-resolution (a number = ablation "one fixed resolution")
    unet_resolution: 512    # renders are upsampled to this side for the VAE/UNet (tiny backend: 64)
    upsample: image         # image: the render is upsampled to unet_resolution before the VAE encodes it (the paper); latents: the VAE encodes the render at its own side and the latents are upsampled (a cheaper encode below unet_resolution)
    checkpoint_every: 500   # steps between resumable checkpoints (0 = none); removed once the stage has finished
    validate_every: 500     # steps between validation renders (0 = never)
    validation_size: 128    # side of validation renders
    log_every: 25           # steps between log lines
  sds:
    guidance_scale: 7.5     # classifier-free guidance scale (schedulable)
    t_min: 0.02             # lowest timestep, fraction of T (schedulable)
    t_max: {kind: linear, points: [[0.0, 0.98], [0.6, 0.5]]}  # highest timestep, annealed over training (schedulable)
    weighting: sds          # w(t): sds (1 - alpha_bar, DreamFusion) | uniform | snr_sqrt
    grad_clip: 0.0          # clip the SDS gradient's per-sample L2 norm (0 = off)
    grad_clip_value: 0.0    # clip each element of the SDS gradient (0 = off)
    skeleton: true          # condition on the canonical body's skeleton map (false = ablation "vanilla SDS")
  geo:
    enabled: true           # L_geo on hands and face (false = ablation)
    weight: 1.0             # lambda_geo (paper: 1.0)
    parts: [face, left_hand, right_hand]  # body-model regions whose part meshes are constrained
    tau_max: 20.0           # density floor on the mesh (1/m)
    tau_min: 0.5            # density ceiling off the mesh (1/m)
    normalize: true         # hinges divided by tau_max (keeps lambda_geo = 1 on the scale of the other terms)
    inside_depth: 0.003     # on-mesh points lie up to this far inside the surface (m)
    outside_min: 0.01       # off-mesh points lie between outside_min and outside_max outside the surface (m)
    outside_max: 0.04
    num_points: 20000       # points drawn once per run, per kind
    batch: 4096             # points per step, per kind
  album:                    # the album's own pixels (beyond the paper; TeCH does it for one image)
    enabled: true           # photometric + silhouette loss on fitted photos (false = ablation)
    resolution: 0           # photos are used at this longer side (px); 0 = the working copy's own size
    samples_per_ray: 48     # stratified samples per photo ray, over the stretch where it passes near the posed body
    max_distance: 0.04      # samples farther than this from the posed body are empty (m)
    dilate_px: 2            # outside-mask pixels this close to the fitted body are "unknown" (occluders): never sampled
    edge_margin: 0.0        # person pixels this close (m) to a seam of the fitted body in the photo (two limbs meeting, one part over another) teach the silhouette but no colour: there a small fit error hands a pixel to the wrong limb (0 = every pixel's colour; 1 and 2 cm predicted synth5's held-out photos no better)
    blur: 0.01              # each photo's person colours are averaged over a Gaussian of this radius (m at the body's depth) before they teach: the fit places a photo a centimetre or two off, so the colour to expect is the photo's averaged over that error (0 = sharp)
    round_trip_tolerance: 0.02  # drop samples whose canonical point does not skin back within this (m)
    rays_per_step: 1024     # photo rays per step
    photos_per_step: 4      # photos a step's rays come from (a step costs the same for any album size)
    background_fraction: 0.3  # share of a step's rays from background pixels near the body
    colour_loss: l2         # l2: the mean of conflicting photos (blends a misregistered pattern; predicts held-out photos better) | l1: their median (sharper, picks one photo's misplaced stripe)
    photo_vote: area        # area: each photo's colour samples weigh the body surface it shows, one vote per photo per unit of surface (synth5 `height` track: held-out photos under their own light +0.06 dB on two training seeds) | pixels: every photo's samples count alike (a close-up, its pixels crowded onto the head and shoulders, outvotes the full-body photos there)
    close_ups: all          # all: a face close-up (the fit's facing.close_up) teaches wherever its mask is | head: only on and near the fitted head (below the chin its fit rests on the neck and shoulders the detector guessed, 6-13 % of the image height off on synth5)
    photo_weight: 1.0       # photometric term on rendered person rays
    silhouette_weight: 2.0  # silhouette term: ray alpha vs person / background
    opacity_weight: 0.0     # binary-opacity term: each ray's alpha pushed to 0 or 1
    prior_weight: 1.0       # keep the density at the fitted body's prior: squared learned residual at the ray samples
    surface_weight: 1.0     # surface-colour term: field colour at the exact canonical point each person pixel shows
    surface_points_per_step: 4096  # surface points of that term per step (and of the fill term)
    fill_weight: 0.0        # fill term: the field's colour on surface no trained photo saw held to the nearest seen colour of the same garment and limb (0 = off)
    fill_smooth: 0.05       # seen colours are averaged over this radius (m) before they fill: a pattern's phase does not carry around the body, its mean colour does
    holdout: 2              # usable photos left out of every album term (those whose surface the other photos see best: never the only back view, a face close-up only when nothing else can be) and predicted by the avatar in the render stage: evaluation.json `holdout`, the quality figure without ground truth (0 = none)
    holdout_photos: []      # the held-out photos by id, in place of that choice (which follows the fit: to compare two fits of one album on the same photos, name them, usually as subjects.<s>.overrides); each must be a photo the fit uses
    appearance:             # per-photo colour transform of the rendered colour in the photometric and surface-colour terms (the canonical avatar renders with the identity)
      mode: gain_bias       # off | gain_bias (per-channel gain + bias) | affine (3x3 matrix + bias)
      weight: 1.0           # prior toward the identity: squared deviation of matrix and bias, mean over photos
      lr: 0.005             # Adam learning rate of the transforms
      light: true           # each photo's key light as well: its rendered colour shaded by max(0, n.l) of the fitted body's normals, relative to the light's mean over the photo's body (direction and strength learned per photo, the strength from 0 and never below it); the avatar keeps the colour under the photos' mean light
      light_lr: 0.02        # Adam learning rate of the lights
    refine:                 # per-photo corrections trained through the same terms: a rigid camera correction (axis-angle about the posed body's centre + translation) and the body pose's joint rotations
      enabled: false        # refine each used photo's camera (boothavatar/<s>/photo_params.json: refined w2c, change in degrees / cm; render's evaluation.json `fit_refined` on a synthetic album)
      lr: 0.001             # Adam learning rate (radians and metres per step)
      rotation_weight: 10.0 # prior on the squared rotation (rad^2), mean over photos
      translation_weight: 100.0  # prior on the squared translation (m^2), mean over photos
      pose: false           # refine each used photo's body pose, the fitted joints' rotations, to first order around the fit (photo_params.json: refined pose, largest joint change in degrees; `fit_refined` scores it)
      pose_lr: 0.002        # Adam learning rate of the joint corrections (radians per step)
      pose_weight: 1.0      # prior on the squared joint corrections (rad^2, summed over joints), mean over photos
  weights:                  # loss weights, each schedulable
    sds: 1.0                # 3D-SDS (0 = no diffusion model is loaded)
    geo: 1.0                # multiplies geo.weight
    album: 1.0              # album photometric + silhouette term
  camera:                   # camera sampler around the canonical body (pfavatar.body.sampler)
    width: 512              # rendered at train.resolution; these set the aspect
    height: 512
    azimuth_deg: [-180.0, 180.0]       # full azimuth range (0 = front)
    azimuth_start_deg: [-180.0, 180.0] # azimuth range at the start
    elevation_deg: [-10.0, 45.0]       # full elevation range
    elevation_start_deg: [0.0, 20.0]   # elevation range at the start (widens until widen_until)
    radius: [2.6, 3.4]                 # camera distance from the body centre (m)
    radius_start: [2.9, 3.2]           # distance range at progress 0
    fov_deg: [38.0, 45.0]              # vertical field of view range
    target_jitter: 0.05                # look-at jitter (m)
    widen_until: 0.5                   # fraction of training at which the full ranges are reached
    overhead_deg: 60.0                 # elevation above which the view label is "overhead"
    face: {probability: 0.15, radius: [0.45, 0.7], elevation_deg: [-10.0, 25.0], fov_deg: [30.0, 40.0]}   # face zoom-ins
    hands: {probability: 0.05, radius: [0.35, 0.6], elevation_deg: [-20.0, 40.0], fov_deg: [30.0, 40.0]}  # hand zoom-ins
    feet: {probability: 0.03, radius: [0.6, 0.9], elevation_deg: [0.0, 40.0], fov_deg: [30.0, 40.0]}      # feet zoom-ins
  prompt:
    template: "a photo of {token} {class_word}, {view} view, {part}"  # view-dependent SDS prompt ({token} {class_word} from prep; {view} front/side/back/overhead; {part} full body / close-up ...)
    negative: ""            # the unconditional prompt of classifier-free guidance

evaluate:                   # identity and image metrics -> evaluate/samples/<subject>/ (stage 1) and evaluate/avatar/<subject>/ (stage 2)
  clip_path: ""             # CLIP ViT-B/32: local transformers folder or hub id (openai/clip-vit-base-patch32); "" = CLIP-I/CLIP-T n/a
  dino_path: ""             # DINO ViT-S/16: local transformers ViT folder or hub id (facebook/dino-vits16); "" = DINO n/a
  lpips_path: ""            # local folder with VGG-16 weights (vgg16*.safetensors or torchvision's vgg16-*.pth; optional lpips vgg.pth); "" = LPIPS n/a
  samples_per_view: 2       # stage-1 samples per novel-pose view (controlbooth.sample_views), each with its own seed
  sample_seed: 1000         # first seed of the stage-1 samples
  prompt: "a photo of a {class_word}, {view}, full body"       # CLIP-T text of a full-body image ({view}: front view, ...)
  head_prompt: "a close-up photo of the face of a {class_word}"  # CLIP-T text of a head crop
  head_scale: 3.2           # head crop side / face extent (from the OpenPose face keypoints)
  head_min_face_px: 6       # no head crop for a smaller face (pixels)
  head_size: 224            # side of the head crops

render:                     # the finished avatar -> avatar/<subject>/ (turntable and mesh settings: nerf.export)
  view_size: 512            # side of the 4 GT-protocol views 0/90/180/270
  turntable: true           # write turntable.mp4
  mesh: true                # write avatar.glb
  rigged: true              # write the take-away exports of that mesh with a texture baked from the NeRF: avatar_rigged.glb (skinned to the
                            # body's skeleton, the walk cycle as its animation), avatar.vrm (VRM 1.0), avatar.obj + .mtl + avatar_texture.png; exports.json
  texture_size: 1024        # side of the baked texture atlas (px)
  texture_faces: 20000      # the exported mesh is decimated to about this many faces before UV unwrapping (0: keep all)
  page: true                # write index.html: the offline page (viewer of the rigged avatar, views, figures, files); needs make setup's npm packages
  evaluate: true            # evaluation.json: against a synthetic album's GT views, and `holdout` on the photos BoothAvatar held out (boothavatar.album.holdout; any album; LPIPS with evaluate.lpips_path)
  evaluate_body_init: true  # also score the body-only initialisation on both, for comparison
  holdout_size: 256         # longer side (px) at which the held-out photos are rendered and scored (0 = the album term's resolution; posed rendering is slow on a CPU)

tryon:                      # text-guided try-on -> tryon/<subject>/<edit>/ (like avatar/<subject>/): continue distilling boothavatar/<subject> with an edit prompt inside one outfit region; SDS, cameras, L_geo and the negative prompt come from boothavatar
  edits:                    # edit name (the folder) -> prompt ({edit} in prompt_template) and region: upper_body | lower_body | shoes | hair
    red_jacket: {prompt: "wearing a red leather jacket", region: upper_body}
    jeans: {prompt: "wearing blue denim jeans", region: lower_body}
    sneakers: {prompt: "wearing white sneakers", region: shoes}
    blonde: {prompt: "with long blonde hair", region: hair}
  prompt_template: "a photo of {token} {class_word} {edit}, {view} view, {part}"  # the SDS prompt; {view} {part} as in boothavatar.prompt
  train:                    # the edit's schedule (keys of boothavatar.train; validation renders are not made: see views/ and summary.png)
    steps: 600              # optimizer steps
    seed: 0                 # seed of every random draw
    lr: 0.005               # Adam learning rate (schedulable): lower than from scratch, the avatar is already converged
    resolution: {kind: step, points: [[0.0, 128], [0.5, 256], [0.75, 512]]}  # NeRF render side (px), schedulable
    unet_resolution: 512    # renders are upsampled to this side for the VAE/UNet (tiny backend: 64)
    checkpoint_every: 200   # steps between resumable checkpoints (0 = only at the end)
    log_every: 25           # steps between log lines
  weights:                  # loss weights, each schedulable
    sds: 1.0                # SDS with the edit prompt, on the region only
    geo: 1.0                # multiplies boothavatar.geo.weight (hands and face stay on their part meshes)
    preserve: 10.0          # outside the region: squared difference to the original's density logit and colour
  region:
    max_distance: 0.12      # canonical points farther than this from the body surface belong to no region (m): the edit's room to grow
    grid_resolution: 128    # cells of the region lookup grid along the longest side of the field's box
  preserve:                 # points where the preservation term holds the edited field to the original (all outside the region)
    num_points: 40000       # drawn once per run
    batch: 4096             # per step
    surface_jitter: 0.03    # std of their offsets from body-surface samples (m)
    uniform_fraction: 0.2   # share drawn uniformly in the field's box instead (empty space stays empty)
    seed: 0                 # seed of the draw

animate:                    # the avatar performing a motion -> animate/<subject>/<motion>/ (walk, or data/<subject>/motions/<motion>.bvh|npz|json)
  size: 512                 # frame width and height (px)
  fps: 15.0                 # video frame rate (the motion is resampled to it)
  seconds: 2.0              # video length: the motion loops (moving on) or is cut; 0 = the motion's own length
  camera:                   # a camera following the body
    azimuth_deg: 30.0       # 0 = in front of the body's canonical facing (+Z), 90 = its left side
    elevation_deg: 5.0      # degrees above the target
    distance: 3.2           # metres from the target (the pelvis, at half the body's height)
    fov_deg: 40.0           # vertical field of view
    smoothing: 0.8          # share of the previous target kept each frame (damps the pelvis' bob and sway)
  posed:                    # posed space -> the canonical avatar (also used by reenactment)
    max_distance: 0.08      # posed points farther than this from the posed body surface are empty (m)
    round_trip_tolerance: 0.0   # > 0: drop points whose canonical image does not skin back within this (m; parts touching)
    occupancy_resolution: 64    # posed-space occupancy cells along the longest side of the posed body's box
  background: [1.0, 1.0, 1.0]   # RGB of the frames' background

synth_video:                # synthetic walking videos of a synthetic album's subject -> data/synth_video/<album>/<video>/ (true poses in truth.json)
  seconds: 2.0              # video length (the walk cycle loops, moving on)
  fps: 10.0                 # frames per second
  width: 320                # frame width (px)
  height: 256               # frame height (px)
  azimuth_deg: 50.0         # camera direction from the middle of the walk (0 = in front of the walker)
  distance: 4.5             # camera distance (m)
  fov_deg: 40.0             # vertical field of view
  seed: 0                   # background clutter

reenact:                    # a video drives the avatar -> reenact/<subject>/<video>/ (data/<subject>/videos/<video>.mp4|mov|webm)
  size: 512                 # shorter side of the rendered avatar frames = each side-by-side panel's height (landscape) or width (portrait) (px)
  max_frames: 300           # frames read from the video (longer videos are cut)
  pose: {hands: false, min_keypoints: 6}        # MediaPipe keypoints per frame (the pose stage's options)
  fit: {fit_shape: false, refine_rounds: 0}     # the album body fitter per frame: these keys over the bodyfit section (the shape stays the subject's fitted one)
  smoothing:                # One-Euro filter on pose and camera parameters, in frame units
    min_cutoff: 0.004       # cut-off at rest (cycles/frame): lower = smoother when still
    beta: 0.7               # growth of the cut-off with speed: higher = less lag in fast motion
    d_cutoff: 1.0           # cut-off of the speed estimate
  posed: {max_distance: 0.08, round_trip_tolerance: 0.0, occupancy_resolution: 64}   # posed space -> the canonical avatar
  background: [1.0, 1.0, 1.0]   # RGB of the avatar frames' background
