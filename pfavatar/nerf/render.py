"""Volume rendering of a field: RGB, opacity, depth and normal images, differentiable in the field.

Rays are clipped to the field's bounding box and marched with a uniform step (stratified jitter
when a generator is given). Candidates in empty occupancy cells are skipped; the rest are
marched in blocks of `march_block` samples per ray without gradients to find where each ray's
transmittance falls below `early_stop_transmittance`; only the samples before that point are
composited (re-evaluated with gradients when the field is being trained). Compositing uses the
exact piecewise-constant quadrature: alpha_i = 1 - exp(-sigma_i dt), T_i = exp(-sum_{j<i} sigma_j dt).
Everything is vectorized over rays and samples; the only Python loops are over ray chunks and
march blocks.

A field is any module with `bbox_min`, `bbox_max` (3,), `forward(x) -> (sigma, rgb)`,
`density(x) -> sigma` and (for normal images) `normals(x, create_graph)`.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from pfavatar.nerf.config import RenderConfig


def ray_aabb(origins: torch.Tensor, dirs: torch.Tensor, bbox_min: torch.Tensor, bbox_max: torch.Tensor):
    """Slab test: entry and exit distances (R,), entry clamped at 0; hit where exit > entry."""
    d = torch.where(dirs.abs() < 1e-9, torch.full_like(dirs, 1e-9), dirs)
    ta = (bbox_min - origins) / d
    tb = (bbox_max - origins) / d
    t0 = torch.minimum(ta, tb).amax(dim=-1).clamp(min=0.0)
    t1 = torch.maximum(ta, tb).amin(dim=-1)
    return t0, t1, t1 > t0


def background_color(mode: str, generator: torch.Generator | None = None) -> torch.Tensor:
    """Solid background (3,): 'random' (a new colour per call, from `generator`), 'white', 'black'."""
    if mode == "random":
        return torch.rand(3, generator=generator)
    if mode == "white":
        return torch.ones(3)
    if mode == "black":
        return torch.zeros(3)
    raise ValueError(f"unknown background mode {mode!r}")


def _field_requires_grad(field) -> bool:
    return torch.is_grad_enabled() and any(p.requires_grad for p in field.parameters())


def _march(field, pts, valid, dt, cfg: RenderConfig, with_color: bool):
    """Early ray termination without gradients: which candidates are composited.

    Returns the kept mask (R, S) and, when `with_color`, the kept samples' (ray, step, sigma, rgb)
    from the same evaluation (inference needs no second pass). Also the number of evaluations.
    On the CPU rays are marched in blocks of `march_block` samples (rays that stopped are not
    evaluated further); on an accelerator in one block, since each block costs a host sync
    (the kept samples are the same either way).
    """
    R, S = valid.shape
    block = cfg.march_block if pts.device.type == "cpu" else S
    keep = torch.zeros_like(valid)
    tau = torch.zeros(R, device=pts.device)
    active = torch.ones(R, dtype=torch.bool, device=pts.device)
    tau_max = -math.log(cfg.early_stop_transmittance)
    found, evaluated = [], 0
    with torch.no_grad():
        for s0 in range(0, S, block):
            last = s0 + block >= S
            blk = valid[:, s0 : s0 + block] & active[:, None]
            r, c = blk.nonzero(as_tuple=True)
            if r.numel() == 0:
                if last or not bool(valid[:, s0 + block :].any()):
                    break
                continue
            x = pts[r, s0 + c]
            if with_color:
                sig, rgb = field(x)
            else:
                sig = field.density(x)
            evaluated += r.numel()
            od = torch.zeros(blk.shape, device=pts.device, dtype=sig.dtype).index_put((r, c), sig * dt)
            before = tau[:, None] + od.cumsum(dim=1) - od  # optical depth in front of each sample
            kb = blk & (before < tau_max)
            keep[:, s0 : s0 + block] = kb
            if with_color:
                sel = kb[r, c]
                found.append((r[sel], (s0 + c)[sel], sig[sel], rgb[sel]))
            tau = tau + od.sum(dim=1)
            active = active & (tau < tau_max)
            if not last and not bool(active.any()):
                break
    return keep, found, evaluated


def _composite(r, s, sigma, rgb, t, dt, n_rays, n_steps, normals=None):
    """Alpha compositing of samples given by (ray, step) indices; differentiable in sigma, rgb."""
    od = sigma * dt
    pad = torch.zeros(n_rays, n_steps, device=sigma.device, dtype=sigma.dtype).index_put((r, s), od)
    before = (pad.cumsum(dim=1) - pad)[r, s]
    w = torch.exp(-before) * (1.0 - torch.exp(-od))
    out = {
        "rgb": torch.zeros(n_rays, 3, device=sigma.device, dtype=rgb.dtype).index_add(0, r, w[:, None] * rgb),
        "opacity": torch.zeros(n_rays, device=sigma.device, dtype=w.dtype).index_add(0, r, w),
        "depth": torch.zeros(n_rays, device=sigma.device, dtype=w.dtype).index_add(0, r, w * t[r, s]),
    }
    if normals is not None:
        out["normal"] = torch.zeros(n_rays, 3, device=sigma.device, dtype=w.dtype).index_add(0, r, w[:, None] * normals)
    return out


def _render_chunk(field, occupancy, o, d, cfg: RenderConfig, generator, normals: bool, stats: dict, steps: int | None):
    R = o.shape[0]
    dev = o.device
    t0, t1, hit = ray_aabb(o, d, field.bbox_min.to(dev), field.bbox_max.to(dev))
    if generator is not None:  # one draw per ray on every device: the same numbers everywhere
        jitter = torch.rand(R, generator=generator).to(dev)
    else:
        jitter = torch.full((R,), 0.5, device=dev)
    rays = None
    if dev.type == "cpu":  # reading the device costs nothing here: march only the rays that hit the box, as far as the longest
        rays = hit.nonzero(as_tuple=True)[0]
        if rays.numel() == 0:
            return _empty(R, dev, normals)
        o, d, t0, t1, hit, jitter = o[rays], d[rays], t0[rays], t1[rays], hit[rays], jitter[rays]
        steps = None
    dt = cfg.step_size
    if steps is None:  # sized from the rays: reads the device once
        steps = int(math.ceil(float((t1 - t0).clamp(min=0).max()) / dt))
    S = max(1, min(cfg.max_steps, steps))
    t = t0[:, None] + (torch.arange(S, device=dev)[None, :] + jitter[:, None]) * dt
    valid = (t < t1[:, None]) & hit[:, None]
    pts = o[:, None, :] + t[..., None] * d[:, None, :]
    stats["candidates"] = stats["candidates"] + valid.sum()
    if occupancy is not None:
        valid = valid & occupancy.occupied_at(pts)
    stats["occupied"] = stats["occupied"] + valid.sum()
    train = _field_requires_grad(field)
    if cfg.early_stop_transmittance > 0:
        keep, found, n_eval = _march(field, pts, valid, dt, cfg, with_color=not train and not normals)
        stats["evaluated"] += n_eval
    else:
        keep, found = valid, []
    if found:
        r, s, sigma, rgb = (torch.cat(v) for v in zip(*found))
    else:
        r, s = keep.nonzero(as_tuple=True)
        if r.numel() == 0:
            return _empty(R, dev, normals)
        sigma, rgb = field(pts[r, s])
        stats["evaluated"] += r.numel()
    stats["kept"] += r.numel()
    nrm = field.normals(pts[r, s], create_graph=train) if normals else None
    comp = _composite(r, s, sigma, rgb, t, dt, len(o), S, nrm)
    if rays is None:
        return comp
    full = _empty(R, dev, normals)
    return {k: full[k].to(v.dtype).index_put((rays,), v) for k, v in comp.items()}


def _empty(R: int, dev, normals: bool) -> dict:
    out = {"rgb": torch.zeros(R, 3, device=dev), "opacity": torch.zeros(R, device=dev), "depth": torch.zeros(R, device=dev)}
    if normals:
        out["normal"] = torch.zeros(R, 3, device=dev)
    return out


def steps_through_box(origin, bbox, step_size: float) -> int:
    """Samples per ray enough for every ray from `origin` (3,) through the box (lo, hi): a ray
    enters no nearer than the box and leaves no farther than its farthest corner. Host arithmetic
    only, so a camera's render needs no device read to size its arrays."""
    o, lo, hi = (np.asarray(v, dtype=np.float64) for v in (origin, *bbox))
    near = np.linalg.norm(np.maximum(0.0, np.maximum(lo - o, o - hi)))
    far = np.linalg.norm(np.maximum(np.abs(lo - o), np.abs(hi - o)))
    return int(math.ceil((far - near) / step_size)) + 1


def render_rays(field, occupancy, origins: torch.Tensor, dirs: torch.Tensor, bg_color=None,
                cfg: RenderConfig | None = None, generator: torch.Generator | None = None,
                normals: bool = False, steps: int | None = None) -> dict:
    """Render rays of any leading shape (..., 3) (unit directions). Returns images of that shape:
    rgb (..., 3) over `bg_color` (3,) or (..., 3) (default black), opacity (...), depth (...)
    (distance along the ray, weighted by opacity), normal (..., 3) (world, opacity-weighted) when
    `normals`, and the float stats samples_per_ray (composited), evaluated_per_ray (field
    evaluations, including the marching pass), candidates_per_ray (dense sampling in the bbox).
    `steps`: candidate samples per ray (capped at `max_steps`) when the caller knows a bound
    (`steps_through_box`); by default each chunk reads it from the rays, a host sync.
    """
    cfg = cfg or RenderConfig()
    shape = origins.shape[:-1]
    o = origins.reshape(-1, 3).float()
    d = dirs.reshape(-1, 3).float()
    stats = {"candidates": 0, "occupied": 0, "evaluated": 0, "kept": 0}  # the first two stay on the device
    chunks = [
        _render_chunk(field, occupancy, o[i : i + cfg.chunk_rays], d[i : i + cfg.chunk_rays], cfg, generator, normals, stats, steps)
        for i in range(0, o.shape[0], cfg.chunk_rays)
    ]
    out = {k: torch.cat([c[k] for c in chunks]) for k in chunks[0]}
    bg = torch.zeros(3) if bg_color is None else torch.as_tensor(bg_color, dtype=out["rgb"].dtype)
    bg = bg.to(o.device).reshape(-1, 3) if bg.numel() > 3 else bg.to(o.device)
    out["rgb"] = out["rgb"] + (1.0 - out["opacity"])[:, None] * bg
    result = {k: v.reshape(*shape, *v.shape[1:]) for k, v in out.items()}
    n = max(1, o.shape[0])
    result["samples_per_ray"] = stats["kept"] / n
    result["evaluated_per_ray"] = stats["evaluated"] / n
    result["candidates_per_ray"] = stats["candidates"] / n
    result["occupied_per_ray"] = stats["occupied"] / n
    return result


def render(field, occupancy, camera, bg_color=None, cfg: RenderConfig | None = None,
           generator: torch.Generator | None = None, normals: bool = False) -> dict:
    """Render a `pfavatar.body.camera.Camera` (or an (origins, dirs) pair) -> images (H, W, ...)."""
    steps = None
    if isinstance(camera, tuple):
        origins, dirs = camera
    else:
        origins, dirs = camera.rays(device=field.bbox_min.device)
        box = getattr(field, "host_bbox", None)
        if box is not None:
            steps = steps_through_box(camera.c2w[:3, 3].tolist(), box, (cfg or RenderConfig()).step_size)
    return render_rays(field, occupancy, origins, dirs, bg_color, cfg, generator, normals, steps)
