"""The stand-in accelerator behaves like CUDA where the product relies on it: same numbers as
the CPU, a device mismatch raises, host syncs are counted."""

import numpy as np
import pytest
import torch

from pfavatar.testing.accelerator import StandinAccelerator, StandinTensor


def _net(seed: int = 0) -> torch.nn.Module:
    torch.manual_seed(seed)
    return torch.nn.Sequential(torch.nn.Linear(4, 16), torch.nn.ReLU(), torch.nn.Linear(16, 3))


def test_linear_forward_backward_and_adam_equal_the_cpu():
    x = torch.randn(32, 4, generator=torch.Generator().manual_seed(1))
    ref = _net()
    ref_opt = torch.optim.Adam(ref.parameters(), 1e-2)
    for _ in range(3):
        ref_opt.zero_grad()
        ref(x).square().mean().backward()
        ref_opt.step()
    with StandinAccelerator() as acc:
        net = _net().to(acc.device)
        assert all(isinstance(p, StandinTensor) and p.device == acc.device for p in net.parameters())
        opt = torch.optim.Adam(net.parameters(), 1e-2)
        for _ in range(3):
            opt.zero_grad()
            net(x.to(acc.device)).square().mean().backward()
            opt.step()
        assert all(p.grad.device == acc.device for p in net.parameters())
        got = {k: v.cpu() for k, v in net.state_dict().items()}
    for k, v in ref.state_dict().items():
        assert torch.equal(got[k], v), k


def test_mixing_devices_raises_like_cuda():
    with StandinAccelerator() as acc:
        net = _net().to(acc.device)
        with pytest.raises(RuntimeError, match="same device"):
            net(torch.randn(2, 4))
        d = torch.ones(3, device=acc.device)
        with pytest.raises(RuntimeError, match="same device"):
            d + torch.ones(3)
        with pytest.raises(RuntimeError, match="generator"):
            torch.rand(3, generator=torch.Generator(), device=acc.device)
        with pytest.raises(TypeError, match="numpy"):
            d.numpy()
        # what CUDA allows: a CPU 0-dim scalar, CPU index tensors, copies across devices
        assert (d * torch.tensor(2.0)).device == acc.device
        assert d[torch.tensor([0, 2])].device == acc.device
        assert torch.tensor([1.0, 2.0], device=acc.device).device == acc.device
        assert d.cpu().device.type == "cpu"


def test_host_syncs_are_counted():
    with StandinAccelerator() as acc:
        d = torch.arange(6.0, device=acc.device)
        m = d > 2
        (d * 2).sum()
        torch.isfinite(d).all()
        assert acc.total_syncs == 0  # device-side work does not sync
        float(d.sum())
        bool(m.any())
        d.tolist()
        d.cpu()
        m.nonzero()
        d[m]
        np.testing.assert_array_equal(d.cpu().numpy(), np.arange(6.0))
        assert acc.total_syncs == 7
        assert acc.syncs["_local_scalar_dense"] == 2 and acc.syncs["nonzero"] == 1
        assert acc.syncs["index with a boolean mask"] == 1
