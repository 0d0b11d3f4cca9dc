"""ChArUco detection on the real captures and hand-eye calibration on rendered captures."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from ndi_studio.calibration.charuco import BoardSpec, detect, homography_error, read_image
from ndi_studio.calibration.calibrate import calibrate
from ndi_studio.calibration.hand_eye import Camera, HandEyeParams, solve_hand_eye, synthesize_captures
from ndi_studio.errors import NdiError
from ndi_studio.scan.handeye_frame import read_hand_eye
from tests.helpers import SHARED
from tests.helpers.cells import charuco_cell

DATA = SHARED / "data" / "charuco"
SPEC = BoardSpec(5, 7, 20.0, 10.0, "DICT_6X6_250")


@pytest.mark.parametrize("name, corners", [("unobscured", 24), ("obscured", 17), ("one_corner", 1)])
def test_real_charuco_corner_counts(name, corners):
    det = detect(read_image(DATA / f"charuco_{name}.jpg"), SPEC)
    assert len(det) == corners
    assert len(set(det.ids.tolist())) == corners
    if corners >= 4:
        assert homography_error(det, SPEC) < 1.0


def test_default_opencv_misses_corners_we_find():
    """The tuned detector must beat OpenCV's defaults on the real unobscured image."""
    img = read_image(DATA / "charuco_unobscured.jpg")
    _, ids, _, _ = cv2.aruco.CharucoDetector(SPEC.board()).detectBoard(img)
    assert len(ids) < 24 <= len(detect(img, SPEC))


def _angle_deg(Ra, Rb):
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1))))


def test_hand_eye_recovers_known_cell_from_rendered_images(tmp_path):
    T_bc, T_fb, poses = charuco_cell()
    cam = Camera(1400, 1400, 640, 480)
    synthesize_captures(tmp_path, T_bc, T_fb, poses, cam, (1280, 960), noise_px=1.0)
    res = calibrate(tmp_path)
    assert res.views_used == len(poses)
    assert np.abs(res.transform[:3, 3] - T_bc[:3, 3]).max() < 1.5
    assert _angle_deg(res.transform[:3, :3], T_bc[:3, :3]) < 0.15
    assert res.residual_mm < 2.0 and res.reprojection_px < 0.5


def test_hand_eye_exact_poses_all_methods():
    T_bc, T_fb, poses = charuco_cell(seed=3)
    boards = [np.linalg.inv(T_bc) @ T @ T_fb for T in poses]
    for method in ("tsai", "park", "horaud", "daniilidis"):
        res = solve_hand_eye(poses, boards, HandEyeParams(method=method))
        assert np.allclose(res.transform, T_bc, atol=1e-3), method
        assert res.residual_mm < 1e-3


def test_hand_eye_needs_views():
    T_bc, T_fb, poses = charuco_cell(n_views=2)
    with pytest.raises(NdiError, match="at least 3"):
        solve_hand_eye(poses, [T_fb, T_fb])


def test_calibrate_cli_writes_hand_eye_read_by_import(tmp_path):
    T_bc, T_fb, poses = charuco_cell(n_views=8, seed=5)
    synthesize_captures(tmp_path / "caps", T_bc, T_fb, poses, Camera(1400, 1400, 640, 480), (1280, 960))
    out = tmp_path / "calibration" / "hand_eye.json"
    r = subprocess.run([sys.executable, "-m", "ndi_studio", "calibrate", str(tmp_path / "caps"), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["views_used"] == 8
    T = read_hand_eye(out)
    assert np.abs(T[:3, 3] - T_bc[:3, 3]).max() < 3.0
    r = subprocess.run([sys.executable, "-m", "ndi_studio", "calibrate", str(tmp_path / "none")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "captures.json" in r.stderr
