"""The refined hand-eye calibration (calibration/refine.py, calibrate.py, verdict.py):
recovery of a known cell in both setups, outlier views, the verdict."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from ndi_studio.calibration.calibrate import CalibrationParams, solve
from ndi_studio.calibration.camera import Camera
from ndi_studio.calibration.charuco import BoardSpec
from ndi_studio.calibration.verdict import rotation_diversity_deg
from tests.helpers.cells import charuco_cell, corner_views, eye_in_hand_cell, rot

CAM = Camera(1400.0, 1400.0, 640.0, 480.0, width=1280, height=960)
SPEC = BoardSpec()


def _errors(T, truth):
    D = T[:3, :3].T @ truth[:3, :3]
    return (float(np.linalg.norm(T[:3, 3] - truth[:3, 3])),
            float(np.degrees(np.linalg.norm(cv2.Rodrigues(np.ascontiguousarray(D))[0]))))   # exact near 0


def _cell(mode, seed=1, n=20):
    if mode == "eye_to_hand":
        return charuco_cell(n_views=n, seed=seed)
    return eye_in_hand_cell(n_views=n, seed=seed)


@pytest.mark.parametrize("mode", ["eye_to_hand", "eye_in_hand"])
def test_noise_free_corners_give_the_cell_back_exactly(mode):
    X, Y, poses = _cell(mode)
    cal = solve(*corner_views(mode, X, Y, poses, CAM, SPEC), CAM, SPEC, CalibrationParams(mode=mode))
    mm, deg = _errors(cal.transform, X)
    assert mm < 1e-6 and deg < 1e-6
    assert _errors(cal.board, Y)[0] < 1e-6
    assert cal.verdict.quality == "good" and cal.views_used == 20 and cal.refined.converged


@pytest.mark.parametrize("mode", ["eye_to_hand", "eye_in_hand"])
def test_noisy_corners_within_half_a_millimetre_and_a_twentieth_of_a_degree(mode):
    X, Y, poses = _cell(mode, seed=2)
    cal = solve(*corner_views(mode, X, Y, poses, CAM, SPEC, noise_px=0.2, seed=7), CAM, SPEC,
                CalibrationParams(mode=mode))
    mm, deg = _errors(cal.transform, X)
    assert mm < 0.5 and deg < 0.05, (mm, deg)
    assert cal.views_used == 20 and cal.verdict.quality == "good", cal.verdict.reasons
    assert 0.1 < cal.reprojection_px < 0.4                      # ≈ 0.2 px × √2 per corner
    assert 0 < cal.refined.std_mm < 0.5 and cal.refined.std_deg < 0.05
    # every closed form is a start; the refinement beats each of them
    rows = [r for r in cal.solvers if "refined_px" in r]
    assert len(rows) >= 4 and all(r["refined_px"] <= r["closed_form_px"] + 1e-9 for r in rows)


@pytest.mark.parametrize("mode", ["eye_to_hand", "eye_in_hand"])
def test_views_with_a_wrong_robot_pose_are_named_and_dropped(mode):
    X, Y, poses = _cell(mode, seed=3)
    views, obs, pnp = corner_views(mode, X, Y, poses, CAM, SPEC, noise_px=0.2, seed=1, moved={4: 30.0, 13: -15.0})
    cal = solve(views, obs, pnp, CAM, SPEC, CalibrationParams(mode=mode))
    dropped = {v.name: v for v in cal.views if not v.used}
    assert set(dropped) == {"view_04", "view_13"}
    assert all(v.reason.startswith("outlier") and v.chain_mm > 10 for v in dropped.values())
    mm, deg = _errors(cal.transform, X)
    assert mm < 0.5 and deg < 0.1            # 18 views left (eye-in-hand: 0.07° measured)
    assert any("view_04" in a and "view_13" in a for a in cal.verdict.advice)


@pytest.mark.parametrize("seed", range(8))
def test_every_bad_view_is_found_and_no_good_one_dropped(seed):
    """0-3 bad views (a wrong pose 10-30 mm, the board moved 8-15 mm on the flange, a
    blurred image: 6-10 px corners) among 20 with honest, uneven noise."""
    from tests.helpers.handeye_recovery import trial

    t = trial(seed, n_bad=seed % 4)
    assert not t.missed and not t.false_drops, (t.bad, t.dropped)


@pytest.mark.parametrize("seed", range(50, 56))
def test_honest_noise_drops_no_view(seed):
    from tests.helpers.handeye_recovery import trial

    t = trial(seed, n_bad=0)
    assert not t.dropped, t.dropped


def test_a_sixteen_view_set_with_one_clear_outlier_keeps_its_good_views():
    """The real 16-view set's kind, rendered as corners: uneven views (0.3-1.5 px, 0.5 mm
    pose noise) and one view 39 mm off the chain. Only that one is dropped, and the
    result lies within 1.5 mm / 0.1° of the reprojection optimum over the set with that
    clear outlier left out (the issue's reference), and nearer the truth than the robust
    fit to every corner of all 16 views."""
    from ndi_studio.calibration.calibrate import _best_fit
    from tests.helpers.handeye_recovery import CAM as C, SPEC as S

    X, Y, poses = charuco_cell(n_views=16, seed=11)
    noise = np.random.default_rng(5).uniform(0.3, 1.5, 16)
    views, obs, pnp = corner_views("eye_to_hand", X, Y, poses, C, S, noise_px=noise, seed=4, moved={9: 39.0},
                                   pose_noise=(0.5, 0.03))
    cal = solve(views, obs, pnp, C, S, CalibrationParams())
    assert [v.name for v in cal.views if not v.used] == ["view_09"]
    keep = [k for k in range(16) if k != 9]
    ref, _, _ = _best_fit("eye_to_hand", [obs[k] for k in keep], [pnp[k] for k in keep], C)
    mm, deg = _errors(cal.transform, ref.X)
    assert mm < 1.5 and deg < 0.1, (mm, deg)
    every, _, _ = _best_fit("eye_to_hand", obs, pnp, C)
    assert _errors(cal.transform, X)[1] < _errors(every.X, X)[1]
    assert all(v.sigma_ratio is not None for v in cal.views if v.used)


def test_few_views_turning_about_one_axis_are_poor():
    X, Y, poses = charuco_cell(n_views=20, seed=4)
    axis = [0.0, 0.0, 1.0]
    base = poses[0]
    one_axis = [base.copy() for _ in range(5)]
    for k, T in enumerate(one_axis):
        T[:3, :3] = base[:3, :3] @ rot(axis, 6 * k)
    assert rotation_diversity_deg(one_axis) < 1.0
    cal = solve(*corner_views("eye_to_hand", X, Y, one_axis, CAM, SPEC, noise_px=0.2), CAM, SPEC, CalibrationParams())
    assert cal.verdict.quality == "poor"
    text = " ".join(cal.verdict.reasons)
    assert "rotation diversity" in text and "views used 5" in text
    assert any("two different axes" in a for a in cal.verdict.advice)


def test_the_uncertainty_at_the_part_is_honest_when_the_robot_poses_are_noisy():
    """16 views whose recorded poses are off by 0.5 mm / 0.03° (each view's corners move
    together): the error of the point at the working distance, against the truth, is
    about the view-clustered 1 σ the verdict judges, while the covariance that takes
    every corner as independent is several times too small."""
    from ndi_studio.calibration.calibrate import board_distance
    from ndi_studio.calibration.hand_eye import invert
    from ndi_studio.calibration.refine import refine
    from ndi_studio.calibration.verdict import uncertainty
    from tests.helpers.handeye_recovery import CAM as C, SPEC as S

    ratio_views, ratio_independent = [], []
    for seed in range(12):
        X, Y, poses = charuco_cell(n_views=16, seed=100 + seed)
        noise = np.random.default_rng(seed).uniform(0.3, 1.0, 16)
        views, obs, pnp = corner_views("eye_to_hand", X, Y, poses, C, S, noise_px=noise, seed=seed,
                                       pose_noise=(0.5, 0.03))
        fit = refine("eye_to_hand", X, Y, obs, C)               # the optimum, whatever the start
        u = uncertainty(fit, float(np.median([board_distance("eye_to_hand", fit.X, fit.Y, o) for o in obs])))
        p = np.array([0.0, 0.0, u.distance_mm, 1.0])
        err = float(np.linalg.norm((invert(X) @ fit.X @ p)[:3] - p[:3]))
        ratio_views.append(err / u.part_mm_views)
        ratio_independent.append(err / u.part_mm_independent)
    rms = (lambda z: float(np.sqrt(np.mean(np.square(z)))))
    assert 0.5 < rms(ratio_views) < 1.8, ratio_views
    assert rms(ratio_independent) > 2.5, ratio_independent
