"""Registry: workflow stage name -> its typed config dataclass ("module:Class").

The whole config is validated at workflow load by building every stage's dataclass for
every subject (defaults <- profile <- subject overrides), so a bad key or value fails
before any rule runs, with a message naming it.
"""

from __future__ import annotations

import importlib

STAGES: dict[str, str] = {
    "ingest": "pfavatar.preprocess.ingest:IngestConfig",
    "segment": "pfavatar.preprocess.segment:SegmentConfig",
    "pose": "pfavatar.preprocess.pose:PoseConfig",
    "crops": "pfavatar.preprocess.crops:CropsConfig",
    "captions": "pfavatar.preprocess.captions:CaptionsConfig",
    "body": "pfavatar.body.config:BodyConfig",
    "synth": "pfavatar.synth.config:SynthConfig",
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


def stage_class(stage: str) -> type:
    module, _, name = STAGES[stage].partition(":")
    return getattr(importlib.import_module(module), name)
