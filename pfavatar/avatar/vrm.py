"""VRM 1.0 (`avatar.vrm`): the rigged GLB plus the `VRMC_vrm` extension avatar platforms read.

The extension maps VRM's humanoid bones onto the glTF nodes of the body's skeleton (one node per
joint, node index = joint index: `pfavatar.avatar.rigged`) and carries the metadata. VRM's own
`licenseUrl` must be the VRM Public License document (three-vrm rejects any other); the body
model's licence, which the mesh and skeleton derive from, goes in `thirdPartyLicenses` and
`otherLicenseUrl`. The permissions are the most restrictive ones: the avatar is a likeness of
the person in the photos. The rest pose is the body's canonical A-pose (VRM prefers a T-pose;
platforms that need one retarget).
"""

from __future__ import annotations

from pfavatar.body.model import Body
from pfavatar.errors import PfavatarError

VRM_LICENSE = "https://vrm.dev/licenses/1.0/"

_FINGERS = {"Thumb": ("Metacarpal", "Proximal", "Distal"), "Index": ("Proximal", "Intermediate", "Distal"),
            "Middle": ("Proximal", "Intermediate", "Distal"), "Ring": ("Proximal", "Intermediate", "Distal"),
            "Little": ("Proximal", "Intermediate", "Distal")}


def _anny_bones() -> dict[str, str]:
    bones = {"hips": "root", "spine": "spine05", "chest": "spine03", "upperChest": "spine01", "neck": "neck01", "head": "head"}
    for side, s in (("left", "L"), ("right", "R")):
        bones |= {f"{side}Eye": f"eye.{s}", f"{side}Shoulder": f"clavicle.{s}", f"{side}UpperArm": f"upperarm01.{s}",
                  f"{side}LowerArm": f"lowerarm01.{s}", f"{side}Hand": f"wrist.{s}", f"{side}UpperLeg": f"upperleg01.{s}",
                  f"{side}LowerLeg": f"lowerleg01.{s}", f"{side}Foot": f"foot.{s}"}
        for i, (finger, parts) in enumerate(_FINGERS.items(), start=1):
            bones |= {f"{side}{finger}{part}": f"finger{i}-{k}.{s}" for k, part in enumerate(parts, start=1)}
    return bones


def _smplx_bones() -> dict[str, str]:
    bones = {"hips": "pelvis", "spine": "spine1", "chest": "spine2", "upperChest": "spine3", "neck": "neck", "head": "head"}
    names = {"Thumb": "thumb", "Index": "index", "Middle": "middle", "Ring": "ring", "Little": "pinky"}
    for side in ("left", "right"):
        bones |= {f"{side}Eye": f"{side}_eye_smplhf", f"{side}Shoulder": f"{side}_collar", f"{side}UpperArm": f"{side}_shoulder",
                  f"{side}LowerArm": f"{side}_elbow", f"{side}Hand": f"{side}_wrist", f"{side}UpperLeg": f"{side}_hip",
                  f"{side}LowerLeg": f"{side}_knee", f"{side}Foot": f"{side}_ankle", f"{side}Toes": f"{side}_foot"}
        for finger, parts in _FINGERS.items():
            bones |= {f"{side}{finger}{part}": f"{side}_{names[finger]}{k}" for k, part in enumerate(parts, start=1)}
    return bones


# body model -> (VRM bone -> joint name, the model's licence, its URL)
BODY_MODELS = {
    "anny": (_anny_bones(), "Anny body model (NAVER LABS Europe), Apache License 2.0",
             "https://www.apache.org/licenses/LICENSE-2.0"),
    "smplx": (_smplx_bones(), "SMPL-X body model (Max Planck Institute for Intelligent Systems), SMPL-X Model License: "
              "non-commercial scientific research only", "https://smpl-x.is.tue.mpg.de/modellicense.html"),
}


def human_bones(body: Body) -> dict[str, int]:
    """VRM humanoid bone name -> node (= joint) index, for the bones the body's skeleton has."""
    if body.name not in BODY_MODELS:
        raise PfavatarError(f"VRM export: no humanoid bone map for body model {body.name!r} (known: {sorted(BODY_MODELS)})")
    index = {n: i for i, n in enumerate(body.joint_names)}
    return {bone: index[joint] for bone, joint in BODY_MODELS[body.name][0].items() if joint in index}


def vrm_extension(body: Body, name: str) -> dict:
    """The `VRMC_vrm` extension object (spec 1.0) of an avatar skinned to `body`."""
    _, licence, licence_url = BODY_MODELS.get(body.name, (None, "", ""))
    bones = human_bones(body)
    return {
        "specVersion": "1.0",
        "meta": {
            "name": name, "version": "1", "authors": ["pfavatar"],
            "licenseUrl": VRM_LICENSE, "thirdPartyLicenses": f"Mesh and skeleton derive from the {licence}.",
            "otherLicenseUrl": licence_url, "avatarPermission": "onlyAuthor", "commercialUsage": "personalNonProfit",
            "allowExcessivelyViolentUsage": False, "allowExcessivelySexualUsage": False,
            "allowPoliticalOrReligiousUsage": False, "allowAntisocialOrHateUsage": False,
            "creditNotation": "required", "allowRedistribution": False, "modification": "prohibited",
        },
        "humanoid": {"humanBones": {bone: {"node": node} for bone, node in bones.items()}},
    }
