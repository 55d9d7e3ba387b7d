import torch

from pfavatar.avatar.geo import GeoConfig, GeoSampler, geo_loss
from pfavatar.nerf.field import AvatarField
from pfavatar.nerf.field import make_optimizer


def test_hinges():
    cfg = GeoConfig(tau_max=10.0, tau_min=1.0, normalize=False)
    assert geo_loss(torch.tensor([12.0]), torch.tensor([0.5]), cfg) == 0
    assert torch.isclose(geo_loss(torch.tensor([7.0]), torch.tensor([3.0]), cfg), torch.tensor(9.0 + 4.0))


def test_off_mesh_points_are_outside_the_body(body):
    cfg = GeoConfig(num_points=3000)
    parts = [tuple(t.numpy() for t in body.part_mesh("left_hand"))]
    s = GeoSampler(parts, (body.vertices.numpy(), body.faces.numpy()), cfg, seed=0)
    from scipy.spatial import cKDTree

    d, _ = cKDTree(body.vertices.numpy()).query(s.off.numpy())
    assert (d > 0.5 * cfg.outside_min).mean() > 0.95
    hand = parts[0][0]
    assert ((s.on.numpy() >= hand.min(0) - 0.01) & (s.on.numpy() <= hand.max(0) + 0.01)).all()


def test_geo_raises_density_on_the_hand_and_lowers_it_off(body, small_nerf):
    torch.manual_seed(0)
    cfg = GeoConfig(tau_max=150.0, tau_min=1.0, num_points=4000, batch=2048)
    parts = [tuple(t.numpy() for t in body.part_mesh("right_hand"))]
    sampler = GeoSampler(parts, (body.vertices.numpy(), body.faces.numpy()), cfg, seed=0)
    field = AvatarField(small_nerf.field)
    field.init_from_mesh(body.vertices.numpy(), body.faces.numpy())
    with torch.no_grad():
        on0, off0 = field.density(sampler.on).mean(), field.density(sampler.off).mean()
    opt = make_optimizer(field, 1e-2, 1e-2)
    g = torch.Generator().manual_seed(0)
    for _ in range(40):
        on, off = sampler.batch(g)
        loss = geo_loss(field.density(on), field.density(off), cfg)
        opt.zero_grad(); loss.backward(); opt.step()
    with torch.no_grad():
        on1, off1 = field.density(sampler.on).mean(), field.density(sampler.off).mean()
    assert on1 > 1.5 * on0, (on0, on1)
    assert off1 < 0.5 * off0, (off0, off1)
