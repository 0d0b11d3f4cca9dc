"""Hand-eye calibration: where the scanner camera sits in the robot base frame.

The cell's scanner is fixed (eye-to-hand) and the ChArUco board is held by the robot
flange; or the camera rides on the flange (eye-in-hand). For each capture we know the
flange pose from the controller (T_base_flange, mm) and measure the board pose in the
camera frame (T_camera_board, solvePnP on the detected corners). OpenCV's
``calibrateHandEye`` then solves AX = XB in closed form (the starting points of the
refinement on every corner, :mod:`.refine`, run by :mod:`.calibrate`):

- eye-to-hand: the result is T_base_camera (what ``calibration/hand_eye.json`` holds);
- eye-in-hand: the result is T_flange_camera.

Transforms are 4×4 homogeneous matrices, translations in mm.

Capture set on disk (a folder)::

    captures.json  {"schema": "ndi-studio/captures@1", "mode": "eye_to_hand",
                    "camera": {"fx":…, "fy":…, "cx":…, "cy":…, "dist": [k1, k2, p1, p2, k3]},
                    "board": {"squares_x": 5, "squares_y": 7, "square_mm": 20, "marker_mm": 10,
                              "dictionary": "DICT_6X6_250"},
                    "views": [{"image": "view_00.png",
                               "flange_xyz": [x, y, z], "flange_quat": [w, x, y, z]}, …]}
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..errors import NdiError
from . import SOLVERS
from ..geometry import matrix_to_quat, quat_to_matrix
from .camera import Camera
from .charuco import BoardSpec, Detection

log = logging.getLogger(__name__)

CAPTURES_SCHEMA = "ndi-studio/captures@1"
METHODS = {name: getattr(cv2, f"CALIB_HAND_EYE_{name.upper()}") for name in SOLVERS}


@dataclass(frozen=True)
class HandEyeParams:
    mode: str = "eye_to_hand"      # or "eye_in_hand"
    method: str = "park"           # tsai | park | horaud | andreff | daniilidis
    min_corners: int = 8           # a view with fewer detected corners is dropped
    max_reprojection_px: float = 2.0   # a view whose PnP fit is worse is dropped


@dataclass
class HandEyeResult:
    """The calibration and how consistent it is across the views.

    transform: T_base_camera (eye-to-hand) or T_flange_camera (eye-in-hand), mm.
    residual_mm / residual_deg: RMS spread of the implied board-on-flange (or
    board-in-base) transform over the views — small means the views agree.
    """

    transform: np.ndarray
    mode: str
    method: str
    views_used: int
    views_dropped: list[str] = field(default_factory=list)
    residual_mm: float = 0.0
    residual_deg: float = 0.0
    reprojection_px: float = 0.0

    def to_dict(self) -> dict:
        return {
            "mode": self.mode, "method": self.method, "views_used": self.views_used,
            "views_dropped": self.views_dropped, "residual_mm": round(self.residual_mm, 4),
            "residual_deg": round(self.residual_deg, 4), "reprojection_px": round(self.reprojection_px, 4),
        }


def make_transform(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(t, float).reshape(3)
    return T


def invert(T: np.ndarray) -> np.ndarray:
    R, t = T[:3, :3], T[:3, 3]
    return make_transform(R.T, -R.T @ t)


def board_pose(det: Detection, spec: BoardSpec, camera: Camera) -> tuple[np.ndarray, float]:
    """T_camera_board (mm) from detected corners by solvePnP; and the RMS reprojection error (px)."""
    if len(det) < 4:
        raise NdiError(f"only {len(det)} board corners detected", "capture more of the board")
    obj = spec.corner_points()[det.ids]
    K, dist = camera.matrix(), np.asarray(camera.dist, float)
    ok, rvec, tvec = cv2.solvePnP(obj, det.pixels, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise NdiError("solvePnP failed on a view", "check the camera intrinsics and the board spec")
    rvec, tvec = cv2.solvePnPRefineLM(obj, det.pixels, K, dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    err = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - det.pixels) ** 2, axis=1))))
    return make_transform(cv2.Rodrigues(rvec)[0], tvec), err


def _rot_angle_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))))


#: the views' flange orientations must differ by at least this much (degrees)
MIN_TURN_DEG = 2.0


def solve_hand_eye(T_base_flange: list[np.ndarray], T_camera_board: list[np.ndarray],
                   params: HandEyeParams = HandEyeParams()) -> HandEyeResult:
    """Solve AX = XB with OpenCV for the given matched pose lists (mm)."""
    if params.mode not in ("eye_to_hand", "eye_in_hand"):
        raise NdiError(f"unknown hand-eye mode {params.mode!r}", "use eye_to_hand or eye_in_hand")
    if params.method not in METHODS:
        raise NdiError(f"unknown hand-eye method {params.method!r}", f"use one of {', '.join(METHODS)}")
    if len(T_base_flange) != len(T_camera_board) or len(T_base_flange) < 3:
        raise NdiError(f"hand-eye calibration needs at least 3 matched views, got {len(T_camera_board)}",
                       "capture the board from more robot poses with rotations about different axes")
    Rs = np.array([T[:3, :3] for T in T_base_flange])
    turn = max((_rot_angle_deg(Rs[i].T @ Rs[j]) for i in range(len(Rs)) for j in range(i + 1, len(Rs))), default=0.0)
    if turn < MIN_TURN_DEG:
        raise NdiError(f"the robot poses of the views turn by at most {turn:.1f}° from each other: too little "
                       "motion to solve the hand-eye transform",
                       f"capture the board from poses that turn the flange by {MIN_TURN_DEG * 5:g}° or more about "
                       "at least two different axes")
    robot = [invert(T) if params.mode == "eye_to_hand" else T for T in T_base_flange]
    try:
        R_x, t_x = cv2.calibrateHandEye(
            [T[:3, :3] for T in robot], [T[:3, 3] for T in robot],
            [T[:3, :3] for T in T_camera_board], [T[:3, 3] for T in T_camera_board],
            method=METHODS[params.method],
        )
    except (cv2.error, np.linalg.LinAlgError) as e:
        raise NdiError(f"the {params.method} solver failed on these views ({str(e).strip().splitlines()[-1][:120]})",
                       "capture more views with rotations about different axes, or try another --method") from None
    X = make_transform(R_x, t_x)
    if not np.isfinite(X).all():
        raise NdiError(f"the {params.method} solver gave no finite transform for these views",
                       "capture more views with rotations about different axes, or try another --method")
    # consistency: the board in the flange frame (eye-to-hand) or in the base (eye-in-hand)
    if params.mode == "eye_to_hand":
        chain = [invert(Tbf) @ X @ Tcb for Tbf, Tcb in zip(T_base_flange, T_camera_board)]
    else:
        chain = [Tbf @ X @ Tcb for Tbf, Tcb in zip(T_base_flange, T_camera_board)]
    t = np.array([c[:3, 3] for c in chain])
    res_mm = float(np.sqrt(np.mean(np.sum((t - t.mean(0)) ** 2, axis=1))))
    q = matrix_to_quat(np.array([c[:3, :3] for c in chain]))
    qm = q[0] if len(q) == 1 else np.linalg.eigh(q.T @ q)[1][:, -1]
    Rm = quat_to_matrix(qm)
    res_deg = float(np.sqrt(np.mean([_rot_angle_deg(Rm.T @ c[:3, :3]) ** 2 for c in chain])))
    return HandEyeResult(X, params.mode, params.method, len(chain), residual_mm=res_mm, residual_deg=res_deg)


def pose_of_view(view: dict, where: str) -> np.ndarray:
    """T_base_flange (4×4, mm) of a captures.json view, checked."""
    try:
        xyz = np.asarray(view["flange_xyz"], float).reshape(3)
        q = np.asarray(view["flange_quat"], float).reshape(4)
    except (KeyError, TypeError, ValueError):
        raise NdiError(f"{where}: needs flange_xyz [x, y, z] (mm) and flange_quat [w, x, y, z]") from None
    if not (np.isfinite(xyz).all() and np.isfinite(q).all()) or abs(np.linalg.norm(q) - 1) > 1e-3:
        raise NdiError(f"{where}: flange pose must be finite with a unit quaternion")
    return make_transform(quat_to_matrix(q), xyz)


def load_captures(folder: str | Path) -> tuple[dict, Camera, BoardSpec]:
    folder = Path(folder)
    f = folder / "captures.json"
    if folder.exists() and not folder.is_dir():
        raise NdiError(f"{folder} is a file, not a capture folder",
                       "give the folder that holds captures.json and the images it names")
    try:
        doc = json.loads(f.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise NdiError(f"{f} not found", "a capture folder holds captures.json and the images it names") from None
    except UnicodeDecodeError:
        raise NdiError(f"{f} is not JSON text (a binary file?)", "give the captures.json of the capture set") from None
    except (json.JSONDecodeError, RecursionError) as e:
        raise NdiError(f"{f} is not valid JSON: {e}") from None
    except OSError as e:
        raise NdiError(f"cannot read {f}: {e.strerror or e}") from None
    if not isinstance(doc, dict):
        raise NdiError(f"{f} must hold a JSON object (schema, camera, board, views), not a {type(doc).__name__}",
                       "give the captures.json of the capture set")
    views = doc.get("views", [])
    if not isinstance(views, list) or not all(isinstance(v, dict) and isinstance(v.get("image", ""), str)
                                              for v in views):
        raise NdiError(f"{f}: views must be a list of objects, each with an image name and the flange pose")
    if not isinstance(doc.get("camera"), dict) or not isinstance(doc.get("board", {}), dict):
        raise NdiError(f"{f}: camera and board must be objects", "camera needs fx, fy, cx, cy[, dist]")
    if doc.get("schema") != CAPTURES_SCHEMA:
        raise NdiError(f"{f}: schema must be {CAPTURES_SCHEMA!r}")
    cam_doc = dict(doc["camera"])
    for k in ("width", "height"):  # the image size may sit beside the camera too
        if k in doc and k not in cam_doc:
            cam_doc[k] = doc[k]
    try:
        cam = Camera(**{k: (tuple(float(x) for x in v) if k == "dist" else int(v) if k in ("width", "height")
                            else float(v)) for k, v in cam_doc.items()})
        spec = BoardSpec(**doc.get("board", {}))
    except (KeyError, TypeError, ValueError) as e:
        raise NdiError(f"{f}: bad camera or board entry ({e})", "camera needs fx, fy, cx, cy[, dist, width, height]") from None
    if not all(np.isfinite([cam.fx, cam.fy, cam.cx, cam.cy])) or cam.fx <= 0 or cam.fy <= 0:
        raise NdiError(f"{f}: the focal lengths fx, fy must be positive and finite, got {cam.fx}, {cam.fy}")
    if cam.width is not None and cam.height is not None and not (0 < cam.cx < cam.width and 0 < cam.cy < cam.height):
        raise NdiError(f"{f}: the principal point ({cam.cx}, {cam.cy}) lies outside the {cam.width} × {cam.height} "
                       "image", "check the intrinsics and the image size")
    if not (spec.square_mm > 0 and np.isfinite(spec.square_mm)):
        raise NdiError(f"{f}: the board's square_mm must be a positive length in mm, got {spec.square_mm}")
    return doc, cam, spec


def synthesize_captures(folder: str | Path, T_base_camera: np.ndarray, T_flange_board: np.ndarray,
                        flange_poses: list[np.ndarray], camera: Camera, image_size: tuple[int, int],
                        spec: BoardSpec = BoardSpec(), noise_px: float = 0.0, seed: int = 0,
                        mode: str = "eye_to_hand") -> Path:
    """Render a capture set of a known cell (for tests and the demo). Eye-to-hand:
    ``T_base_camera``, ``T_flange_board`` as named; eye-in-hand (``mode``): they are
    T_flange_camera and T_base_board.

    The board image from OpenCV is warped into each camera view by the exact plane
    homography, blurred slightly and given Gaussian pixel noise, so detection runs on
    real pixels.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    ppmm = 8.0  # board image resolution, pixels per mm
    w_mm, h_mm = spec.squares_x * spec.square_mm, spec.squares_y * spec.square_mm
    margin = 10
    board_img = spec.board().generateImage((int(w_mm * ppmm) + 2 * margin, int(h_mm * ppmm) + 2 * margin),
                                           marginSize=margin)
    # board-image pixel (u, v) -> board-frame mm (x, y, 0): OpenCV's board image has y down
    # from the top-left corner of the board, matching getChessboardCorners' frame.
    S = np.array([[1 / ppmm, 0, -margin / ppmm], [0, 1 / ppmm, -margin / ppmm], [0, 0, 1]])
    K = camera.matrix()
    views = []
    for i, T_bf in enumerate(flange_poses):
        robot = T_bf if mode == "eye_to_hand" else invert(T_bf)
        T_cb = invert(T_base_camera) @ robot @ T_flange_board
        H = K @ np.column_stack([T_cb[:3, 0], T_cb[:3, 1], T_cb[:3, 3]]) @ S
        img = cv2.warpPerspective(board_img, H, image_size, flags=cv2.INTER_AREA, borderValue=128)
        img = cv2.GaussianBlur(img, (3, 3), 0.7).astype(float)
        img += rng.normal(0.0, noise_px, img.shape) if noise_px > 0 else 0.0
        name = f"view_{i:02d}.png"
        cv2.imwrite(str(folder / name), np.clip(img, 0, 255).astype(np.uint8))
        q = matrix_to_quat(T_bf[:3, :3])
        views.append({"image": name, "flange_xyz": T_bf[:3, 3].tolist(), "flange_quat": q.tolist()})
    cam = {k: v for k, v in asdict(camera).items() if v is not None}
    doc = {"schema": CAPTURES_SCHEMA, "mode": mode, "camera": {**cam, "dist": list(camera.dist)},
           "width": int(image_size[0]), "height": int(image_size[1]), "board": asdict(spec), "views": views}
    (folder / "captures.json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return folder
