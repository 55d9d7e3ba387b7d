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
    from pfavatar.nerf.config import FieldConfig, HashGridConfig, MeshPriorConfig, NerfConfig, OccupancyConfig, RenderConfig

    # 3 cm render steps: a shell as wide as a third of a step (not the 3 mm one of real runs) keeps
    # the body's edge from falling between samples
    prior = MeshPriorConfig(shell_width=0.01, surface_offset=0.0, grid_resolution=96)
    return NerfConfig(
        field=FieldConfig(hash_grid=HashGridConfig(n_levels=8, log2_table_size=14, max_resolution=256), hidden_dim=32,
                          mesh_prior=prior),
        occupancy=OccupancyConfig(resolution=32, update_every=8, warmup_steps=0),
        render=RenderConfig(step_size=0.03, max_steps=100),
    )


@pytest.fixture(scope="session")
def album(tmp_path_factory):
    """A 4-photo synthetic album with its samples.json and true fit: (results root, album folder, fit)."""
    import json

    from pfavatar.body.anny_model import AnnyModel
    from pfavatar.body.album_fit import AlbumFit
    from pfavatar.synth.generator import album_samples, generate, ground_truth_fit
    from pfavatar.synth.config import SynthConfig

    root = tmp_path_factory.mktemp("results")
    out = root / "data" / "tiny"
    out.mkdir(parents=True)
    generate(SynthConfig(n_photos=4, width=96, height=128, gt_size=96, texture_size=256, supersample=1,
                         occluder_probability=0.0, framing=(1.0, 0.0, 0.0, 0.0)), "tiny", out)
    samples = album_samples(out, root)
    ids = [s["id"] for s in samples["samples"]]
    (root / "samples.json").write_text(json.dumps(samples))
    fit = AlbumFit.from_json(ground_truth_fit(out, ids), AnnyModel())
    return root, out, fit


