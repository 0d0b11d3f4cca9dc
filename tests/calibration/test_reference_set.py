"""ROS-Industrial industrial_calibration's own 16-view ChArUco set (../shared/data/handeye_icd,
a static camera, the board on the wrist), detected and calibrated for real (issue 38):
the verdict, the file written, the figures compared with the reference's own measures,
and the distance of the written result from an independent, tighter re-optimisation."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from scipy.optimize import least_squares

from ndi_studio.calibration import refine as rf
from ndi_studio.calibration.calibrate import CalibrationParams, _detect_views
from ndi_studio.calibration.hand_eye import load_captures
from ndi_studio.job.calibration import calibrate_captures
from tests.helpers import SHARED

DATA = SHARED / "data" / "handeye_icd"


@pytest.fixture(scope="module")
def reference(tmp_path_factory, shared_data):
    """One calibration of the set, written as ``ndi-studio calibrate`` writes it; the
    detected corners of every view (a missing shared/ fails, as the suite's fixture says)."""
    out = tmp_path_factory.mktemp("icd") / "hand_eye.json"
    cal, path, _ = calibrate_captures(DATA, out, mode="eye_to_hand")
    doc, cam, spec = load_captures(DATA)
    _, obs, _ = _detect_views(DATA, doc, cam, spec, CalibrationParams())
    return cal, path, obs, cam


def _optimum(obs, cam, X0, Y0):
    """The minimiser of the plain squared reprojection error of every corner over both
    unknowns: Levenberg-Marquardt from a start 20 mm / 1° away, tolerances at 1e-15."""
    nudge = rf.from_vec(np.r_[np.radians([1.0, 0.0, 0.0]), 20.0, 0.0, 0.0])

    def fun(p):
        return np.concatenate(rf.reprojections("eye_to_hand", rf.from_vec(p[:6]), rf.from_vec(p[6:]), obs, cam)).ravel()

    sol = least_squares(fun, np.r_[rf.to_vec(X0 @ nudge), rf.to_vec(Y0)], method="lm", xtol=1e-15, ftol=1e-15,
                        gtol=1e-15, max_nfev=20000)
    return rf.from_vec(sol.x[:6]), sol.fun


def test_the_reference_set_is_accepted_and_written(reference):
    cal, path, _, _ = reference
    assert cal.verdict.quality in ("good", "marginal"), cal.verdict.reasons
    assert cal.views_used == 16
    doc = json.loads(path.read_text())
    assert doc["verdict"] == cal.verdict.quality
    assert np.allclose(doc["T_base_camera"], cal.transform)
    q = doc["quality"]
    for key in ("reprojection_px", "std_mm", "std_deg", "residual_mm", "cost_per_observation", "views_used"):
        assert key in q                                      # the keys other tools read are kept
    # view 15 (the board 1.4 m away) is named weaker, and fails nothing by itself
    assert q["weaker_views"] == ["15.png"] and q["chain_mm_max"]["view"] == "15.png"
    assert any("15.png" in a for a in cal.verdict.advice)


def test_the_reference_sets_figures_against_the_references_measures(reference):
    """The figures the reference's test compares with 1.5 px, 5 mm and 1.5°, computed its
    way: √(½ Σ r² / the number of residual components), the mean PnP differences."""
    cal, path, obs, cam = reference
    q = json.loads(path.read_text())["quality"]
    r = np.concatenate(rf.reprojections("eye_to_hand", cal.transform, cal.board, obs, cam)).ravel()
    assert q["reference_cost_px"] == pytest.approx(np.sqrt(0.5 * np.sum(r ** 2) / r.size), abs=1e-3)
    assert q["reference_cost_px"] == pytest.approx(q["reprojection_px"] / 2, abs=1e-3)
    assert 1.2 < q["reference_cost_px"] < 1.5                 # under the reference's 1.5 px (2-D RMS 2.67 px)
    assert q["chain_deg_mean"] < 1.5
    mm = [v["chain_mm"] for v in json.loads(path.read_text())["views"]]
    assert q["chain_mm_mean"] == pytest.approx(np.mean(mm), abs=1e-3)
    # what it is worth at the part: the view-clustered covariance, at the views' median distance
    assert 500 < q["working_distance_mm"] < 700
    assert q["part_mm_views"] > 2 * q["part_mm_independent"]  # the robot poses' scatter is in it
    assert q["part_mm"] == q["part_mm_views"] and q["part_mm"] < 2.0


def test_the_written_result_lies_at_the_reprojection_optimum(reference):
    cal, _, obs, cam = reference
    X, fun = _optimum(obs, cam, cal.transform, cal.board)
    D = cal.transform[:3, :3].T @ X[:3, :3]
    mm = float(np.linalg.norm(cal.transform[:3, 3] - X[:3, 3]))
    deg = float(np.degrees(np.linalg.norm(cv2.Rodrigues(np.ascontiguousarray(D))[0])))
    assert mm < 1.0 and deg < 0.1, (mm, deg)                  # measured: 0.60 mm, 0.061° (soft-L1 against plain)
    assert np.sqrt(np.mean(fun.reshape(-1, 2) ** 2) * 2) <= cal.reprojection_px + 1e-6

