"""The untextured baseline of the render stage is the field BoothAvatar started from: the same
seed draws the same MLPs (so the same colour), whatever the stage ran before it."""

from types import SimpleNamespace

import torch

from pfavatar.entry.avatar import untextured
from pfavatar.nerf.field import AvatarField


def test_the_untextured_body_is_boothavatars_starting_field(small_cfg, standin_mesh):
    verts, faces = standin_mesh
    body = SimpleNamespace(vertices=torch.as_tensor(verts, dtype=torch.float32), faces=torch.as_tensor(faces))
    torch.manual_seed(7)
    start = AvatarField(small_cfg.field)  # as BoothAvatar draws it from its seed
    start.init_from_mesh(body.vertices.numpy(), body.faces.numpy())
    torch.rand(1000)  # whatever ran before
    fresh, _ = untextured(small_cfg, body, small_cfg.occupancy, torch.device("cpu"), seed=7)
    torch.rand(10)
    copied, _ = untextured(small_cfg, body, small_cfg.occupancy, torch.device("cpu"), seed=7, prior_of=start)
    for field in (fresh, copied):
        for name in ("density_net.0.weight", "color_net.2.bias", "log_bias", "bbox_max"):
            assert torch.equal(field.state_dict()[name], start.state_dict()[name]), name
    other, _ = untextured(small_cfg, body, small_cfg.occupancy, torch.device("cpu"), seed=8, prior_of=start)
    assert not torch.equal(other.color_net[2].bias, start.color_net[2].bias)
