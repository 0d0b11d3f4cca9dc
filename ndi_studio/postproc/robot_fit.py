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
(:class:`~ndi_studio.robots.ik.PassSolver`). A pass that none of this makes safe
is left as it was; the placement search (:mod:`.placement`) handles those.

Units mm and degrees; poses in the robot base frame. A pose's x axis is the direction
of travel, z the surface normal (``ndi_studio.types``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from ..geometry import matrix_to_quat, true_runs
from ..types import Pass, Plan, SegmentPlan
from .post import Verifier


@dataclass(frozen=True)
class RobotFitParams:
    """tilts_deg: probe tilts tried, degrees from the pose normal (the coverage model
    holds the water column up to 5°); max_split_depth: bisection levels of a pass that
    no variant saves (3: up to 8 pieces); min_piece_points: smallest piece kept;
    trim_unsafe: what no variant or split saves is given up point by point — the pass
    is cut where it is unreachable or blocked, each remaining piece with its own
    approach and retract, and what is given up is listed with its reason (the rest of
    the part still gets its program: a refusal is for an unsafe program, not an
    incomplete one); max_trim_rounds: how often a piece is cut again when its new
    approach or retract fails in turn.

    Without trimming (``trim_unsafe=False``, what the placement search asks for the
    whole part): drop_unsafe_supplementary: a supplementary pass of the coverage fill
    (the last ``refinement.fill.supplementary_passes`` of a segment) that no variant
    makes safe is left out, and listed — but only while the passes so left out scan at
    most ``max_drop_fraction`` of the plan's scan length; beyond that they are kept
    (the program is refused). A planned pass is then never dropped."""

    tilts_deg: tuple[float, ...] = (1.5, 3.0)
    max_split_depth: int = 3
    min_piece_points: int = 3
    trim_unsafe: bool = True
    max_trim_rounds: int = 4
    drop_unsafe_supplementary: bool = True
    max_drop_fraction: float = 0.03


@dataclass
class FitReport:
    """What was changed: one entry per pass that failed the robot checks as planned.

    trimmed: per stretch of a pass given up, its reason (``unreachable where the part
    lies``, ``blocked by fixture_N``, ``blocked by the table``, ``blocked by the
    part``), the checks that failed, points and scan length lost, centre (mm) and, for
    a collision, the obstacle and the signed distance that stopped it (mm, negative =
    penetration of the grown shapes). whole: the plan with every pass as planned or
    run another way but none cut (what a placement search or setups need: moving the
    part may make the rest reachable); None when nothing was cut. removed: (segment
    id, entry index, the stretch as a pass) for the area the stretches leave
    uncovered (not written)."""

    changes: list[dict[str, Any]] = field(default_factory=list)
    unsafe_passes: list[dict[str, Any]] = field(default_factory=list)
    dropped_supplementary: list[dict[str, Any]] = field(default_factory=list)
    trimmed: list[dict[str, Any]] = field(default_factory=list)
    whole: Plan | None = None
    removed: list[tuple[int, int, Pass]] = field(default_factory=list)
    #: the coverage fill run again over what the cut stretches lost (refine.refill), if it was
    refill: dict[str, Any] | None = None
    #: whether the export has put the stretches' areas into ``uncovered`` (once per fit)
    areas_done: bool = False

    def to_dict(self) -> dict[str, Any]:
        d = {"changed_passes": self.changes, "unsafe_passes": self.unsafe_passes,
             "dropped_supplementary": self.dropped_supplementary, "trimmed": self.trimmed}
        if self.refill is not None:
            d["refill"] = self.refill
        return d


def _axis_rotation(axis: int, angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def with_rotations(p: Pass, r: np.ndarray) -> Pass:
    """The pass with new pose rotations (N, 3, 3), points and scan flags kept."""
    return p.like(p.points.copy(), matrix_to_quat(r), p.scan.copy())


def reversed_pass(p: Pass) -> Pass:
    """The same strip run the other way: points reversed, x and y turned 180° about z."""
    r = p.rotations()[::-1] @ _axis_rotation(2, math.pi)
    return p.like(p.points[::-1].copy(), matrix_to_quat(r), p.scan[::-1].copy())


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


def _piece(p: Pass, a: int, b: int) -> Pass:
    """Points a..b (inclusive) of a pass."""
    return p.like(p.points[a:b + 1].copy(), p.quats[a:b + 1].copy(), p.scan[a:b + 1].copy())


def _split(p: Pass, m: int) -> tuple[Pass, Pass]:
    """Two pieces sharing point m: the moves before m in the first, from m in the second."""
    return _piece(p, 0, m), _piece(p, m, len(p) - 1)


@dataclass
class _Check:
    """One pass checked: the last posture when it is safe (else None), the blocking
    offences (robot checks, then collisions as offences) and the colliding moves
    {target row: (shape, obstacle, signed distance mm)}."""

    q_end: np.ndarray | None
    offences: list
    hits: dict[int, tuple[str, str, float]] = field(default_factory=dict)
    #: the last posture solved, also when the pass is unsafe (None when not solved there)
    q_last: np.ndarray | None = None


def _blocked_reason(obstacle: str) -> str:
    return f"blocked by {obstacle}" if obstacle.startswith("fixture") else f"blocked by the {obstacle}"


#: a tilted variant must inspect at least this share of what the pass as planned does
#: (on the measured surface): a pose already near the water column's angle limit loses
#: its column when leant further
TILT_KEEPS = 0.99


class _Fitter:
    def __init__(self, verifier: Verifier, params: RobotFitParams, collider=None, inspects=None):
        self.verifier = verifier
        self.params = params
        self.collider = collider
        self.inspects = inspects
        self._planned: dict[int, tuple[Pass, float]] = {}

    def keeps(self, planned: Pass, variant: Pass, label: str) -> bool:
        """Whether ``variant`` (labelled ``label``) inspects what ``planned`` does: a
        reversed pass always (the same footprints); a tilted one when it inspects at
        least :data:`TILT_KEEPS` of the planned area on the measured surface (``inspects``:
        pass → mm²; without it, always)."""
        if self.inspects is None or "tilted" not in label:
            return True
        got = self._planned.get(id(planned))
        if got is None or got[0] is not planned:
            got = (planned, float(self.inspects(planned)))
            self._planned[id(planned)] = got
        return float(self.inspects(variant)) >= TILT_KEEPS * got[1] - 1e-9

    def check(self, sid: int, p: Pass, q_ref: np.ndarray) -> _Check:
        """The robot checks of the post-processor and, when they pass and the cell's
        obstacles are known, the collision check of the pass's own moves (first the
        tool's certain collisions at the points, which need no inverse kinematics)."""
        if self.collider is not None:
            hits = self.collider.pose_hits(p)
            if hits:
                return self._collided(p, hits)
        sp, off, _ = self.verifier.check_pass(sid, 0, p, q_ref)
        if off:
            return _Check(None, list(off), q_last=sp.q[-1] if np.isfinite(sp.q[-1]).all() else None)
        hits = self.collider.hits(sp) if self.collider is not None else {}
        if not hits:
            return _Check(sp.q[-1], [])
        return self._collided(p, hits)

    @staticmethod
    def _collided(p: Pass, hits: dict) -> _Check:
        n = len(p)
        off = [SimpleNamespace(index=(-1 if r == 0 else n if r == n + 1 else r - 1),
                               problems=(f"collision with {ob}",)) for r, (_, ob, _) in hits.items()]
        return _Check(None, off, hits)

    def safe(self, sid: int, p: Pass, q_ref: np.ndarray):
        c = self.check(sid, p, q_ref)
        return c.q_end, c.offences

    def split_at(self, p: Pass, offences) -> int:
        """Where to split: at the point before the first offending one (the move into it
        is the first that fails, the shared point is still reached from the first
        piece's configuration), at least ``min_piece_points`` from either end; the
        middle when the offences name no point of the pass (approach or retract)."""
        n, k = len(p), self.params.min_piece_points
        idx = [int(o.index) for o in offences if 0 < int(getattr(o, "index", -1)) < n]
        m = min(idx) - 1 if idx else n // 2
        return min(max(m, k - 1), n - k)

    def fix(self, sid: int, p: Pass, q_ref: np.ndarray, depth: int = 0, offences=(), tries=None):
        """([passes], label, last posture) or None; ``tries`` collects (label, pass,
        check) of every variant tried at this level."""
        for label, v in _variants(p, self.params):
            c = self.check(sid, v, q_ref)
            if tries is not None:
                tries.append((label, v, c))
            if c.q_end is not None and self.keeps(p, v, label):
                return [v], label, c.q_end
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

    # ------------------------------------------------------------------ trimming
    def bad_points(self, p: Pass, c: _Check) -> dict[int, tuple[str, str | None, float | None, set]]:
        """{point index: (reason, obstacle, signed distance, problems)} of what a check
        failed: a target's own index (the approach its first point, the retract its
        last), a colliding move the point it ends at."""
        n = len(p)
        out: dict[int, tuple[str, str | None, float | None, set]] = {}
        if c.hits:
            for r, (shape, ob, d) in c.hits.items():
                i = min(max(r - 1, 0), n - 1)
                out[i] = (_blocked_reason(ob), ob, d, {f"{shape} hits {ob}"})
            return out
        for o in c.offences:
            i = min(max(int(o.index), 0), n - 1)
            entry = out.setdefault(i, ("unreachable where the part lies", None, None, set()))
            entry[3].update(o.problems)
        return out

    def trim(self, sid: int, p: Pass, q_ref: np.ndarray, tries) -> tuple[list[Pass], list[dict], list[Pass], Any]:
        """Cut what no variant saves: the variant (or the pass as planned) with the
        fewest failing points, its failing points left out, each remaining run of
        points a piece with its own approach and retract, cut again (up to
        ``max_trim_rounds``) when a piece fails in turn. Returns (pieces kept,
        stretches given up as report entries, the same stretches as passes, last
        posture)."""
        # a tilt only when it saves clearly more of the pass: a tilted probe holds its water
        # column with less to spare where the scan's normals are off
        bad = [len(self.bad_points(v, c)) for _, v, c in tries]
        plain = [k for k, (lb, _, _) in enumerate(tries) if "tilted" not in lb]
        best = min(plain, key=lambda k: bad[k]) if plain else 0
        tilted = [k for k in range(len(tries)) if k not in plain and
                  bad[k] <= bad[best] - max(2, 0.25 * bad[best]) and self.keeps(tries[0][1], tries[k][1], tries[k][0])]
        if tilted:
            best = min(tilted, key=lambda k: bad[k])
        label, v, c = tries[best]
        kept: list[Pass] = []
        lost: list[tuple[dict, Pass]] = []
        q = self._trim(sid, v, q_ref, c, 0, kept, lost)
        for e, _ in lost:
            e["run_as"] = label
        return kept, [e for e, _ in lost], [piece for _, piece in lost], q

    def _trim(self, sid: int, v: Pass, q: np.ndarray, c: _Check, rnd: int, kept: list, lost: list):
        n, k = len(v), self.params.min_piece_points
        bad = self.bad_points(v, c)
        good = np.ones(n, dtype=bool)
        good[list(bad)] = False
        inspects = v.scan[:-1] & v.scan[1:]
        # runs of good points; too short a run, or one without an inspecting move, goes too
        runs = [(a, b - 1) for a, b in true_runs(good, k) if inspects[a:b - 1].any()]
        keep = np.zeros(n, dtype=bool)
        for a, b in runs:
            keep[a:b + 1] = True
        self._lose(v, keep, bad, lost)
        for a, b in runs:
            piece = _piece(v, a, b)
            pc = self.check(sid, piece, q)
            if pc.q_end is None and rnd == 0:        # a new approach or retract: run another way first
                got = self.fix(sid, piece, q, self.params.max_split_depth, pc.offences)
                if got is not None:
                    kept.extend(got[0])
                    q = got[2]
                    continue
            if pc.q_end is not None:
                kept.append(piece)
                q = pc.q_end
            elif rnd + 1 < self.params.max_trim_rounds:
                q = self._trim(sid, piece, q, pc, rnd + 1, kept, lost)
            else:
                self._lose(piece, np.zeros(len(piece), dtype=bool), self.bad_points(piece, pc), lost)
        return q

    def _lose(self, v: Pass, keep: np.ndarray, bad: dict, lost: list) -> None:
        """Report entries for the stretches of ``v`` not kept: each maximal stretch, its
        reason that of its failing points (the nearest one for points left out only
        because their run was too short)."""
        n = len(v)
        if keep.all():
            return
        if bad:
            idx = np.array(sorted(bad))
            nearest = idx[np.abs(np.arange(n)[:, None] - idx[None, :]).argmin(axis=1)]
        else:
            nearest = np.zeros(n, dtype=int)
        for i, j1 in true_runs(~keep):
            j = j1 - 1
            causes = [bad[int(m)] for m in sorted(set(nearest[i:j + 1].tolist())) if int(m) in bad] or \
                [("unreachable where the part lies", None, None, set())]
            reason = causes[0][0]
            problems = sorted(set().union(*(cz[3] for cz in causes)))
            depths = [cz[2] for cz in causes if cz[2] is not None]
            piece = _piece(v, max(i - 1, 0), min(j + 1, n - 1))
            entry = {"reason": reason, "problems": problems, "points": int(j - i + 1),
                     "scan_mm": round(_scan_mm(piece), 1),
                     "centre": [round(float(x), 1) for x in v.points[i:j + 1].mean(axis=0)]}
            obstacles = sorted({cz[1] for cz in causes if cz[1] is not None})
            if obstacles:
                entry["obstacle"] = obstacles[0]
                entry["clearance_mm"] = round(min(depths), 2) if depths else None
            lost.append((entry, piece))


def runnable(verifier: Verifier, params: RobotFitParams = RobotFitParams(), collider=None, inspects=None):
    """A function (segment id, pass) → the pass as the robot runs it safely from home —
    as given, or the first variant that is (reversed, tilted) — or None: what the
    coverage fill asks of every supplementary pass it considers, so the fill proposes
    only passes the robot and the cell allow (the robot fit confirms them in run
    order). ``inspects``: as for :func:`fit_plan`."""
    fitter = _Fitter(verifier, params, collider, inspects)

    def run(sid: int, p: Pass) -> Pass | None:
        if len(p) < 2:
            return None
        c = fitter.check(sid, p, verifier.q_home)
        if c.q_end is not None:
            return p
        for label, v in _variants(p, params):
            # the probe body and the water column are round about the probe axis: where they
            # hit, only a tilt changes what they occupy
            if c.hits and ("tilted" not in label or label.startswith("reversed")):
                continue
            if fitter.check(sid, v, verifier.q_home).q_end is not None and fitter.keeps(p, v, label):
                return v
        return None

    return run


def shaper(verifier: Verifier, params: RobotFitParams = RobotFitParams(), collider=None, inspects=None):
    """A function (segment id, pass) → the pieces of the pass the robot runs safely from
    home (the pass itself, a variant, or what trimming keeps; [] when nothing): for a
    pass made to go around an obstacle, which may leave the part or meet another.
    ``inspects``: as for :func:`fit_plan`."""
    fitter = _Fitter(verifier, params, collider, inspects)

    def run(sid: int, p: Pass) -> list[Pass]:
        if len(p) < 2:
            return []
        c = fitter.check(sid, p, verifier.q_home)
        if c.q_end is not None:
            return [p]
        tries = [("as planned", p, c)]
        got = fitter.fix(sid, p, verifier.q_home, fitter.params.max_split_depth, c.offences, tries)
        if got is not None:
            return got[0]
        return fitter.trim(sid, p, verifier.q_home, tries)[0]

    return run


def _fit_segment(fitter: _Fitter, seg: SegmentPlan, q_ref: np.ndarray, report: FitReport,
                 held: list[tuple[int, int, Pass]], si: int) -> tuple[SegmentPlan, SegmentPlan, np.ndarray]:
    """One segment's passes fitted in run order from the joints ``q_ref`` (rad): each
    kept as planned, run another way, cut (``trim_unsafe``), held out (a supplementary
    pass, recorded in ``held`` as (``si``, its position, the pass) and left as None) or
    kept unsafe, each recorded in ``report``. Returns (the fitted segment, the segment
    with every pass whole — cut ones as planned —, the joints after it)."""
    passes: list[Pass | None] = []
    whole: list[Pass] = []
    fill = (seg.diagnostics.get("refinement") or {}).get("fill") or {}
    n_sup = int(fill.get("supplementary_passes", 0) or 0)
    n_sup_out = 0
    for pi, p in enumerate(seg.passes):
        supplementary = p.kind == "supplementary"
        n_before = len(passes)
        c = fitter.check(seg.id, p, q_ref)
        if c.q_end is not None:
            passes.append(p)
            whole.append(p)
            q_ref = c.q_end
        else:
            problems = sorted({name for o in c.offences for name in o.problems})
            tries = [("as planned", p, c)]
            got = fitter.fix(seg.id, p, q_ref, offences=c.offences, tries=tries)
            if got is not None:
                new, label, q_ref = got
                passes.extend(new)
                whole.extend(new)
                report.changes.append({"segment": int(seg.id), "pass": pi, "offences": len(c.offences),
                                       "problems": problems, "fix": label, "pieces": len(new)})
            elif fitter.params.trim_unsafe:
                pieces, entries, stretches, q_end = fitter.trim(seg.id, p, q_ref, tries)
                passes.extend(pieces)
                whole.append(p)
                for e, st in zip(entries, stretches):
                    report.removed.append((int(seg.id), len(report.trimmed), st))
                    report.trimmed.append({"segment": int(seg.id), "pass": pi,
                                           "supplementary": bool(supplementary), **e})
                if q_end is not None:
                    q_ref = q_end
            elif fitter.params.drop_unsafe_supplementary and supplementary:
                report.dropped_supplementary.append({
                    "segment": int(seg.id), "pass": pi, "problems": problems, "scan_mm": round(_scan_mm(p), 1),
                    "centre": [round(float(x), 1) for x in p.points.mean(axis=0)], "offences": len(c.offences)})
                held.append((si, len(passes), p))
                passes.append(None)
                whole.append(p)
            else:
                passes.append(p)
                whole.append(p)
                report.unsafe_passes.append({"segment": int(seg.id), "pass": pi, "offences": len(c.offences),
                                             "problems": problems})
                if c.q_last is not None:
                    q_ref = c.q_last
        if supplementary:
            n_sup_out += len(passes) - n_before
    diag = dict(seg.diagnostics)
    if fill and fitter.params.trim_unsafe and n_sup_out != n_sup:
        ref = dict(diag.get("refinement") or {})
        ref["fill"] = dict(fill, supplementary_passes=n_sup_out)
        diag["refinement"] = ref
    return SegmentPlan(seg.id, passes, diag), SegmentPlan(seg.id, whole, dict(seg.diagnostics)), q_ref


def fit_plan(plan: Plan, verifier: Verifier, params: RobotFitParams = RobotFitParams(),
             collider=None, inspects=None) -> tuple[Plan, FitReport]:
    """A plan whose failing passes are run another way where that makes them safe, and
    (``params.trim_unsafe``) cut where nothing does.

    collider: the cell's :class:`~ndi_studio.postproc.cell_check.PassCollider` (None:
    the robot checks alone); with it a pass whose probe, water column or arm would
    meet the part, the table or a fixture is run another way or cut like an
    unreachable one. Passes that are safe as planned are kept unchanged (so a safe
    plan comes back identical). inspects: pass → the area it inspects on the measured
    surface (mm²; None: not checked): a tilted variant must keep it (:data:`TILT_KEEPS`).
    Returns (new plan, report); the plan's extras are kept.
    """
    fitter = _Fitter(verifier, params, collider, inspects)
    report = FitReport()
    segments, whole_segments = [], []
    q_ref = verifier.q_home
    held: list[tuple[int, int, Pass]] = []   # (segment position, pass position, pass) left out
    total = sum(_scan_mm(p) for p in plan.passes())
    for seg in plan.segments:
        fitted, whole, q_ref = _fit_segment(fitter, seg, q_ref, report, held, len(segments))
        segments.append(fitted)
        whole_segments.append(whole)
    if report.trimmed:
        report.whole = Plan(plan.probe, whole_segments, dict(plan.extras))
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
