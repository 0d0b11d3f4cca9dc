"""Recovery studies of the hand-eye outlier test on simulated cells with known truth:
honest noise only (0.3–1 px corners, 0.2–1 mm / 0.01–0.05° pose noise, per view), and
the same with 0–3 bad views (a wrong robot pose, the board moved on the flange, a
blurred image). Used by the tests and by bench/bench_handeye.py."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ndi_studio.calibration.calibrate import CalibrationParams, solve
from ndi_studio.calibration.camera import Camera
from ndi_studio.calibration.charuco import BoardSpec

from .cells import charuco_cell, corner_views

CAM = Camera(1400.0, 1400.0, 640.0, 480.0, width=1280, height=960)
SPEC = BoardSpec()


@dataclass
class Trial:
    seed: int
    bad: dict[int, str]          # view index → kind
    dropped: set[int]

    @property
    def missed(self) -> set[int]:
        return set(self.bad) - self.dropped

    @property
    def false_drops(self) -> set[int]:
        return self.dropped - set(self.bad)


def trial(seed: int, n_bad: int | None = None, n_views: int = 20, pose_mm=(10.0, 30.0), board_mm=(8.0, 15.0),
          blur_px=(6.0, 10.0)) -> Trial:
    """One simulated capture set: honest noise drawn per set and per view, then
    ``n_bad`` bad views (None: seed % 4) of random kinds and sizes in the given ranges."""
    T_bc, T_fb, poses = charuco_cell(n_views=n_views, seed=seed)
    rng = np.random.default_rng(2000 + seed)
    noise = rng.uniform(0.3, 1.0, n_views)
    pm = rng.uniform(0.2, 1.0)
    n_bad = seed % 4 if n_bad is None else n_bad
    idx = [int(i) for i in rng.choice(n_views, n_bad, replace=False)]
    kinds = [str(k) for k in rng.choice(["wrong pose", "moved board", "blurred image"], n_bad)]
    sign = lambda: float(rng.choice([-1.0, 1.0]))   # noqa: E731
    moved = {i: sign() * rng.uniform(*pose_mm) for i, k in zip(idx, kinds) if k == "wrong pose"}
    board = {i: sign() * rng.uniform(*board_mm) for i, k in zip(idx, kinds) if k == "moved board"}
    blur = {i: rng.uniform(*blur_px) for i, k in zip(idx, kinds) if k == "blurred image"}
    params = CalibrationParams()
    views, obs, pnp = corner_views("eye_to_hand", T_bc, T_fb, poses, CAM, SPEC, noise_px=noise, seed=seed,
                                   pose_noise=(pm, pm / 20.0), moved=moved, board_moved=board, blurred=blur,
                                   screen=params)
    cal = solve(views, obs, pnp, CAM, SPEC, params)
    return Trial(seed, dict(zip(idx, kinds)), {int(v.name[-2:]) for v in cal.views if not v.used})
