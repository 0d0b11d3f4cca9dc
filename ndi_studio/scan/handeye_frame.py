"""Reading the hand-eye calibration: the camera → robot-base transform of a scan.

The calibration step writes ``calibration/hand_eye.json``; the import step reads it to
bring a scan from the camera frame into the robot base frame (paper, Sec. III-A:
"we transform the point cloud into the robot's base coordinate system using a standard
hand-eye calibration method").

File format (JSON, UTF-8)::

    {
      "schema": "ndi-studio/hand_eye@1",
      "T_base_camera": [[r11, r12, r13, tx],
                        [r21, r22, r23, ty],
                        [r31, r32, r33, tz],
                        [0,   0,   0,   1 ]],
      "units": "mm"
    }

- ``T_base_camera`` maps camera-frame coordinates to base-frame coordinates:
  ``p_base = R @ p_camera + t``. Row-major, 4 x 4, last row ``[0, 0, 0, 1]``;
  ``R`` must be a proper rotation (orthonormal, det +1, within 1e-4).
- ``units`` is the unit of the translation ``t``: ``"mm"`` or ``"m"``. It does not say
  anything about the scan's own units (``--units`` / the import step does that).
- ``verdict`` (``good`` | ``marginal`` | ``poor``, written by ``ndi-studio calibrate``
  with ``quality``: its figures and reasons): a ``poor`` calibration is refused, the
  others are named in the job's notes. Other keys (the board, the intrinsics, the
  per-view table, the date, the version, the captures' checksums) are kept for the
  reader and ignored here.

:func:`read_hand_eye` returns the transform with its translation in **mm**.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..config import HAND_EYE_PATH
from ..errors import NdiError

SCHEMA = "ndi-studio/hand_eye@1"
#: where the calibration step writes it, relative to the project (working) folder
DEFAULT_PATH = HAND_EYE_PATH
_UNIT_SCALE = {"mm": 1.0, "m": 1000.0}


def validate_transform(T, source: str = "hand-eye transform") -> np.ndarray:
    """Check a 4 x 4 rigid transform; return it as a float array (a copy)."""
    try:
        T = np.array(T, dtype=float)
    except (TypeError, ValueError):
        raise NdiError(f"{source}: T_base_camera must be a 4 x 4 array of numbers") from None
    if T.shape != (4, 4):
        raise NdiError(f"{source}: T_base_camera must be 4 x 4, got shape {T.shape}",
                       "write the full homogeneous matrix, rows of 4 numbers")
    if not np.isfinite(T).all():
        raise NdiError(f"{source}: T_base_camera has NaN or infinite entries")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise NdiError(f"{source}: the last row of T_base_camera must be [0, 0, 0, 1], got {T[3].tolist()}")
    R = T[:3, :3]
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > 1e-4 or np.linalg.det(R) < 0:
        raise NdiError(f"{source}: the rotation part of T_base_camera is not a proper rotation "
                       f"(orthonormality error {err:.2g}, det {np.linalg.det(R):.4f})",
                       "re-run the calibration or re-orthonormalise the matrix")
    return T


def read_hand_eye(path: str | Path) -> np.ndarray:
    """Read ``hand_eye.json``; return ``T_base_camera`` (4 x 4, translation in mm)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise NdiError(f"cannot read hand-eye calibration {path}: {e.strerror or e}",
                       "run the calibration step or give the right file") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise NdiError(f"{path} is not valid JSON: {e}", "re-run the calibration step") from None
    if not isinstance(doc, dict):
        raise NdiError(f"{path}: expected a JSON object with schema {SCHEMA!r}")
    if doc.get("schema") != SCHEMA:
        raise NdiError(f"{path}: schema is {doc.get('schema')!r}, expected {SCHEMA!r}")
    units = doc.get("units")
    if units not in _UNIT_SCALE:
        raise NdiError(f"{path}: units must be \"mm\" or \"m\", got {units!r}")
    if "T_base_camera" not in doc:
        raise NdiError(f"{path}: missing key T_base_camera (the 4 x 4 camera → base transform)")
    T = validate_transform(doc["T_base_camera"], str(path))
    T[:3, 3] *= _UNIT_SCALE[units]
    if doc.get("verdict") == "poor":
        reasons = "; ".join(str(r) for r in (doc.get("quality") or {}).get("reasons", [])[:3])
        raise NdiError(f"{path} is a poor hand-eye calibration ({reasons or 'see its quality'}): the scan would "
                       "land in the wrong place", "re-calibrate (`ndi-studio calibrate` says what to retake)")
    return T


def hand_eye_verdict(path: str | Path) -> str | None:
    """One line on the calibration in ``path``: its verdict and figures ("good: 0.27 px,
    18 views …"), or None when the file holds no verdict (written by hand or an older
    version)."""
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("verdict") not in ("good", "marginal", "poor"):
        return None
    q = doc.get("quality") if isinstance(doc.get("quality"), dict) else {}
    at_part = (f"± {q['part_mm']} mm at the part, {q.get('working_distance_mm', '?')} mm away"
               if q.get("part_mm") is not None else f"camera position ± {q.get('std_mm', '?')} mm")
    line = (f"hand-eye calibration {Path(path).name}: {doc['verdict']} "
            f"({q.get('reprojection_px', '?')} px, {q.get('views_used', '?')} views, {at_part})")
    if doc["verdict"] != "good" and q.get("reasons"):
        line += ": " + "; ".join(str(r) for r in q["reasons"][:3])
    return line


def hand_eye_to_dict(T: np.ndarray, units: str = "mm", **extra) -> dict:
    """The JSON document for ``T`` (translation given in ``units``), for writers and tests."""
    T = validate_transform(T)
    if units not in _UNIT_SCALE:
        raise NdiError(f"units must be \"mm\" or \"m\", got {units!r}")
    doc = {"schema": SCHEMA, "T_base_camera": [[float(x) for x in row] for row in T], "units": units}
    doc.update(extra)
    return doc


def apply_transform(T: np.ndarray, points: np.ndarray, normals: np.ndarray | None = None):
    """``(R p + t, R n)`` for (N, 3) points and optional (N, 3) normals."""
    R, t = T[:3, :3], T[:3, 3]
    p = np.asarray(points, dtype=float) @ R.T + t
    n = None if normals is None else np.asarray(normals, dtype=float) @ R.T
    return p, n
