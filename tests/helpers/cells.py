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


def eye_in_hand_cell(n_views=20, seed=0):
    """A camera on the flange (T_flange_camera) looking down at a board on the table
    (T_base_board), and flange poses above it turned 20–40° about random axes."""
    T_fc = make_transform(rot([0, 0, 1], 90) @ rot([1, 0.2, 0], 4), [0.0, 45.0, 70.0])
    T_bb = make_transform(rot([0, 0, 1], 20), [380.0, -60.0, 5.0])
    rng = np.random.default_rng(seed)
    centre = T_bb[:3, :3] @ np.array([50.0, 70.0, 0.0]) + T_bb[:3, 3]
    poses = []
    for _ in range(n_views):
        ax = rng.normal(size=3)
        Rf = rot([1, 0, 0], 180) @ rot(ax / np.linalg.norm(ax), rng.uniform(20, 40))
        height = rng.uniform(380, 460)
        # the camera's axis (the flange's z, nearly) through the board's centre
        cam = centre - height * Rf[:, 2]
        poses.append(make_transform(Rf, cam - Rf @ T_fc[:3, 3]))
    return T_fc, T_bb, poses


def corner_views(mode, X, Y, poses, camera, spec, noise_px=0.0, seed=0, moved=(), pose_noise=(0.0, 0.0),
                 board_moved=(), blurred=(), screen=None):
    """Views of the board's corners projected exactly by the chain X, Y (then Gaussian
    pixel noise), with the PnP board pose of each: (ViewRecords, Observations, PnP
    poses). ``noise_px``: one value or one per view; ``moved``: {view index: mm added to
    the recorded flange x} (wrong robot poses); ``pose_noise``: (mm, degrees) of honest
    Gaussian noise on every recorded flange pose; ``board_moved``: {view index: mm the
    board slipped along its x on the flange for that view}; ``blurred``: {view index:
    px of corner noise} (a blurred image); ``screen``: CalibrationParams to leave out,
    as detection does, the views whose own PnP pose does not fit their corners."""
    from ndi_studio.calibration.calibrate import ViewRecord, pnp_fits
    from ndi_studio.calibration.refine import Observation, camera_board

    rng = np.random.default_rng(seed)
    P = spec.corner_points()
    K, dist = camera.matrix(), np.zeros(5)
    noise = np.broadcast_to(np.asarray(noise_px, dtype=float), (len(poses),))
    views, obs, pnp = [], [], []
    for i, T in enumerate(poses):
        Yi = Y.copy()
        if i in dict(board_moved):
            Yi[:3, 3] += Yi[:3, :3] @ np.array([dict(board_moved)[i], 0.0, 0.0])
        Tcb = camera_board(mode, X, Yi, T)
        px, _ = cv2.projectPoints(P, cv2.Rodrigues(Tcb[:3, :3])[0], Tcb[:3, 3], K, dist)
        sd = dict(blurred).get(i, noise[i])
        px = px.reshape(-1, 2) + (rng.normal(0.0, sd, (len(P), 2)) if sd else 0.0)
        _, rv, tv = cv2.solvePnP(P, px, K, dist, flags=cv2.SOLVEPNP_IPPE)
        rv, tv = cv2.solvePnPRefineLM(P, px, K, dist, rv, tv)
        recorded = T.copy()
        recorded[0, 3] += dict(moved).get(i, 0.0)
        if pose_noise[0] or pose_noise[1]:
            ax = rng.normal(size=3)
            recorded[:3, :3] = recorded[:3, :3] @ rot(ax / np.linalg.norm(ax), rng.normal(0.0, pose_noise[1]))
            recorded[:3, 3] += rng.normal(0.0, pose_noise[0], 3)
        rec = ViewRecord(f"view_{i:02d}", len(P))
        back, _ = cv2.projectPoints(P, rv, tv, K, dist)
        rec.pnp_px = float(np.sqrt(np.mean(np.sum((back.reshape(-1, 2) - px) ** 2, axis=1))))
        views.append(rec)
        if screen is not None and not pnp_fits(rec, screen):     # as detection leaves such a view out
            continue
        obs.append(Observation(f"view_{i:02d}", recorded, P, px))
        pnp.append(make_transform(cv2.Rodrigues(rv)[0], tv.ravel()))
    return views, obs, pnp
