# The whole chain at the smallest settings that still exercise every stage (tiny diffusion
# backend, 3 synthetic photos, a few steps of each trainer): for workflow tests.
subjects:
  micro:
    album: "{results}/data/synth/micro/images"
    class_word: woman
    profile: micro
profiles:
  micro:
    synth: {n_photos: 4, width: 192, height: 256, gt_size: 96, texture_size: 256, supersample: 1, gender: 1.0, occluder_probability: 0.0, framing: [1.0, 0.0, 0.0, 0.0]}
    ingest: {min_side: 96}
    crops: {size: 64}
    diffusion: {base_model: tiny, controlnet: tiny}
    priors: {num_images: 2, resolution: 64, steps: 2, batch_size: 2}
    controlbooth: {max_steps: 2, resolution: 64, sample_steps: 2, checkpoint_every: 1, sample_views: [front]}
    nerf:
      field: {hash_grid: {n_levels: 4, log2_table_size: 12, max_resolution: 64}, hidden_dim: 16, mesh_prior: {grid_resolution: 32}}
      occupancy: {resolution: 16}
      render: {step_size: 0.03}
      export: {turntable_frames: 2, turntable_size: 48, mesh_resolution: 24}
    bodyfit: {global_iters: 5, pose_iters: 5, refine_iters: 5, refine_rounds: 1, silhouette_vertices: 300, contour_points: 50, mask_resolution: 64,
              min_silhouette_iou: 0.6}  # five iterations leave crude fits (IoU 0.64-0.74 here): the chain needs photos to use and hold out
    boothavatar:
      train: {steps: 4, resolution: 16, unet_resolution: 64, checkpoint_every: 2, validate_every: 4, validation_size: 32, log_every: 1}
      weights: {sds: 0.002}
      album: {rays_per_step: 64, samples_per_ray: 8, surface_points_per_step: 64, holdout: 1, refine: {enabled: true}}
      geo: {num_points: 200, batch: 64}
    render: {view_size: 48, texture_size: 128, texture_faces: 3000}
