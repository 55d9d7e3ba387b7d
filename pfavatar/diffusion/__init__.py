"""Diffusion: backends (SD 1.5 + OpenPose ControlNet, or a built-in random model), CPPL prior
sets, ControlBooth personalization, its sample grid, and the guidance wrapper SDS uses.

- backends: DiffusionConfig, load_components, make_pipeline (hub id / local folder / a built-in
  random backend: "tiny" (test-sized) or "random-sd15" (SD 1.5's architectures); builtin builds them)
- priors: PriorsConfig, generate_priors, prior_set_name (priors/<class>_<hash>/)
- controlbooth: ControlBoothConfig, ControlBooth (L_rec + lambda_cppl L_cppl, LoRA/full, resume)
- guidance: GuidanceModel.load(backend, "controlbooth/<subject>"), predict_noise with CFG
"""
