"""Captions: "<prefix> <token> <class>, <attributes>, <view>, <framing>" per image and crop.

The view and framing phrases come from the keypoints, so they are right for each photo
(front / back / left side / right side; full body / knees up / upper body / face close-up).
A captions file in the subject's folder overrides any image's caption, and a captioner
(local vision-language model or an OpenAI-compatible endpoint) can add a description.
"""

from __future__ import annotations

import base64
import json
import urllib.request
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Protocol

import cv2
import numpy as np

from pfavatar.config import Positive
from pfavatar.errors import ConfigError, InputError


@dataclass(frozen=True)
class CaptionsConfig:
    token: str = "sks"  # rare identifier token bound to the subject
    prefix: str = "a photo of"  # caption start
    view_phrases: bool = True  # add the view and framing phrases derived from keypoints
    side_ratio: Positive = 0.45  # shoulder width / torso length below which a view is "side"
    file: str = "captions.yaml"  # per-image overrides {image file stem: caption}, next to the album folder
    captioner: Literal["none", "openai", "local_vlm"] = "none"  # extra description source (default offline)
    endpoint: str = ""  # OpenAI-compatible base URL, e.g. http://localhost:8000/v1 (captioner: openai)
    model: str = ""  # model name (openai) or local folder (local_vlm)
    api_key_env: str = "OPENAI_API_KEY"  # environment variable holding the API key (openai)
    query: str = (
        "Describe this person's outfit, hairstyle and visible accessories in at most 15 words, "
        "as a comma-separated list of attributes. No sentence, no pose, no background."
    )  # the question asked to the captioner
    timeout_s: Positive = 60.0  # captioner request timeout

    def __post_init__(self):
        if not self.token.isalnum():
            raise ValueError(f"token must be alphanumeric, got {self.token!r}")
        if self.captioner == "openai" and not (self.endpoint and self.model):
            raise ValueError("captioner 'openai' needs endpoint and model")
        if self.captioner == "local_vlm" and not self.model:
            raise ValueError("captioner 'local_vlm' needs model (a local folder)")


def view_phrase(body: np.ndarray, side_ratio: float) -> str:
    """front / back / left side / right side view, from which joints are seen and their order."""
    ok = body[:, 2] > 0
    face = int(ok[[0, 14, 15]].sum())
    if ok[2] and ok[5]:
        width = body[5, 0] - body[2, 0]  # L minus R shoulder x: positive when facing the camera
        hips = [i for i in (8, 11) if ok[i]]
        torso = (
            float(np.mean([body[i, 1] for i in hips]) - (body[2, 1] + body[5, 1]) / 2) if hips else abs(width) * 2.0
        )
        if torso > 0 and abs(width) / torso < side_ratio:
            return _side(ok)
        if face == 0 or width < 0:
            return "back view"
        return "front view"
    if face >= 2:
        return "front view"
    if ok[16] != ok[17]:
        return _side(ok)
    return "back view" if face == 0 else "front view"


def _side(ok: np.ndarray) -> str:
    """Which side faces the camera: the ear (or eye) that is seen without its twin."""
    if (ok[17] and not ok[16]) or (ok[15] and not ok[14]):
        return "left side view"
    if (ok[16] and not ok[17]) or (ok[14] and not ok[15]):
        return "right side view"
    return "side view"


def framing_phrase(body: np.ndarray, kind: str) -> str:
    ok = body[:, 2] > 0
    if kind == "head":
        return "face close-up"
    if ok[10] or ok[13]:
        return "full body"
    if ok[9] or ok[12]:
        return "knees up"
    if ok[8] or ok[11] or ok[2] or ok[5]:
        return "upper body"
    return "face close-up"


def compose(cfg: CaptionsConfig, class_word: str, attributes: list[str], body: np.ndarray | None, kind: str,
            description: str = "") -> str:
    parts = [f"{cfg.prefix} {cfg.token} {class_word}".strip()]
    parts += [a for a in attributes if a]
    if description:
        parts.append(description.strip().rstrip("."))
    if cfg.view_phrases and body is not None:
        parts += [view_phrase(body, cfg.side_ratio), framing_phrase(body, kind)]
    return ", ".join(parts)


def load_overrides(path: Path) -> dict[str, str]:
    """{image stem: caption} from a YAML file; absent file -> no overrides."""
    import yaml

    if not path.is_file():
        return {}
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(data, dict) or not all(isinstance(v, str) for v in data.values()):
        raise InputError(f"{path}: must map image names (without extension) to caption strings")
    return {str(Path(str(k)).stem): v for k, v in data.items()}


class Captioner(Protocol):
    def describe(self, rgb: np.ndarray) -> str:
        """uint8 RGB photo -> short attribute description."""


class OpenAICaptioner:
    """Any OpenAI-compatible chat-completions endpoint that accepts image_url content."""

    def __init__(self, cfg: CaptionsConfig):
        import os

        self.cfg = cfg
        self.key = os.environ.get(cfg.api_key_env, "")

    def describe(self, rgb: np.ndarray) -> str:
        ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        url = "data:image/png;base64," + base64.b64encode(png.tobytes()).decode()
        body = {
            "model": self.cfg.model,
            "messages": [{"role": "user", "content": [
                {"type": "text", "text": self.cfg.query},
                {"type": "image_url", "image_url": {"url": url}},
            ]}],
            "max_tokens": 60,
            "temperature": 0,
        }
        req = urllib.request.Request(
            self.cfg.endpoint.rstrip("/") + "/chat/completions",
            data=json.dumps(body).encode(),
            headers={"Content-Type": "application/json", **({"Authorization": f"Bearer {self.key}"} if self.key else {})},
        )
        try:
            with urllib.request.urlopen(req, timeout=self.cfg.timeout_s) as resp:
                reply = json.loads(resp.read())
            return str(reply["choices"][0]["message"]["content"]).strip()
        except (OSError, KeyError, IndexError, ValueError) as exc:
            raise ConfigError(f"captions.endpoint: captioner request to {self.cfg.endpoint} failed ({exc})") from None


class LocalVLMCaptioner:
    """A local transformers image-text-to-text model folder (e.g. a LLaVA / Qwen-VL checkpoint)."""

    def __init__(self, cfg: CaptionsConfig):
        from transformers import pipeline

        if not Path(cfg.model).is_dir():
            raise ConfigError(f"captions.model: {cfg.model} is not a local model folder")
        self.pipe = pipeline("image-text-to-text", model=cfg.model, local_files_only=True)
        self.cfg = cfg

    def describe(self, rgb: np.ndarray) -> str:
        from PIL import Image

        msgs = [{"role": "user", "content": [{"type": "image", "image": Image.fromarray(rgb)},
                                             {"type": "text", "text": self.cfg.query}]}]
        out = self.pipe(text=msgs, max_new_tokens=60, return_full_text=False)
        return str(out[0]["generated_text"]).strip()


def make_captioner(cfg: CaptionsConfig) -> Captioner | None:
    backends = {"openai": OpenAICaptioner, "local_vlm": LocalVLMCaptioner}
    return backends[cfg.captioner](cfg) if cfg.captioner in backends else None
