"""A synthetic subject's look: skin, face, hair and a procedural outfit, baked into a UV texture.

Garment regions are decided on the canonical body (so the outfit moves with the pose):
top (torso + sleeves of some length), bottom (hips down to a hem: shorts, knee or full
length), shoes (feet + ankles), hair (scalp, down to the nape); each garment has a colour
pair and a pattern (solid, stripes, checks, dots) evaluated in canonical 3D coordinates.
The skin uses Anny's MPFB skin masks (lips, eyelids, ears; same UV layout) over a skin
tone, plus painted brows, irises and pupils, so a detector sees a face.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np
import torch

from pfavatar.body.model import Body
from pfavatar.body.raster import interpolate, rasterize_2d

SKIN_TONES = {  # linear-ish sRGB in [0, 1]
    "porcelain": (0.96, 0.82, 0.74), "light": (0.91, 0.74, 0.62), "medium": (0.80, 0.60, 0.46),
    "tan": (0.68, 0.48, 0.34), "brown": (0.50, 0.33, 0.22), "dark": (0.34, 0.22, 0.15),
}
COLOURS = {
    "black": (0.07, 0.07, 0.08), "white": (0.93, 0.93, 0.91), "grey": (0.5, 0.5, 0.52), "navy": (0.1, 0.14, 0.35),
    "blue": (0.15, 0.35, 0.75), "light blue": (0.55, 0.72, 0.9), "red": (0.75, 0.1, 0.12), "burgundy": (0.45, 0.08, 0.15),
    "pink": (0.92, 0.55, 0.68), "orange": (0.93, 0.5, 0.12), "yellow": (0.95, 0.82, 0.2), "olive": (0.42, 0.45, 0.2),
    "green": (0.15, 0.55, 0.3), "teal": (0.1, 0.5, 0.5), "beige": (0.85, 0.76, 0.6), "brown": (0.42, 0.27, 0.15),
    "purple": (0.45, 0.22, 0.6), "denim": (0.25, 0.36, 0.55),
}
HAIR_COLOURS = {"black": (0.05, 0.04, 0.04), "dark brown": (0.2, 0.12, 0.07), "brown": (0.36, 0.22, 0.12),
                "blonde": (0.78, 0.63, 0.38), "red": (0.55, 0.22, 0.1), "grey": (0.6, 0.6, 0.6)}
EYE_COLOURS = {"brown": (0.3, 0.18, 0.08), "blue": (0.25, 0.45, 0.7), "green": (0.3, 0.5, 0.3), "grey": (0.5, 0.55, 0.6)}
PATTERNS = ("solid", "stripes", "checks", "dots")
ARM_BONES = ("shoulder01", "upperarm01", "upperarm02", "lowerarm01", "lowerarm02")
LEG_BONES = ("upperleg01", "upperleg02", "lowerleg01", "lowerleg02")


@dataclass(frozen=True)
class Garment:
    colour: str
    colour2: str
    pattern: str
    period: float  # pattern period (m)


@dataclass(frozen=True)
class Look:
    skin: str
    hair: str
    hair_length: str  # "short" | "long"
    eyes: str
    top: Garment
    sleeve: float  # sleeve length along the arm from the shoulder (m); 0 = sleeveless
    bottom: Garment
    hem: str  # "shorts" | "knee" | "full"
    shoes: Garment

    def to_json(self) -> dict:
        return asdict(self)

    def describe(self) -> str:
        """A short outfit description (e.g. for captions or reports)."""
        sleeve = "sleeveless" if self.sleeve == 0 else "short-sleeved" if self.sleeve < 0.25 else "long-sleeved"
        bottom = {"shorts": "shorts", "knee": "knee-length skirt", "full": "trousers"}[self.hem]
        pat = lambda g: "" if g.pattern == "solid" else f" {g.pattern}"  # noqa: E731
        return (f"{self.hair_length} {self.hair} hair, {sleeve} {self.top.colour}{pat(self.top)} top, "
                f"{self.bottom.colour}{pat(self.bottom)} {bottom}, {self.shoes.colour} shoes")


def sample_look(rng: np.random.Generator, pattern: str = "") -> Look:
    """A random look; `pattern` (one of PATTERNS) fixes that of the top and bottom. The draws are
    the same either way, so fixing the pattern changes nothing else."""
    names = list(COLOURS)

    def garment(pattern_p: float, fixed: str = "") -> Garment:
        c1, c2 = rng.choice(len(names), size=2, replace=False)
        drawn = "solid" if rng.random() > pattern_p else str(rng.choice(PATTERNS[1:]))
        return Garment(names[c1], names[c2], fixed or drawn, float(rng.uniform(0.04, 0.09)))

    return Look(
        skin=str(rng.choice(list(SKIN_TONES))), hair=str(rng.choice(list(HAIR_COLOURS))),
        hair_length=str(rng.choice(["short", "long"])), eyes=str(rng.choice(list(EYE_COLOURS))),
        top=garment(0.5, pattern), sleeve=float(rng.choice([0.0, 0.12, 0.2, 0.55])), bottom=garment(0.3, pattern),
        hem=str(rng.choice(["shorts", "knee", "full"], p=[0.25, 0.25, 0.5])), shoes=garment(0.0),
    )


def _pattern(g: Garment, pos: np.ndarray) -> np.ndarray:
    """(N, 3) colours of garment `g` at canonical positions `pos`."""
    c1, c2 = np.array(COLOURS[g.colour]), np.array(COLOURS[g.colour2])
    x, y, z = pos[:, 0], pos[:, 1], pos[:, 2]
    p = g.period
    if g.pattern == "stripes":
        sel = np.sin(2 * np.pi * y / p) > 0.3
    elif g.pattern == "checks":
        sel = (np.floor(x / p) + np.floor(y / p) + np.floor(z / p)) % 2 == 0
    elif g.pattern == "dots":
        q = (np.stack([x, y, z], 1) / p) % 1.0 - 0.5
        sel = np.linalg.norm(q[:, :2], axis=1) < 0.22
    else:
        sel = np.zeros(len(pos), dtype=bool)
    return np.where(sel[:, None], c2, c1)


def _texture_masks(size: int) -> dict[str, np.ndarray]:
    """Anny's MPFB skin masks resized to the texture (float in [0, 1], UV layout, top row = v 1)."""
    from anny.paths import get_anny_root_dir

    out = {}
    for name in ("lips", "eyelids", "ears"):
        img = cv2.imread(str(get_anny_root_dir() / f"data/mpfb2/textures/mpfb_{name}.jpg"), cv2.IMREAD_GRAYSCALE)
        out[name] = cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
    return out


def bake_texture(body: Body, look: Look, size: int = 1024, rng: np.random.Generator | None = None) -> np.ndarray:
    """The subject's (size, size, 3) float32 UV texture (row 0 = v 1, as `render.sample_texture` reads)."""
    if body.uv is None:
        raise ValueError(f"body model {body.name} has no UVs to bake a texture into")
    rng = rng or np.random.default_rng(0)
    uv = body.uv
    xy = torch.stack([uv[:, 0] * size, (1 - uv[:, 1]) * size], -1)
    frags = rasterize_2d(xy, torch.ones(len(uv)), body.uv_faces, size, size)
    covered = frags.mask.numpy()
    pos = interpolate(frags, body.faces, body.vertices).numpy()[covered]  # each texel's point on the body
    corner = body.faces[torch.as_tensor(frags.face.numpy()[covered]), 0].numpy()
    kp = body.keypoints()[0].numpy()

    col = np.tile(np.array(SKIN_TONES[look.skin], dtype=np.float32), (len(pos), 1))
    col *= 1.0 + 0.04 * rng.standard_normal((len(pos), 1)).astype(np.float32)
    masks = {k: v[covered] for k, v in _texture_masks(size).items()}
    col = col * (1 - 0.55 * masks["lips"][:, None]) + 0.55 * masks["lips"][:, None] * np.array([0.72, 0.3, 0.32])
    col *= (1 - 0.25 * masks["eyelids"])[:, None]
    col *= (1 - 0.1 * masks["ears"])[:, None]
    part = body.part_labels.numpy()[corner]
    _paint_head(col, pos, part, corner, body, look, kp)
    bone = np.array(body.joint_names)[body.skin_indices[:, 0].numpy()[corner]]
    _paint_outfit(col, pos, part, np.array([b.split(".")[0] for b in bone]), look, kp)

    tex = np.zeros((size, size, 3), dtype=np.float32)
    tex[covered] = np.clip(col, 0, 1)
    return _bleed(tex, covered)


def _paint_head(col: np.ndarray, pos: np.ndarray, part: np.ndarray, corner: np.ndarray, body: Body, look: Look,
                kp: np.ndarray) -> None:
    """Brows, eyes and hair on the texels `col` (at body points `pos`, body part `part`)."""
    eye_y, ear_z, ear_y = kp[14:16, 1].mean(), kp[16:18, 2].mean(), kp[16:18, 1].mean()
    head = part == 1
    # Brows: two bands above the eyes on the face.
    brow = head & (pos[:, 2] > ear_z + 0.06) & (pos[:, 1] > eye_y + 0.014) & (pos[:, 1] < eye_y + 0.026) & \
        (np.abs(pos[:, 0]) > 0.008) & (np.abs(pos[:, 0]) < 0.055)
    hair_c = np.array(HAIR_COLOURS[look.hair])
    col[brow] = hair_c * 0.8 + 0.05
    # Eyes: white sclera, iris and pupil around the front-most point of each eyeball.
    for side in ("L", "R"):
        eye = body.extra_regions.get(f"eye_front.{side}")
        if eye is None:
            continue
        ev = body.vertices[eye].numpy()
        centre = ev[np.argmax(ev[:, 2])]
        on_eye = eye.numpy()[corner]
        d = np.linalg.norm(pos - centre, axis=1)
        col[on_eye] = (0.9, 0.88, 0.85)
        col[on_eye & (d < 0.0065)] = EYE_COLOURS[look.eyes]
        col[on_eye & (d < 0.003)] = (0.02, 0.02, 0.02)
    # Hair: the scalp above the hairline in front, down to the nape behind the ears.
    front_line = eye_y + 0.05 + 0.01 * np.sin(pos[:, 0] * 40)
    nape = ear_y - (0.02 if look.hair_length == "short" else 0.10)
    hair = head & (((pos[:, 2] > ear_z) & (pos[:, 1] > front_line)) | ((pos[:, 2] <= ear_z) & (pos[:, 1] > nape)))
    hair &= ~((pos[:, 2] > ear_z - 0.02) & (pos[:, 1] < eye_y + 0.02))  # keep the face and ears clear
    if look.hair_length == "long":  # long hair falls on the upper back and behind the shoulders
        hair |= (part == 0) & (pos[:, 2] < kp[1, 2] - 0.02) & (pos[:, 1] > kp[1, 1] - 0.15) & (np.abs(pos[:, 0]) < 0.14)
    col[hair] = hair_c * (1.0 + 0.15 * np.sin(pos[hair, 0] * 400))[:, None]


def _paint_outfit(col: np.ndarray, pos: np.ndarray, part: np.ndarray, stem: np.ndarray, look: Look, kp: np.ndarray) -> None:
    """Top (with its sleeves and neckline), bottom (to its hem) and shoes; `stem` = each texel's bone name."""
    hip_y, knee_y, ankle_y = kp[[8, 11], 1].mean(), kp[[9, 12], 1].mean(), kp[[10, 13], 1].mean()
    on_arm = np.isin(stem, ARM_BONES)
    on_leg = np.isin(stem, LEG_BONES)
    arm_t = np.zeros(len(pos))
    for s, i in (("l", 5), ("r", 2)):
        sign = 1 if s == "l" else -1
        m = on_arm & (np.sign(pos[:, 0]) == sign)
        direction = np.array([sign * 0.7071, -0.7071, 0.0])
        arm_t[m] = (pos[m] - kp[i]) @ direction
    neck_y = kp[1, 1]
    neckline = (pos[:, 1] > neck_y - 0.05) & (np.abs(pos[:, 0]) < 0.07) & (pos[:, 2] > kp[1, 2])
    torso = (part == 0) & ~on_arm & ~on_leg & (pos[:, 1] > hip_y - 0.02) & (pos[:, 1] < neck_y + 0.02) & ~neckline
    top = torso | (on_arm & (arm_t < look.sleeve) & (look.sleeve > 0))
    if look.sleeve == 0:
        top |= (part == 0) & on_arm & (arm_t < -0.02)
    hem_y = {"shorts": knee_y + 0.18, "knee": knee_y - 0.02, "full": ankle_y + 0.03}[look.hem]
    bottom = (part == 0) & ~on_arm & (pos[:, 1] <= hip_y + 0.04) & (pos[:, 1] > hem_y) & ~top
    shoes = np.isin(part, (4, 5)) | ((part == 0) & (pos[:, 1] < ankle_y + 0.04))
    col[top] = _pattern(look.top, pos[top])
    col[bottom] = _pattern(look.bottom, pos[bottom])
    col[shoes] = _pattern(look.shoes, pos[shoes])


def _bleed(tex: np.ndarray, covered: np.ndarray, iterations: int = 4) -> np.ndarray:
    """Extend colours a few texels past the UV islands so bilinear lookups at seams stay clean."""
    mask = covered.astype(np.uint8)
    kernel = np.ones((3, 3), np.uint8)
    for _ in range(iterations):
        grown = cv2.dilate(tex, kernel)
        new = cv2.dilate(mask, kernel)
        fill = (new > 0) & (mask == 0)
        tex[fill] = grown[fill]
        mask = new
    return tex
