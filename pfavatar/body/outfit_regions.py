"""Outfit regions of the canonical body (what a try-on edit may change), derived from part labels.

The body models label only head, hands and feet (Anny's segmentation; SMPL-X's skinning), so the
clothing regions are built from those labels and the skeleton, once, here:

- upper_body: the unlabelled "body" vertices of the arms (dominant skinning joint in a shoulder's
  chain) and of the trunk above the waist (hips + 1/4 of the way up to the shoulders, about the
  navel): a top or jacket;
- lower_body: the rest of the "body" label (trunk below the waist and the legs): trousers, skirt;
- shoes: the feet labels;
- hair: the head label minus the face region (scalp, back of the head, ears); no model has a hair
  label, and hair grows out of this part of the head.
"""

from __future__ import annotations

from typing import Literal, get_args

import torch

from pfavatar.body.model import PARTS

OutfitRegion = Literal["upper_body", "lower_body", "shoes", "hair"]
OUTFIT_REGIONS: tuple[str, ...] = get_args(OutfitRegion)
WAIST_FRACTION = 0.25  # waist height: this fraction of the way from the hip joints up to the shoulder joints


def _chain(parents: list[int], roots: list[int]) -> torch.Tensor:
    """(J,) bool: the roots and every joint below them."""
    inside = torch.zeros(len(parents), dtype=torch.bool)
    inside[roots] = True
    for j, p in enumerate(parents):
        if p >= 0 and inside[p]:
            inside[j] = True
    return inside


def limb_labels(body) -> torch.Tensor:
    """(V,) int: the limb each canonical vertex moves with (its dominant skinning joint's chain):
    0 trunk and head, 1 left arm, 2 right arm, 3 left leg, 4 right leg."""
    dominant = body.skin_indices.gather(1, body.skin_weights.argmax(dim=1, keepdim=True))[:, 0]
    labels = torch.zeros(len(dominant), dtype=torch.long)
    for i, root in enumerate(("l_shoulder", "r_shoulder", "l_hip", "r_hip"), start=1):
        labels[_chain(body.parents, [body.joint_index(root)])[dominant]] = i
    return labels


def outfit_mask(body, region: str) -> torch.Tensor:
    """(V,) bool mask of an outfit region of `body`'s canonical mesh."""
    if region == "shoes":
        return body.region_mask("feet")
    if region == "hair":
        return body.region_mask("head") & ~body.region_mask("face")
    if region not in OUTFIT_REGIONS:
        raise KeyError(f"unknown outfit region {region!r}; known: {OUTFIT_REGIONS}")
    trunk_and_limbs = body.part_labels == PARTS.index("body")
    arms = _chain(body.parents, [body.joint_index("l_shoulder"), body.joint_index("r_shoulder")])
    dominant = body.skin_indices.gather(1, body.skin_weights.argmax(dim=1, keepdim=True))[:, 0]
    on_arm = arms[dominant]
    hips = body.joints[[body.joint_index("l_hip"), body.joint_index("r_hip")], 1].mean()
    shoulders = body.joints[[body.joint_index("l_shoulder"), body.joint_index("r_shoulder")], 1].mean()
    above_waist = body.vertices[:, 1] >= hips + WAIST_FRACTION * (shoulders - hips)
    upper = trunk_and_limbs & (on_arm | above_waist)
    return upper if region == "upper_body" else trunk_and_limbs & ~upper
