"""Robot-aware pass repair: change how a pass is run, never what it inspects.

The post-processor refuses a pass whose targets (or the moves between them) run into
a joint limit, the wrist singularity, the workspace boundary, a configuration jump or
the end of axis 6. Before giving up on such a pass, :func:`fit_plan` tries, in this
order, what keeps the pass's coverage:

1. **the other direction of travel** (the points reversed, the probe turned 180° about
   its axis: the same strip is inspected, axis 6 and the wrist see other angles);
2. **a probe tilt** inside the water-column tolerance of the coverage model (the
   probe axis may lean up to 5° from the normal; ``tilts_deg`` stay well inside it),
   about the direction of travel or across it, either way, with either direction of
   travel: |axis 5| grows by up to the tilt, which clears a wrist singularity;
3. **splitting the pass** in two just before its first offending point (recursively,
   ``max_split_depth`` levels), each piece with its own approach and retract, so each
   may run in its own arm configuration (the pieces share their end point, so no
   inspected move is lost).

Every arm configuration is already tried for each pass by the solver itself
(:class:`~ndi_studio.postproc.ik.PassSolver`). A pass that none of this makes safe
is left as it was; the placement search (:mod:`.placement`) handles those.

Units mm and degrees; poses in the robot base frame. A pose's x axis is the direction
of travel, z the surface normal (``ndi_studio.types``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..geometry import matrix_to_quat
from ..types import Pass, Plan, SegmentPlan
from .post import Verifier


@dataclass(frozen=True)
class RobotFitParams:
    """tilts_deg: probe tilts tried, degrees from the pose normal (the coverage model
    holds the water column up to 5°); max_split_depth: bisection levels of a pass that
    no variant saves (3: up to 8 pieces); min_piece_points: smallest piece kept;
    drop_unsafe_supplementary: a supplementary pass of the coverage fill (the last
    ``refinement.fill.supplementary_passes`` of a segment) that no variant makes safe
    is left out, and listed, rather than refusing the whole program for a few mm² of
    fill — but only while the passes so left out scan at most ``max_drop_fraction`` of
    the plan's scan length; beyond that they are kept (the program is refused and the
    placement search moves the part so that all of them run). A planned pass is never
    dropped."""

    tilts_deg: tuple[float, ...] = (1.5, 3.0)
    max_split_depth: int = 3
    min_piece_points: int = 3
    drop_unsafe_supplementary: bool = True
    max_drop_fraction: float = 0.03


@dataclass
class FitReport:
    """What was changed: one entry per pass that failed the robot checks as planned."""

    changes: list[dict[str, Any]] = field(default_factory=list)
    unsafe_passes: list[dict[str, Any]] = field(default_factory=list)
    dropped_supplementary: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"changed_passes": self.changes, "unsafe_passes": self.unsafe_passes,
                "dropped_supplementary": self.dropped_supplementary}


def _axis_rotation(axis: int, angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def with_rotations(p: Pass, r: np.ndarray) -> Pass:
    """The pass with new pose rotations (N, 3, 3), points and scan flags kept."""
    return Pass(p.points.copy(), matrix_to_quat(r), p.scan.copy())


def reversed_pass(p: Pass) -> Pass:
    """The same strip run the other way: points reversed, x and y turned 180° about z."""
    r = p.rotations()[::-1] @ _axis_rotation(2, math.pi)
    return Pass(p.points[::-1].copy(), matrix_to_quat(r), p.scan[::-1].copy())


def tilted_pass(p: Pass, axis: int, angle_deg: float) -> Pass:
    """The probe leant ``angle_deg`` about the pose's own x (axis 0, travel) or y
    (axis 1) axis at every point; the TCP stays on the surface point."""
    return with_rotations(p, p.rotations() @ _axis_rotation(axis, math.radians(angle_deg)))


def _variants(p: Pass, params: RobotFitParams):
    """(label, pass) in order of preference, the pass as planned excluded."""
    rev = reversed_pass(p)
    yield "reversed", rev
    for tilt in params.tilts_deg:
        for axis, name in ((1, "across the pass"), (0, "along the pass")):
            for sign in (1.0, -1.0):
                for label, base in (("", p), ("reversed, ", rev)):
                    yield f"{label}probe tilted {sign * tilt:+g}° {name}", tilted_pass(base, axis, sign * tilt)


def _split(p: Pass, m: int) -> tuple[Pass, Pass]:
    """Two pieces sharing point m: the moves before m in the first, from m in the second."""
    a = Pass(p.points[:m + 1].copy(), p.quats[:m + 1].copy(), p.scan[:m + 1].copy())
    b = Pass(p.points[m:].copy(), p.quats[m:].copy(), p.scan[m:].copy())
    return a, b


class _Fitter:
    def __init__(self, verifier: Verifier, params: RobotFitParams):
        self.verifier = verifier
        self.params = params

    def safe(self, sid: int, p: Pass, q_ref: np.ndarray):
        sp, off, _ = self.verifier.check_pass(sid, 0, p, q_ref)
        return (sp.q[-1] if not off else None), off

    def split_at(self, p: Pass, offences) -> int:
        """Where to split: at the point before the first offending one (the move into it
        is the first that fails, the shared point is still reached from the first
        piece's configuration), at least ``min_piece_points`` from either end; the
        middle when the offences name no point of the pass (approach or retract)."""
        n, k = len(p), self.params.min_piece_points
        idx = [int(o.index) for o in offences if 0 < int(getattr(o, "index", -1)) < n]
        m = min(idx) - 1 if idx else n // 2
        return min(max(m, k - 1), n - k)

    def fix(self, sid: int, p: Pass, q_ref: np.ndarray, depth: int = 0, offences=()):
        """([passes], label, last posture) or None."""
        for label, v in _variants(p, self.params):
            q_end, _ = self.safe(sid, v, q_ref)
            if q_end is not None:
                return [v], label, q_end
        if depth >= self.params.max_split_depth or len(p) < 2 * self.params.min_piece_points:
            return None
        a, b = _split(p, self.split_at(p, offences))
        out, labels, q = [], [], q_ref
        for piece in (a, b):
            q_end, off = self.safe(sid, piece, q)
            if q_end is not None:
                out.append(piece)
                labels.append("as planned")
                q = q_end
                continue
            got = self.fix(sid, piece, q, depth + 1, off)
            if got is None:
                return None
            out.extend(got[0])
            labels.append(got[1])
            q = got[2]
        return out, f"split into {len(out)} pieces ({'; '.join(labels)})", q


def fit_plan(plan: Plan, verifier: Verifier, params: RobotFitParams = RobotFitParams()) -> tuple[Plan, FitReport]:
    """A plan whose failing passes are run another way where that makes them safe.

    Passes that are safe as planned are kept unchanged (so a safe plan comes back
    identical). Returns (new plan, report); the plan's extras are kept.
    """
    fitter = _Fitter(verifier, params)
    report = FitReport()
    segments = []
    q_ref = verifier.q_home
    held: list[tuple[int, int, Pass]] = []   # (segment position, pass position, pass) left out
    total = sum(_scan_mm(p) for p in plan.passes())
    for seg in plan.segments:
        passes: list[Pass | None] = []
        fill = (seg.diagnostics.get("refinement") or {}).get("fill") or {}
        n_sup = int(fill.get("supplementary_passes", 0) or 0)
        for pi, p in enumerate(seg.passes):
            sp, off, _ = verifier.check_pass(seg.id, pi, p, q_ref)
            if not off:
                passes.append(p)
                q_ref = sp.q[-1]
                continue
            problems = sorted({name for o in off for name in o.problems})
            got = fitter.fix(seg.id, p, q_ref, offences=off)
            if got is None and params.drop_unsafe_supplementary and pi >= len(seg.passes) - n_sup:
                report.dropped_supplementary.append({
                    "segment": int(seg.id), "pass": pi, "problems": problems, "scan_mm": round(_scan_mm(p), 1),
                    "centre": [round(float(x), 1) for x in p.points.mean(axis=0)], "offences": len(off)})
                held.append((len(segments), len(passes), p))
                passes.append(None)
                continue
            if got is None:
                passes.append(p)
                report.unsafe_passes.append({"segment": int(seg.id), "pass": pi, "offences": len(off),
                                             "problems": problems})
                if np.isfinite(sp.q[-1]).all():
                    q_ref = sp.q[-1]
                continue
            new, label, q_ref = got
            passes.extend(new)
            report.changes.append({"segment": int(seg.id), "pass": pi, "offences": len(off),
                                   "problems": problems, "fix": label, "pieces": len(new)})
        segments.append(SegmentPlan(seg.id, passes, dict(seg.diagnostics)))
    if held and sum(d["scan_mm"] for d in report.dropped_supplementary) > params.max_drop_fraction * total:
        # too much of the fill to leave out: keep it; the program is refused for it
        for (si, pj, p), d in zip(held, report.dropped_supplementary):
            segments[si].passes[pj] = p
            report.unsafe_passes.append({"segment": d["segment"], "pass": d["pass"], "offences": d["offences"],
                                         "problems": d["problems"]})
        report.dropped_supplementary = []
    for seg in segments:
        n_held = sum(1 for p in seg.passes if p is None)
        if n_held:
            seg.passes = [p for p in seg.passes if p is not None]
            diag = dict(seg.diagnostics)
            ref = dict(diag.get("refinement") or {})
            fill = dict(ref.get("fill") or {})
            fill.update(supplementary_passes=int(fill.get("supplementary_passes", 0)) - n_held,
                        dropped_by_robot_fit=n_held)
            ref["fill"] = fill
            diag["refinement"] = ref
            seg.diagnostics = diag
    for d in report.dropped_supplementary:
        d.pop("offences", None)
    return Plan(plan.probe, segments, dict(plan.extras)), report


def _scan_mm(p: Pass) -> float:
    """Length of a pass's inspecting moves, mm."""
    if len(p) < 2:
        return 0.0
    L = np.linalg.norm(np.diff(p.points, axis=0), axis=1)
    return float(L[p.scan[:-1] & p.scan[1:]].sum())
