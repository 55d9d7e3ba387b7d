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


def test_views_score_as_the_composite_a_viewer_sees(body_field, small_cfg):
    """A render scored against its own straight colour and alpha is exact, soft edges included:
    the metrics take the premultiplied colour (the straight one would brighten every half-covered
    edge pixel towards the white background)."""
    from pfavatar.avatar.render import score_views
    from pfavatar.avatar.trainer import render_cameras
    from pfavatar.body.camera import Camera
    from pfavatar.evaluate.metrics import composite

    field, occ = body_field
    view = render_cameras(field, occ, [Camera.orbit(0, 0, 3.0, 40.0, 48, 48, target=(0, 0.88, 0))], small_cfg)[0]
    edge = (view["alpha"] > 0.05) & (view["alpha"] < 0.95)
    assert edge.sum() > 10  # the figure's silhouette has half-covered pixels
    assert abs(composite(view["rgb"], view["alpha"]) - view["composite"]).max() < 2e-3
    assert score_views([view], [(view["rgb"], view["alpha"])])["mean"]["psnr"] > 50
