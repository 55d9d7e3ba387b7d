"""Diffusion: backends (SD 1.5 + OpenPose ControlNet, or the built-in tiny model), CPPL prior
sets, ControlBooth personalization, its sample grid, and the guidance wrapper SDS uses.

- backends: DiffusionConfig, load_components, make_pipeline (hub id / local folder / "tiny")
- priors: PriorsConfig, generate_priors, prior_set_name (priors/<class>_<hash>/)
- controlbooth: ControlBoothConfig, ControlBooth (L_rec + lambda_cppl L_cppl, LoRA/full, resume)
- guidance: GuidanceModel.load(backend, "controlbooth/<subject>"), predict_noise with CFG
"""
