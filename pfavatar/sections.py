"""The config sections: top-level key of config/config.yaml -> its typed dataclass ("module:Class").

A section is a block of settings, not a rule: `body`, `nerf` and `diffusion` are read by several
rules (which rule reads which section is the stage table, `pfavatar.stages`). The whole config is
validated at workflow load by building every section's dataclass for every subject (defaults <-
profile <- subject overrides), so a bad key or value fails before any rule runs, naming it.
"""

from __future__ import annotations

import importlib

SECTIONS: dict[str, str] = {
    "ingest": "pfavatar.preprocess.ingest:IngestConfig",
    "segment": "pfavatar.preprocess.segment:SegmentConfig",
    "pose": "pfavatar.preprocess.pose:PoseConfig",
    "crops": "pfavatar.preprocess.crops:CropsConfig",
    "captions": "pfavatar.preprocess.captions:CaptionsConfig",
    "body": "pfavatar.body.config:BodyConfig",
    "synth": "pfavatar.synth.config:SynthConfig",
    "bodyfit": "pfavatar.body.fit:FitConfig",
    "diffusion": "pfavatar.diffusion.backends:DiffusionConfig",
    "priors": "pfavatar.diffusion.priors:PriorsConfig",
    "controlbooth": "pfavatar.diffusion.controlbooth:ControlBoothConfig",
    "nerf": "pfavatar.nerf.config:NerfConfig",
    "boothavatar": "pfavatar.avatar.trainer:BoothAvatarConfig",
    "render": "pfavatar.avatar.render:RenderOutputsConfig",
    "tryon": "pfavatar.avatar.tryon:TryOnConfig",
    "evaluate": "pfavatar.evaluate.models:EvaluateConfig",
    "animate": "pfavatar.avatar.animation:AnimateConfig",
    "synth_video": "pfavatar.synth.video:SynthVideoConfig",
    "reenact": "pfavatar.avatar.reenact:ReenactConfig",
}


def section_class(section: str) -> type:
    module, _, name = SECTIONS[section].partition(":")
    return getattr(importlib.import_module(module), name)
