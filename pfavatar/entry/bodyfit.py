"""Rule `bodyfit`: the album body fit -> bodyfit/<subject>/.

fit.json (the fitted body shape and, per photo, pose, camera, keypoint error, silhouette IoU,
used or why not; `pfavatar.body.album_fit.AlbumFit.from_json` reads it back), coverage.json (which
body regions and sides the used photos observed, which the avatar must invent), fit_accuracy.json
(against a synthetic album's ground truth, when there is one), overlay.png (each photo with
its mask outline in green and the fitted body's in red) and manifest.json. With
`source: ground_truth` the true poses, cameras and shape of a synthetic album are written
instead (the oracle that separates fitting error from fusion error).
"""

import json
import math
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from pfavatar.body.config import BodyConfig, body_model
from pfavatar.body.coverage import album_coverage, coverage_lines
from pfavatar.body.album_fit import AlbumFit, PhotoInput
from pfavatar.body.fit import FitConfig, fit_album
from pfavatar.body.fit_terms import silhouette
from pfavatar.config import from_dict
from pfavatar.entry import common
from pfavatar.errors import ConfigError, InputError
from pfavatar.io.atomic import atomic_dir, write_json
from pfavatar.io.images import read_image
from pfavatar.preprocess.pose import world_keypoints


def synthetic_root(album: Path) -> Path | None:
    """The synthetic album folder (holding gt/) of an album's images folder, if it is one."""
    root = Path(album).parent
    return root if (root / "gt" / "photos.json").is_file() else None


def focal_px(f35: float | None, width: int, height: int) -> float | None:
    """Focal length in pixels from a 35 mm-equivalent one (matched on the frame diagonal, 43.27 mm)."""
    return None if not f35 else float(f35) * math.hypot(width, height) / 43.27


def ingest_focals(samples: dict, data_root: Path) -> dict[str, float | None]:
    """EXIF 35 mm-equivalent focal lengths the ingest stage recorded, by photo id."""
    out: dict[str, float | None] = {}
    for s in samples["samples"]:
        report = data_root / Path(s["image"]).parents[1] / "report.json"
        if report.is_file():
            sources = json.loads(report.read_text()).get("sources", {})
            out[s["id"]] = (sources.get(s.get("source", s["id"])) or {}).get("focal_35mm")
    return out


def read_photos(samples: dict, data_root: Path) -> list[PhotoInput]:
    focals = ingest_focals(samples, data_root)
    photos = []
    for s in samples["samples"]:
        if s.get("kind", "photo") != "photo":
            continue
        kp_path = data_root / s["keypoints"]
        try:
            record = json.loads(kp_path.read_text())
            kp = np.asarray(record["body"], dtype=np.float64).reshape(18, 3)
            world = world_keypoints(record)
            face = record.get("face")
            box = None if not face else tuple(float(v) for v in np.asarray(face["box"], dtype=np.float64).reshape(4))
            direction = None if not face or face.get("direction") is None else np.asarray(face["direction"], dtype=np.float64).reshape(3)
            # a face that Face Mesh, run on it, could not find is no proof of a face: on 41 synthetic albums all 28
            # such detections were of heads turned 51-172 degrees from the camera, the only one past 160 a back view
            seen = bool(face) and (direction is not None or "direction" not in face)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InputError(f"{kp_path}: not an OpenPose-18 keypoint file ({exc})") from None
        mask = cv2.imread(str(data_root / s["mask"]), cv2.IMREAD_GRAYSCALE)
        if mask is None:
            raise InputError(f"{data_root / s['mask']}: cannot read the person mask")
        w, h = int(s["width"]), int(s["height"])
        image = read_image(data_root / s["image"], "rgb")
        photos.append(PhotoInput(s["id"], kp, w, h, mask.astype(np.float32) / 255.0, image, focal_px(focals.get(s["id"]), w, h),
                                 face_seen=seen, face_box=box, face_direction=direction, world=world))
    return photos


def given_by_truth(cfg: FitConfig, shape: dict, gt_root: Path | None) -> tuple[dict, FitConfig]:
    """The starting shape and fit config with what `cfg.given` takes from a synthetic album's
    ground truth: its stature as a person types it (to the centimetre), or its whole shape."""
    if cfg.given == "nothing":
        return shape, cfg
    from pfavatar.synth.generator import true_stature

    subject = json.loads((gt_root / "gt" / "subject.json").read_text())
    if cfg.given == "stature":
        return shape, replace(cfg, height_m=round(true_stature(subject), 2))
    return dict(subject["body"]["shape"]), replace(cfg, fit_shape=False, height_m=0.0)


def overlay(fit: AlbumFit, photos: list[PhotoInput], samples: dict, data_root: Path, height: int = 256) -> np.ndarray:
    """Contact sheet: photo, mask outline (green), fitted body outline (red), id and IoU."""
    by_id = fit.by_id()
    paths = {s["id"]: data_root / s["image"] for s in samples["samples"]}
    tiles = []
    for p in photos:
        img = cv2.imread(str(paths[p.id]), cv2.IMREAD_COLOR)
        scale = height / img.shape[0]
        img = cv2.resize(img, (max(1, round(img.shape[1] * scale)), height), interpolation=cv2.INTER_AREA)
        m = (cv2.resize(p.mask, (img.shape[1], height)) > 0.5).astype(np.uint8)
        cnts, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(img, cnts, -1, (0, 200, 0), 1)
        f = by_id.get(p.id)
        text = f"{p.id} not fitted"
        if f is not None and f.pose is not None:
            sil = silhouette(fit.body, f.pose, f.camera.resized(img.shape[1], height)).astype(np.uint8)
            cnts, _ = cv2.findContours(sil, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(img, cnts, -1, (0, 0, 230), 1)
            text = f"{p.id} IoU {f.silhouette_iou:.2f}" + ("" if f.used else " dropped")
        cv2.putText(img, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(img)
    cols = 6
    w = max(t.shape[1] for t in tiles)
    rows = [np.concatenate([cv2.copyMakeBorder(t, 0, 0, 0, w - t.shape[1], cv2.BORDER_CONSTANT, value=(255, 255, 255))
                            for t in tiles[i:i + cols]] + [np.full((height, w, 3), 255, np.uint8)] * (cols - len(tiles[i:i + cols])), 1)
            for i in range(0, len(tiles), cols)]
    return np.concatenate(rows, 0)


def main(argv=None):
    p = common.parser(__doc__, threads=0)
    p.add_argument("--body", required=True, help="resolved `body` config as JSON")
    p.add_argument("--samples", required=True, help="prep/<subject>/samples.json")
    p.add_argument("--data-root", default=".", help="folder the samples.json paths are relative to (results/)")
    p.add_argument("--album", required=True, help="the album folder (a synthetic album has ../gt)")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    common.start(args)
    cfg = common.parse_params(FitConfig, args.params, "bodyfit")
    body_cfg = from_dict(BodyConfig, json.loads(args.body), prefix="body")
    started = time.time()
    data_root = Path(args.data_root)
    samples = json.loads(Path(args.samples).read_text())
    photos = read_photos(samples, data_root)
    model = body_model(body_cfg)
    gt_root = synthetic_root(Path(args.album))
    for key, wanted in (("source", cfg.source != "fitted"), ("given", cfg.given != "nothing")):
        if wanted and gt_root is None:
            raise ConfigError(f"bodyfit.{key}: {getattr(cfg, key)} needs a synthetic album with ground truth; "
                              f"{args.album} has none")
    if cfg.source == "ground_truth":
        from pfavatar.synth.generator import ground_truth_fit

        fit = AlbumFit.from_json(ground_truth_fit(gt_root, [p.id for p in photos]), model)
    else:
        shape, cfg = given_by_truth(cfg, dict(body_cfg.shape), gt_root)
        fit = fit_album(model, shape, body_cfg.canonical, photos, cfg, class_word=samples.get("class_word", ""))
        if cfg.source != "fitted":
            from pfavatar.synth.truth_parts import with_truth

            fit = with_truth(fit, gt_root, cfg.source)
    common.log.info("stature %.3f m (%s)", fit.body.stature, fit.stature.get("source", "?"))
    for f in fit.photos:
        common.log.info("photo %s: keypoint error %.3f, silhouette IoU %.2f, %s", f.id, f.keypoint_error,
                        f.silhouette_iou, "used" if f.used else f"dropped ({f.reason})")
    coverage = album_coverage(fit, {p.id: p.mask for p in photos})
    for line in coverage_lines(coverage):
        common.log.info("%s", line)
    accuracy = None
    if gt_root is not None and body_cfg.model == "anny":
        from pfavatar.evaluate.fit_accuracy import fit_accuracy

        accuracy = fit_accuracy(fit.to_json(), gt_root)
        common.log.info("fit accuracy: %s", accuracy["mean"])
    with atomic_dir(args.out) as tmp:
        write_json(tmp / "fit.json", fit.to_json())
        write_json(tmp / "coverage.json", coverage)
        if accuracy is not None:
            write_json(tmp / "fit_accuracy.json", accuracy)
        cv2.imwrite(str(tmp / "overlay.png"), overlay(fit, photos, samples, data_root))
        write_json(tmp / "manifest.json", common.manifest(
            "bodyfit", cfg, cfg.seed, started, body=json.loads(args.body), shape=fit.body.shape,
            photos_used=sum(f.used for f in fit.photos), photos=len(fit.photos),
            accuracy=accuracy["mean"] if accuracy else None))


if __name__ == "__main__":
    common.run(main)
