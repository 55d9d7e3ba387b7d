import pytest
import torch


@pytest.fixture(scope="session")
def body():
    from pfavatar.body.config import build_body

    return build_body()


@pytest.fixture(scope="session")
def outfit_colors(body) -> torch.Tensor:
    """Vertex colours of a simple synthetic outfit: skin head/hands, red top, blue trousers, dark shoes."""
    y = body.vertices[:, 1]
    top = float(y.max())
    c = torch.empty(len(y), 3)
    c[:] = torch.tensor([0.2, 0.3, 0.7])
    c[y > 0.52 * top] = torch.tensor([0.85, 0.15, 0.15])
    c[y < 0.06 * top] = torch.tensor([0.1, 0.1, 0.1])
    skin = body.region_mask("head") | body.region_mask("hands")
    c[skin] = torch.tensor([0.92, 0.72, 0.58])
    return c


@pytest.fixture(scope="session")
def small_nerf():
    from pfavatar.nerf.config import FieldConfig, HashGridConfig, NerfConfig, OccupancyConfig, RenderConfig

    return NerfConfig(
        field=FieldConfig(hash_grid=HashGridConfig(n_levels=8, log2_table_size=14, max_resolution=256), hidden_dim=32),
        occupancy=OccupancyConfig(resolution=32, update_every=8, warmup_steps=0),
        render=RenderConfig(step_size=0.03, max_steps=100),
    )
