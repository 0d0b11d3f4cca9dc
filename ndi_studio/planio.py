"""Read and write ``plan.json`` exactly per ``shared/coverage-model.md``.

Schema ``ndi-studio/plan@1``: top-level ``schema``, ``units`` ("mm"), ``frame``
("robot_base"), ``probe`` {scan_width, breadth, standoff}, ``segments`` [{id, passes:
[{points, quats, scan}]}]. Extra keys are preserved: top-level ones in
``Plan.extras``, per-segment ones in ``SegmentPlan.diagnostics``. Each pass also
carries ``kind`` (``"planned"`` or ``"supplementary"``: :attr:`~ndi_studio.types.
Pass.kind`; read as ``"planned"`` where a file has none).

Output is deterministic: keys in a fixed order, coordinates rounded to 1e-6 mm and
quaternion components to 1e-9, so the same plan gives byte-identical files.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import write_text
from .errors import NdiError, quoted
from .types import PASS_KINDS, Pass, Plan, ProbeSpec, SegmentPlan

SCHEMA = "ndi-studio/plan@1"
_CORE_TOP = ("schema", "units", "frame", "probe", "segments")
_QUAT_TOL = 1e-6
#: a quaternion read from a file is renormalised when its norm is within this of 1 (what
#: printing it to 2 or more decimals leaves); further off it is not a rotation: refused
QUAT_READ_TOL = 0.02


def _clean(obj: Any) -> Any:
    """Make numpy scalars/arrays JSON-native, recursively; reject non-finite floats."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return round(f, 9) if math.isfinite(f) else None
    return obj


def _unit(quats: np.ndarray) -> np.ndarray:
    """Unit quaternions, normalising only the rows that are not unit already to within
    the file's 1e-9 rounding: a quaternion read back from plan.json is written again
    unchanged, so write → read → write gives the same bytes."""
    q = np.asarray(quats, dtype=float)
    n = np.linalg.norm(q, axis=1, keepdims=True)
    return np.where(np.abs(n - 1.0) > 1e-8, q / n, q)


def plan_to_dict(plan: Plan) -> dict[str, Any]:
    """The plan.json document as a dict (core keys first, then extras)."""
    doc: dict[str, Any] = {
        "schema": SCHEMA,
        "units": "mm",
        "frame": "robot_base",
        "probe": plan.probe.to_dict(),
        "segments": [],
    }
    for seg in plan.segments:
        s: dict[str, Any] = {"id": int(seg.id), "passes": []}
        for p in seg.passes:
            q = _unit(p.quats)
            s["passes"].append(
                {
                    "points": np.round(p.points, 6).tolist(),
                    "quats": np.round(q, 9).tolist(),
                    "scan": [bool(v) for v in p.scan],
                    "kind": p.kind,
                }
            )
        for k, v in seg.diagnostics.items():
            if k in ("id", "passes"):
                continue
            s[k] = _clean(v)
        doc["segments"].append(s)
    for k, v in plan.extras.items():
        if k not in _CORE_TOP:
            doc[k] = _clean(v)
    return doc


def dumps_plan(plan: Plan) -> str:
    """Serialise deterministically (compact arrays, 1 key per line at the top)."""
    return json.dumps(plan_to_dict(plan), indent=1, sort_keys=False, allow_nan=False) + "\n"


def write_plan(plan: Plan, path: str | Path) -> Path:
    """Validate and write ``plan`` to ``path`` atomically."""
    validate_plan(plan)
    return write_text(path, dumps_plan(plan))


#: no plan coordinate is further from the robot base than this (mm)
MAX_COORD_MM = 1e5


def _err(where: str, what: str) -> NdiError:
    return NdiError(f"plan.json: {where}: {what}", "regenerate the plan with `ndi-studio plan` or fix that entry")


def validate_plan(plan: Plan) -> None:
    """Check unit quaternions, matching lengths and finite numbers; raise NdiError naming the spot."""
    pr = plan.probe
    for name in ("scan_width", "breadth", "standoff"):
        v = getattr(pr, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise _err("probe", f"{name} must be a positive number, got {quoted(v)}")
    for si, seg in enumerate(plan.segments):
        for pi, p in enumerate(seg.passes):
            where = f"segment {seg.id} pass {pi}"
            if not (len(p.points) == len(p.quats) == len(p.scan)):
                raise _err(where, f"points ({len(p.points)}), quats ({len(p.quats)}) and scan ({len(p.scan)}) differ in length")
            if len(p.points) == 0:
                raise _err(where, "has no points")
            bad = ~np.isfinite(p.points).all(axis=1)
            if bad.any():
                raise _err(f"{where} point {int(np.argmax(bad))}", "coordinate is not a finite number")
            bad = np.abs(p.points).max(axis=1) > MAX_COORD_MM
            if bad.any():
                raise _err(f"{where} point {int(np.argmax(bad))}",
                           f"coordinate beyond ±{MAX_COORD_MM:g} mm (no cell is that large: wrong units?)")
            bad = ~np.isfinite(p.quats).all(axis=1)
            if bad.any():
                raise _err(f"{where} point {int(np.argmax(bad))}", "quaternion is not finite")
            n = np.linalg.norm(p.quats, axis=1)
            bad = np.abs(n - 1.0) > _QUAT_TOL
            if bad.any():
                i = int(np.argmax(bad))
                raise _err(f"{where} point {i}", f"quaternion is not a rotation (norm {n[i]:.6g}; a unit "
                           f"quaternion rounded to its printed digits is within {QUAT_READ_TOL:g} of 1)")


def plan_from_dict(doc: Any) -> Plan:
    """Parse and validate a plan.json document."""
    if not isinstance(doc, dict):
        raise _err("top level", "must be a JSON object")
    if doc.get("schema") != SCHEMA:
        raise _err("schema", f"expected {SCHEMA!r}, got {quoted(doc.get('schema'))}")
    if doc.get("units", "mm") != "mm":
        raise _err("units", f"only 'mm' is supported, got {quoted(doc.get('units'))}")
    if doc.get("frame", "robot_base") != "robot_base":
        raise _err("frame", f"only 'robot_base' is supported, got {quoted(doc.get('frame'))}")
    pr = doc.get("probe")
    if not isinstance(pr, dict):
        raise _err("probe", "missing or not an object")
    try:
        probe = ProbeSpec(float(pr["scan_width"]), float(pr["breadth"]), float(pr["standoff"]))
    except (KeyError, TypeError, ValueError) as e:
        raise _err("probe", f"needs numeric scan_width, breadth and standoff ({e})") from None
    segs = doc.get("segments")
    if not isinstance(segs, list):
        raise _err("segments", "missing or not a list")
    out: list[SegmentPlan] = []
    for si, s in enumerate(segs):
        if not isinstance(s, dict) or not isinstance(s.get("passes"), list):
            raise _err(f"segment #{si}", "needs an 'id' and a 'passes' list")
        sid = s.get("id", si)
        if isinstance(sid, bool) or not isinstance(sid, int) or not 0 <= sid < 10**6:
            raise _err(f"segment #{si}", f"id must be a whole number in [0, 1000000), got {quoted(sid)}")
        passes = []
        for pi, p in enumerate(s["passes"]):
            where = f"segment {sid} pass {pi}"
            if not isinstance(p, dict) or not all(k in p for k in ("points", "quats", "scan")):
                raise _err(where, "needs 'points', 'quats' and 'scan'")
            try:
                pts = np.asarray(p["points"], dtype=float)
                qs = np.asarray(p["quats"], dtype=float)
            except (TypeError, ValueError):
                raise _err(where, "points and quats must be lists of numbers") from None
            if pts.ndim != 2 or pts.shape[1] != 3 or qs.ndim != 2 or qs.shape[1] != 4:
                raise _err(where, f"points must be N×3 and quats N×4 (got {pts.shape} and {qs.shape})")
            if not isinstance(p["scan"], list) or not all(isinstance(v, bool) for v in p["scan"]):
                raise _err(where, "scan must be a list of true/false")
            if not (len(pts) == len(qs) == len(p["scan"])):
                raise _err(where, f"points ({len(pts)}), quats ({len(qs)}) and scan ({len(p['scan'])}) differ in length")
            with np.errstate(invalid="ignore"):
                n = np.linalg.norm(qs, axis=1, keepdims=True)
                near = np.abs(n - 1.0) <= QUAT_READ_TOL       # rounded to the printed digits: the rotation it names
            qs = np.where(near, _unit(np.where(near, qs, 1.0)), qs)
            kind = p.get("kind", "planned")
            if kind not in PASS_KINDS:
                raise _err(where, f"kind must be one of {', '.join(PASS_KINDS)} (got {quoted(kind)})")
            passes.append(Pass(pts, qs, np.array(p["scan"], dtype=bool), kind))
        diag = {k: v for k, v in s.items() if k not in ("id", "passes")}
        out.append(SegmentPlan(int(sid), passes, diag))
    extras = {k: v for k, v in doc.items() if k not in _CORE_TOP}
    plan = Plan(probe, out, extras)
    validate_plan(plan)
    return plan


def read_plan(path: str | Path) -> Plan:
    """Read and validate ``plan.json``; errors name the file, pass and point."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise NdiError(f"plan file {path} does not exist", "give the plan.json written by `ndi-studio plan`") from None
    except (OSError, UnicodeDecodeError) as e:
        raise NdiError(f"cannot read plan file {path}: {e}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise NdiError(f"{path} is not valid JSON: {e}", "give the plan.json written by `ndi-studio plan`") from None
    except RecursionError:
        raise NdiError(f"{path} is nested too deeply to be a plan", "give the plan.json written by `ndi-studio plan`"
                       ) from None
    try:
        return plan_from_dict(doc)
    except NdiError as e:
        raise NdiError(f"{path}: {e.message}", e.hint) from None
