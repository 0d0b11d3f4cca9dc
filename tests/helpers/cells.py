"""A simulated eye-to-hand cell with rendered ChArUco captures of known ground truth."""

from __future__ import annotations

import cv2
import numpy as np

from ndi_studio.calibration.hand_eye import make_transform


def charuco_cell(n_views=14, seed=0):
    R = np.column_stack([[0, -1, 0], [-1, 0, 0], [0, 0, -1]]).astype(float)
    T_bc = make_transform(R @ rot([1, 0.3, 0], 3), [420, 10, 750])
    T_fb = make_transform(rot([0, 0, 1], 10), [5, -3, 40])
    rng = np.random.default_rng(seed)
    poses = []
    for _ in range(n_views):
        ax = rng.normal(size=3)
        Rf = rot([1, 0, 0], 180) @ rot(ax / np.linalg.norm(ax), rng.uniform(15, 35))
        poses.append(make_transform(Rf, [380 + rng.uniform(-60, 60), rng.uniform(-60, 60), 350 + rng.uniform(-40, 40)]))
    return T_bc, T_fb, poses


def rot(axis, deg):
    return cv2.Rodrigues(np.radians(deg) * np.asarray(axis, float))[0]
