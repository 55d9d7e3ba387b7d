"""Wall time of `snakemake prep/<subject>` on a 15-photo album of real photographs.

The album is built from scikit-image's astronaut photo, cropped, flipped, scaled and
truncated the way OOTD photos are; results go to a temporary folder. Prints seconds.
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import skimage.data

ROOT = Path(__file__).resolve().parents[1]


def build_album(folder: Path, n: int = 15) -> None:
    rng = np.random.default_rng(0)
    img = skimage.data.astronaut()[:, :, ::-1]
    folder.mkdir(parents=True)
    for i in range(n):
        x = img[:, ::-1] if i % 2 else img
        top = int(rng.integers(0, 40))
        bottom = int(rng.integers(300, 512))
        x = x[top:bottom, int(rng.integers(0, 60)) : 512 - int(rng.integers(0, 60))]
        s = float(rng.uniform(0.8, 2.5))
        x = cv2.resize(x, None, fx=s, fy=s)
        cv2.imwrite(str(folder / f"IMG_{i:04d}.jpg"), x)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        build_album(tmp / "album")
        (tmp / "subject.yaml").write_text(f"subjects:\n  bench:\n    album: {tmp / 'album'}\npaths:\n  results: {tmp / 'results'}\n")
        t = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", "--quiet", "--configfile",
                        str(ROOT / "config/config.yaml"), str(tmp / "subject.yaml"), "--", "prep/bench"],
                       cwd=ROOT, check=False, capture_output=True, text=True)
        if proc.returncode:
            sys.exit(proc.stdout[-3000:] + proc.stderr[-3000:])
        wall = time.perf_counter() - t
        report = (tmp / "results" / "prep" / "bench" / "report.txt").read_text()
    print(report)
    print(f"prep/ wall time for a 15-photo album: {wall:.1f} s")


if __name__ == "__main__":
    main()
