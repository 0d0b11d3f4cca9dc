"""The scanner camera's intrinsics (pixels) as captures.json gives them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Camera:
    """Pinhole intrinsics in pixels and OpenCV distortion coefficients; ``width`` and
    ``height`` (px) the image size the intrinsics belong to, when captures.json says."""

    fx: float
    fy: float
    cx: float
    cy: float
    dist: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    width: int | None = None
    height: int | None = None

    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])
