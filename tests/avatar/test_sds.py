import math

import torch

from oracle import oracle_predictor
from pfavatar.avatar.sds import SDSConfig, sds_loss, timestep_range, weight


def _abar(T=1000):
    betas = torch.linspace(0.00085**0.5, 0.012**0.5, T) ** 2
    return torch.cumprod(1 - betas, 0)


def test_gradient_equals_weighted_residual():
    abar = _abar()
    x = torch.randn(2, 4, 8, 8, requires_grad=True)
    t = torch.tensor([100, 700])
    fixed = torch.randn(2, 4, 8, 8)
    g = torch.Generator().manual_seed(0)
    res = sds_loss(x, lambda xt, tt, s: s * fixed, abar, t, guidance_scale=2.0, generator=g)
    res.loss.backward()
    noise = torch.randn(x.shape, generator=torch.Generator().manual_seed(0))
    expected = (1 - abar[t]).view(-1, 1, 1, 1) * (2.0 * fixed - noise) / 2  # mean over batch: loss/B
    assert torch.allclose(x.grad, expected, atol=1e-5)
    assert not res.skipped


def test_guidance_scale_is_passed_to_the_predictor():
    abar = _abar()
    x = torch.zeros(1, 3, 4, 4, requires_grad=True)
    seen = []
    sds_loss(x, lambda a, b, s: seen.append(s) or torch.zeros_like(a), abar, torch.tensor([500]), 4.5)
    assert seen == [4.5]


def test_nonfinite_guard_skips():
    abar = _abar()
    x = torch.zeros(1, 3, 4, 4, requires_grad=True)
    bad = torch.full((1, 3, 4, 4), float("nan"))
    r = sds_loss(x, lambda a, b, s: bad, abar, torch.tensor([10]), 7.5)
    assert r.skipped
    r.loss.backward()
    assert torch.count_nonzero(x.grad) == 0


def test_grad_clip_bounds_norm():
    abar = _abar()
    x = torch.zeros(1, 3, 8, 8, requires_grad=True)
    big = torch.full((1, 3, 8, 8), 100.0)
    r = sds_loss(x, lambda a, b, s: big, abar, torch.tensor([900]), 1.0, weighting="uniform", grad_clip=1.0)
    r.loss.backward()
    assert x.grad.norm().item() <= 1.0 + 1e-4
    assert r.grad_norm <= 1.0 + 1e-4


def test_oracle_gradient_points_at_target():
    abar = _abar()
    gt = torch.rand(1, 3, 8, 8)
    x = torch.zeros(1, 3, 8, 8, requires_grad=True)
    r = sds_loss(x, oracle_predictor(gt, abar), abar, torch.tensor([500]), 7.5)
    r.loss.backward()
    # descending the gradient moves x towards gt
    assert torch.sum(-x.grad * (gt - x.detach())) > 0


def test_timestep_annealing():
    cfg = SDSConfig()
    lo0, hi0 = timestep_range(cfg, 0, 1000, 1000)
    lo1, hi1 = timestep_range(cfg, 1000, 1000, 1000)
    assert lo0 == lo1 == 20 and hi0 == 980 and hi1 == 500


def test_weightings():
    a = torch.tensor([0.25])
    assert math.isclose(weight(a, "sds").item(), 0.75)
    assert math.isclose(weight(a, "snr_sqrt").item(), math.sqrt(0.25 * 0.75), rel_tol=1e-6)
