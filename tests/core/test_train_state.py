import torch

from pfavatar.io.train_state import has_state, load_state, save_state


def _setup(seed):
    torch.manual_seed(seed)
    net = torch.nn.Linear(3, 2)
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    return net, opt


def test_save_load_roundtrip_continues_identically(tmp_path):
    net, opt = _setup(0)
    g = torch.Generator().manual_seed(5)
    for _ in range(3):
        opt.zero_grad(); net(torch.randn(4, 3, generator=g)).sum().backward(); opt.step()
    save_state(tmp_path / "ck", 3, {"net": net}, opt, {"g": g}, {"history": [1.0]})
    assert has_state(tmp_path / "ck")
    opt.zero_grad(); net(torch.randn(4, 3, generator=g)).sum().backward(); opt.step()
    expected = net.weight.detach().clone()

    net2, opt2 = _setup(1)
    g2 = torch.Generator()
    step, extra = load_state(tmp_path / "ck", {"net": net2}, opt2, {"g": g2})
    assert step == 3 and extra == {"history": [1.0]}
    opt2.zero_grad(); net2(torch.randn(4, 3, generator=g2)).sum().backward(); opt2.step()
    assert torch.equal(net2.weight, expected)
