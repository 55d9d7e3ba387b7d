"""The avatar's NeRF: hash-grid radiance field, occupancy grid, volume renderer, exports.

    field = AvatarField(cfg.field); field.init_from_mesh(body.vertices, body.faces)
    occ = OccupancyGrid(cfg.occupancy, field=field); occ.fill_from_field(field)
    out = render(field, occ, camera_or_(origins, dirs), bg_color, cfg.render, generator)
    # out: rgb (H, W, 3), opacity, depth (along the ray), [normal], samples_per_ray, ...
    occ.update(field, step, generator)          # every cfg.occupancy.update_every steps
    save_field(path, field, occ); field, occ = load_field(path)
    write_turntable(path, field, occ, cfg.export); write_glb(path, *extract_mesh(field))
"""

from pfavatar.nerf.checkpoint import load_field, save_field
from pfavatar.nerf.config import NerfConfig
from pfavatar.nerf.field import AvatarField
from pfavatar.nerf.occupancy import OccupancyGrid
from pfavatar.nerf.render import background_color, render, render_rays

__all__ = ["AvatarField", "NerfConfig", "OccupancyGrid", "background_color", "load_field", "render", "render_rays",
           "save_field"]
