"""The GPU path on a CPU-only machine: the BoothAvatar stage (its entry point, tiny backend, album
term, L_geo, validation, a checkpoint, a kill and a resume, occupancy updates) and then render,
export, try-on and an animation frame, all on the stand-in accelerator
(`pfavatar.testing.accelerator`), which raises on any CPU tensor mixed into device work and
counts host syncs. The loss history must equal an all-CPU run's."""

import json
from dataclasses import replace

import pytest

from pfavatar.config import to_dict
from pfavatar.io.loss_log import read_loss_log
from pfavatar.testing.accelerator import StandinAccelerator

PARAMS = {"train": {"steps": 3, "checkpoint_every": 1, "validate_every": 1, "log_every": 1, "validation_size": 16,
                    "resolution": 16, "unet_resolution": 64, "seed": 5},
          "geo": {"num_points": 500, "batch": 128}, "weights": {"sds": 0.01}, "personalized": False,
          "album": {"rays_per_step": 64, "samples_per_ray": 8, "surface_points_per_step": 64, "photo_vote": "area",
                    "fill_weight": 1.0}}  # the optional album terms too
KILL_AT = 2  # the first stand-in run is killed after step 2 (checkpoint at step 2), resumed, and runs step 2
MAX_SYNCS_PER_STEP = 3


class Killed(Exception):
    pass


def _nerf_cfg(small_nerf):
    return replace(small_nerf, occupancy=replace(small_nerf.occupancy, update_every=2))


def _run_entry(tmp, album, nerf, device, monkeypatch, acc=None, kill_at=None):
    """`pfavatar.entry.boothavatar.main` on `device`; returns the trainer it built (and a dict of
    per-step host syncs and row devices when `acc` counts them)."""
    import pfavatar.entry.boothavatar as entry
    from pfavatar.avatar.trainer import BoothAvatar

    root, _, fit = album
    (tmp / "fit.json").write_text(json.dumps(fit.to_json()))
    built, seen = [], {"syncs": [], "row_devices": set()}

    class Recording(BoothAvatar):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            built.append(self)

        def train_step(self, step, total):
            before = acc.total_syncs if acc is not None else 0
            row = super().train_step(step, total)
            if acc is not None:
                seen["syncs"].append((step, acc.total_syncs - before, dict(acc.syncs)))
                seen["row_devices"] |= {row[k].device.type for k in ("loss", "sds", "geo", "photo", "silhouette")}
            return row

        def train(self, work, validate=None, stop_after=None, fingerprint=""):
            history = super().train(work, validate=validate, stop_after=kill_at, fingerprint=fingerprint)
            if kill_at is not None:
                raise Killed
            return history

    monkeypatch.setattr(entry, "BoothAvatar", Recording)
    backend = {"base_model": "tiny", "controlnet": "tiny", "builtin_cache": str(tmp.parent / "tiny"), "device": device}
    argv = ["--params", json.dumps(PARAMS), "--nerf", json.dumps(to_dict(nerf)), "--body", "{}", "--backend", json.dumps(backend),
            "--samples", str(root / "samples.json"), "--fit", str(tmp / "fit.json"), "--controlbooth", str(tmp / "none"),
            "--data-root", str(root), "--work", str(tmp / "work"), "--out", str(tmp / "out")]
    try:
        entry.main(argv)
    except Killed:
        pass
    return built[-1], seen


def _on(device, *modules):
    for m in modules:
        for name, t in [*m.named_parameters(), *m.named_buffers()]:
            assert t.device.type == device.type, f"{type(m).__name__}.{name} on {t.device}"


def test_every_stage_runs_on_the_accelerator(body, small_nerf, album, tmp_path, monkeypatch):
    from pfavatar.avatar.animation import render_posed
    from pfavatar.avatar.posed import PosedRenderConfig
    from pfavatar.avatar.render import protocol_cameras, write_avatar_files, RenderOutputsConfig
    from pfavatar.avatar.saved import load_avatar
    from pfavatar.avatar.trainer import BoothAvatarConfig, TrainConfig
    from pfavatar.avatar.tryon import EditConfig, TryOn, TryOnConfig
    from pfavatar.body.config import BodyConfig
    from pfavatar.body.walk import anny_walk
    from pfavatar.config import from_dict
    from pfavatar.nerf.config import ExportConfig

    nerf = _nerf_cfg(small_nerf)
    cpu_dir, dev_dir = tmp_path / "cpu", tmp_path / "standin"
    cpu_dir.mkdir(), dev_dir.mkdir()
    _run_entry(cpu_dir, album, nerf, "cpu", monkeypatch)
    cpu_history = read_loss_log(cpu_dir / "out")

    with StandinAccelerator() as acc:
        dev = acc.device
        killed, seen = _run_entry(dev_dir, album, nerf, "standin", monkeypatch, acc, kill_at=KILL_AT)
        assert killed.step == KILL_AT and (dev_dir / "work" / "state").is_dir()
        _on(dev, killed.field, killed.occupancy)
        resumed, seen2 = _run_entry(dev_dir, album, nerf, "standin", monkeypatch, acc)
        # everything trained lives on the device, also after the resume
        _on(dev, resumed.field, resumed.occupancy)
        assert resumed.geo.on.device.type == resumed.geo.off.device.type == resumed.album.device.type == dev.type
        assert all(s["exp_avg"].device.type == s["step"].device.type == dev.type for s in resumed.optimizer.state.values())
        assert seen["row_devices"] == {dev.type} and seen2["row_devices"] == {dev.type}  # loss terms computed there
        # the same numbers as the CPU, resumed from the step-2 checkpoint (step 2 updates the occupancy grid)
        assert [s for s, *_ in seen2["syncs"]] == [2]
        history = read_loss_log(dev_dir / "out")
        # equal up to rounding: attention takes torch's generic (math) path off the CPU
        assert [{k: v for k, v in r.items() if not isinstance(v, float)} for r in history] == \
            [{k: v for k, v in r.items() if not isinstance(v, float)} for r in cpu_history]
        assert [{k: v for k, v in r.items() if isinstance(v, float)} for r in history] == \
            [pytest.approx({k: v for k, v in r.items() if isinstance(v, float)}, rel=1e-5) for r in cpu_history]
        assert any(r["step"] % nerf.occupancy.update_every == 0 and r["step"] > 0 for r in history)  # occupancy updates ran
        for step, n, _ in seen["syncs"] + seen2["syncs"]:
            assert n <= MAX_SYNCS_PER_STEP, f"step {step}: {n} host syncs ({seen['syncs']})"

        # render + export (views, turntable, mesh, rigged mesh) from the trained avatar, on the device
        nerf_out = replace(nerf, export=ExportConfig(turntable_frames=2, turntable_size=16, mesh_resolution=24))
        saved = load_avatar(dev_dir / "out", BodyConfig(), dev)
        field, occupancy, avatar_body = saved.field, saved.occupancy, saved.body
        _on(dev, field, occupancy)
        cams = protocol_cameras(avatar_body, 16, None)
        files = dev_dir / "files"
        files.mkdir()
        views = write_avatar_files(files, field, occupancy, cams, RenderOutputsConfig(view_size=16), nerf_out, avatar_body, "standin")
        assert len(views) == 4 and (files / "turntable.mp4").is_file() and (files / "avatar_rigged.glb").is_file()

        # try-on: two steps of a region edit
        booth = from_dict(BoothAvatarConfig, PARAMS, prefix="boothavatar")
        tryon_cfg = TryOnConfig(train=TrainConfig(steps=2, validate_every=0, checkpoint_every=0, resolution=16, unet_resolution=64))
        edit = EditConfig(prompt="a red shirt", region="upper_body")
        trainer = TryOn(tryon_cfg, edit, booth, nerf, avatar_body, start=(field, occupancy), device=dev)
        trainer.train(dev_dir / "tryon")
        _on(dev, trainer.field, trainer.original, trainer.region)
        assert trainer.preserve_points.device.type == dev.type

        # one animation frame
        avatar = load_avatar(dev_dir / "out", BodyConfig(), dev)
        pose = anny_walk(avatar.body, 15.0).poses[0]
        frame = render_posed(avatar, pose, cams[0], nerf.render, PosedRenderConfig())
        assert frame["rgb"].shape == (16, 16, 3) and frame["opacity"].max() > 0
