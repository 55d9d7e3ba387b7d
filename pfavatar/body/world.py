"""The one world convention of pfavatar, written once.

- Units: metres.
- Axes: right-handed, +Y up. The canonical body's feet rest on the plane y = 0 and it is
  centred on x = z = 0.
- Facing: the canonical body faces +Z; its left side is +X, its right side is -X.
- Cameras: OpenCV convention in camera space (+x right, +y down, +z forward into the scene);
  extrinsics are world-to-camera; pixel centres sit at integer + 0.5.
- Azimuth 0 is a camera on +Z looking at the front of the body; azimuth 90 is on +X (the
  body's left side); elevation is positive above the target.

Body models convert their native frames (Anny is Z-up) at their boundary (`pfavatar.body.anny_model.ANNY_TO_WORLD`).
"""

from __future__ import annotations

import numpy as np

UP = np.array([0.0, 1.0, 0.0])
FRONT = np.array([0.0, 0.0, 1.0])
LEFT = np.array([1.0, 0.0, 0.0])
