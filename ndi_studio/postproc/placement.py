"""Where to put the part so that the robot can inspect all of it: placement search.

When some targets stay unsafe after :mod:`.robot_fit`, the part is in the wrong place
for this robot (too close, too far, its near end under the wrist singularity). The
part sits on a table, so it can be moved in x and y and turned about the vertical.
A move is the rigid map ``T(d, θ)``: turn by θ about the vertical through the plan's
centre c (plan view), then shift by d = (dx, dy, 0). The coverage model is rigid, so
the moved plan inspects the moved part exactly as the plan inspects the part.

Search (:func:`search_placement`):

1. candidates on a grid (shifts every ``shift_step_mm`` within ``max_shift_mm``,
   turns every ``turn_step_deg``), ranked by the size of the move,
   ``|d| + mm_per_deg·|θ|``;
2. a cheap screen on every candidate: each target's wrist centre (fixed in the tool
   frame, so it moves rigidly with T) must lie inside the arm's reach shell and away
   from axis 1 by the cell's margins plus ``reach_extra_mm``;
3. the full check of :class:`~ndi_studio.postproc.post.Verifier` — the post-
   processor's own — on the moved plan, in rank order, with margins tightened by
   ``wrist_extra_deg`` / ``reach_extra_mm`` so that re-planning the re-scanned part
   (a slightly different plan) still passes. The first candidate whose every pass is
   safe is the suggestion.

When no single move makes every pass safe (a part larger than the robot's reach),
:func:`plan_setups` proposes the fewest setups it finds (greedy set cover of the
passes by scan length): each a placement with the passes and segments it inspects.

Units mm and degrees; frames: the robot base frame (z up). θ > 0 is counter-clockwise
seen from above.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..types import Pass, Plan, SegmentPlan
from ..robots.checks import CheckLimits
from .post import Verifier
from .targets import pass_targets


@dataclass(frozen=True)
class PlacementParams:
    """Search grid and extra margins (see the module docstring). mm, degrees.

    max_shift_mm / shift_step_mm: shifts tried around where the part is (also any
    shift that brings its centre within ``reach_disc_mm`` of axis 1; None: the robot's
    published reach plus :data:`REACH_DISC_EXTRA_MM`, 620 mm for the IRB-120); max_turn_deg /
    turn_step_deg: turns about the vertical; mm_per_deg: what a degree of turn costs
    against a millimetre of shift; wrist_extra_deg / reach_extra_mm / joint_extra_deg:
    margins beyond the cell's for the suggested place; max_full_checks /
    max_joint_screens: effort limits per search stage; coarse_factor: the coarse grid's
    steps are this many fine steps; max_setups: most setups proposed."""

    max_shift_mm: float = 300.0
    shift_step_mm: float = 10.0
    max_turn_deg: float = 180.0
    turn_step_deg: float = 5.0
    mm_per_deg: float = 2.0
    wrist_extra_deg: float = 2.0
    reach_extra_mm: float = 10.0
    joint_extra_deg: float = 2.0
    reach_disc_mm: float | None = None
    max_full_checks: int = 60
    max_joint_screens: int = 4000
    coarse_factor: int = 3
    max_setups: int = 4


@dataclass
class Placement:
    """A move of the part on the table: ``T`` (4×4, mm, base frame) takes the part from
    where it was scanned to where it should go; ``shift_mm`` = (dx, dy); ``turn_deg``
    about the vertical through ``centre`` (x, y); ``passes``: (segment id, pass index)
    of the plan's passes this placement makes safe."""

    T: np.ndarray
    shift_mm: tuple[float, float]
    turn_deg: float
    centre: tuple[float, float]
    passes: list[tuple[int, int]] = field(default_factory=list)
    scan_length_mm: float = 0.0

    def sentence(self) -> str:
        """One line a technician can act on."""
        dx, dy = self.shift_mm
        moves = []
        dist = math.hypot(dx, dy)
        if dist >= 0.5:
            parts = [f"{abs(v):.0f} mm in {'+' if v > 0 else '-'}{ax}" for v, ax in ((dx, "x"), (dy, "y"))
                     if abs(v) >= 0.5]
            moves.append("move the part " + " and ".join(parts) + " (robot base frame)")
        if abs(self.turn_deg) >= 0.05:
            sense = "counter-clockwise" if self.turn_deg > 0 else "clockwise"
            moves.append(f"turn it {abs(self.turn_deg):g}° {sense} seen from above, about its centre "
                         f"(x {self.centre[0]:.0f}, y {self.centre[1]:.0f} mm)")
        if not moves:
            return "leave the part where it is"
        return "; ".join(moves) + "; then re-scan"

    def to_dict(self, why: str = "") -> dict[str, Any]:
        return {"T": [[round(float(v), 6) for v in row] for row in self.T],
                "translation_mm": [round(float(self.T[0, 3]), 3), round(float(self.T[1, 3]), 3), 0.0],
                "shift_of_centre_mm": [round(self.shift_mm[0], 3), round(self.shift_mm[1], 3), 0.0],
                "rotation_deg": round(self.turn_deg, 3),
                "centre_mm": [round(self.centre[0], 3), round(self.centre[1], 3)],
                "instruction": self.sentence(),
                "why": why}


def move_matrix(centre: tuple[float, float], shift: tuple[float, float], turn_deg: float) -> np.ndarray:
    """T(d, θ): turn by θ about the vertical through ``centre``, then shift by d."""
    c, s = math.cos(math.radians(turn_deg)), math.sin(math.radians(turn_deg))
    r = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    cc = np.array([centre[0], centre[1], 0.0])
    T = np.eye(4)
    T[:3, :3] = r
    T[:3, 3] = cc + np.array([shift[0], shift[1], 0.0]) - r @ cc
    return T


def transform_plan(plan: Plan, T: np.ndarray, keep: set[tuple[int, int]] | None = None) -> Plan:
    """The plan moved rigidly by ``T`` (4×4, mm); with ``keep``, only those
    (segment id, pass index) passes (segments left empty are dropped)."""
    from ..geometry import matrix_to_quat

    r, t = np.asarray(T[:3, :3]), np.asarray(T[:3, 3])
    segments = []
    for seg in plan.segments:
        passes = []
        for pi, p in enumerate(seg.passes):
            if keep is not None and (seg.id, pi) not in keep:
                continue
            passes.append(p.like(p.points @ r.T + t, matrix_to_quat(r[None] @ p.rotations()), p.scan.copy()))
        if passes:
            segments.append(SegmentPlan(seg.id, passes, dict(seg.diagnostics)))
    return Plan(plan.probe, segments, dict(plan.extras))


def _centre(plan: Plan) -> tuple[float, float]:
    pts = np.vstack([p.points for p in plan.passes()])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return float(round(0.5 * (lo[0] + hi[0]), 3)), float(round(0.5 * (lo[1] + hi[1]), 3))


#: how far beyond the arm's reach (axis 2 → wrist centre) a part's centre may be moved to
REACH_DISC_EXTRA_MM = 40.0


def _for_robot(params: PlacementParams, verifier: Verifier) -> PlacementParams:
    """``params`` with ``reach_disc_mm`` resolved for the verifier's robot."""
    if params.reach_disc_mm is not None:
        return params
    spec = verifier.robot.spec
    reach = spec.reach_mm if spec is not None else verifier.solver.geometry.reach_max
    return dataclasses.replace(params, reach_disc_mm=float(reach) + REACH_DISC_EXTRA_MM)


def _candidates(params: PlacementParams, centre: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """(K, 3) rows (dx, dy, θ) ranked by move size, the identity first: every shift on
    the grid (multiples of the step, so the identity is on it) up to ``max_shift_mm``,
    or one that brings the part's ``centre`` within ``reach_disc_mm`` of axis 1 (a part
    scanned far out of reach is moved into it, however far that is)."""
    step = params.shift_step_mm
    far = math.hypot(*centre) + params.reach_disc_mm
    n = int(math.floor(max(params.max_shift_mm, far) / step))
    g = np.arange(-n, n + 1) * step
    dx, dy = np.meshgrid(g, g, indexing="ij")
    shifts = np.column_stack([dx.ravel(), dy.ravel()])
    near = np.hypot(shifts[:, 0], shifts[:, 1]) <= params.max_shift_mm + 1e-9
    inside = np.hypot(shifts[:, 0] + centre[0], shifts[:, 1] + centre[1]) <= params.reach_disc_mm
    shifts = shifts[near | inside]
    m = int(math.floor(params.max_turn_deg / params.turn_step_deg))
    turns = np.arange(-m, m + 1) * params.turn_step_deg
    turns = turns[(turns > -180.0 + 1e-9) & (turns <= 180.0 + 1e-9)]
    c = np.column_stack([np.tile(shifts, (len(turns), 1)), np.repeat(turns, len(shifts))])
    cost = np.hypot(c[:, 0], c[:, 1]) + params.mm_per_deg * np.abs(c[:, 2])
    order = np.lexsort((c[:, 2], c[:, 1], c[:, 0], np.round(cost, 6)))
    return c[order]


class _Screen:
    """Cheap reach screen: the wrist centres of each pass's targets (at most
    ``per_pass`` of them, ends included), moved rigidly per candidate."""

    def __init__(self, plan: Plan, verifier: Verifier, extra_mm: float, per_pass: int = 12):
        solver = verifier.solver
        self.g = solver.geometry
        self.robot, self.analytic = verifier.robot, solver.analytic
        wcs, starts, keys, rots, poss = [], [], [], [], []
        n = 0
        for seg in plan.segments:
            for pi, p in enumerate(seg.passes):
                t = pass_targets(seg.id, pi, p, verifier.cell.motion.clearance)
                pick = np.unique(np.round(np.linspace(0, len(t) - 1, min(per_pass, len(t)))).astype(int))
                wc, _ = solver.analytic.wrist_centres(t.rot[pick], t.pos[pick])
                wcs.append(wc)
                rots.append(t.rot[pick])
                poss.append(t.pos[pick])
                starts.append(n)
                n += len(wc)
                keys.append((int(seg.id), pi))
        self.wc = np.vstack(wcs)
        self.rot, self.pos = np.concatenate(rots), np.vstack(poss)
        self.starts = np.asarray(starts)
        self.keys = keys
        self.margin = verifier.limits.reach_margin_mm + extra_mm

    def pass_ok(self, centre, cand: np.ndarray) -> np.ndarray:
        """(K, n_passes) bool: every screened target of the pass is inside the shell."""
        g = self.g
        cc = np.array([centre[0], centre[1]])
        th = np.radians(cand[:, 2])
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        rel = self.wc[None, :, :2] - cc
        x = c * rel[..., 0] - s * rel[..., 1] + cc[0] + cand[:, :1]
        y = s * rel[..., 0] + c * rel[..., 1] + cc[1] + cand[:, 1:2]
        rho = np.hypot(x, y)
        reach = np.hypot(rho, self.wc[None, :, 2] - g.d1)
        ok = (reach <= g.reach_max - self.margin) & (reach >= g.reach_min + self.margin) & (rho >= self.margin)
        return np.minimum.reduceat(ok.astype(np.int8), self.starts, axis=1).astype(bool)

    def joints_ok(self, T: np.ndarray, limits: CheckLimits) -> np.ndarray:
        """(n_passes,) bool: some arm configuration has every screened target of the
        pass inside the joint limits (axes 1-5, with ``limits.joint_margin_deg``) and
        clear of the wrist singularity. Necessary, not sufficient: the full check
        follows."""
        r, t = T[:3, :3], T[:3, 3]
        br = self.analytic.solve(r[None] @ self.rot, self.pos @ r.T + t)
        q = np.degrees(br.q)  # (8, n, 6)
        lo = np.degrees(self.robot.lower)[:5] + limits.joint_margin_deg
        hi = np.degrees(self.robot.upper)[:5] - limits.joint_margin_deg
        with np.errstate(invalid="ignore"):
            ok = np.all((q[..., :5] >= lo) & (q[..., :5] <= hi), axis=2)
            ok &= np.abs(np.sin(np.radians(q[..., 4]))) > math.sin(math.radians(limits.wrist_margin_deg))
        per_branch = np.minimum.reduceat(ok.astype(np.int8), self.starts, axis=1)  # (8, n_passes)
        return per_branch.max(axis=0).astype(bool)

    def blocks(self, centre, cand: np.ndarray, size: int = 1024):
        for start in range(0, len(cand), size):
            yield cand[start:start + size], self.pass_ok(centre, cand[start:start + size])


def _strict(verifier: Verifier, params: PlacementParams) -> Verifier:
    lim = verifier.limits
    strict = CheckLimits(wrist_margin_deg=lim.wrist_margin_deg + params.wrist_extra_deg,
                         reach_margin_mm=lim.reach_margin_mm + params.reach_extra_mm,
                         max_step_deg=lim.max_step_deg, speed_factor=lim.speed_factor,
                         fk_pos_mm=lim.fk_pos_mm, fk_rot_deg=lim.fk_rot_deg,
                         joint_margin_deg=lim.joint_margin_deg + params.joint_extra_deg)
    return Verifier(verifier.cell, verifier.options, limits=strict)


def _scan_lengths(plan: Plan) -> dict[tuple[int, int], float]:
    out = {}
    for seg in plan.segments:
        for pi, p in enumerate(seg.passes):
            out[(int(seg.id), pi)] = float(np.linalg.norm(np.diff(p.points, axis=0), axis=1).sum())
    return out


def _safe_passes(plan: Plan, verifier: Verifier, T: np.ndarray, among: set[tuple[int, int]]) -> set[tuple[int, int]]:
    """The passes of ``among`` that are safe, each on its own from home, after moving
    the plan by T."""
    moved = transform_plan(plan, T)
    safe = set()
    for seg in moved.segments:
        for pi, p in enumerate(seg.passes):
            if (int(seg.id), pi) in among and not verifier.check_pass(seg.id, pi, p, verifier.q_home)[1]:
                safe.add((int(seg.id), pi))
    return safe


def _first_safe(plan: Plan, screen: "_Screen", strict: Verifier, centre, cand: np.ndarray, params: PlacementParams,
                max_cost: float = math.inf):
    """The first candidate (in the given order, cost below ``max_cost``) that passes
    the reach and joint screens and the full check; (row, screened, checked)."""
    checked = screened = 0
    for block, ok in screen.blocks(centre, cand):
        for row in block[ok.all(axis=1)]:
            if _cost(row, params) >= max_cost:
                return None, screened, checked
            T = move_matrix(centre, (float(row[0]), float(row[1])), float(row[2]))
            screened += 1
            if screened > params.max_joint_screens:
                return None, screened, checked
            if not screen.joints_ok(T, strict.limits).all():
                continue
            checked += 1
            if strict.verify(transform_plan(plan, T)).ok:
                return row, screened, checked
            if checked >= params.max_full_checks:
                return None, screened, checked
    return None, screened, checked


def _cost(row: np.ndarray, params: PlacementParams) -> float:
    return float(math.hypot(row[0], row[1]) + params.mm_per_deg * abs(row[2]))


def search_placement(plan: Plan, verifier: Verifier, params: PlacementParams = PlacementParams()) -> Placement | None:
    """The smallest move (see the module docstring) after which every pass of ``plan``
    is safe, or None if none is found.

    Coarse to fine: the grid at ``coarse_factor`` times the steps finds a safe move
    (if any) within a bounded effort; then the fine grid is searched, in order, among
    the moves smaller than that one."""
    if verifier.solver.geometry is None or verifier.solver.analytic is None:
        return None
    params = _for_robot(params, verifier)
    centre = _centre(plan)
    screen = _Screen(plan, verifier, params.reach_extra_mm)
    strict = _strict(verifier, params)
    k = params.coarse_factor
    coarse = dataclasses.replace(params, shift_step_mm=k * params.shift_step_mm, turn_step_deg=k * params.turn_step_deg)
    best, _, _ = _first_safe(plan, screen, strict, centre, _candidates(coarse, centre), params)
    if best is None:
        return None
    fine, _, _ = _first_safe(plan, screen, strict, centre, _candidates(params, centre), params,
                          max_cost=_cost(best, params))
    row = fine if fine is not None else best
    T = move_matrix(centre, (float(row[0]), float(row[1])), float(row[2]))
    lengths = _scan_lengths(plan)
    return Placement(T, (float(row[0]), float(row[1])), float(row[2]), centre, sorted(lengths), sum(lengths.values()))


def plan_setups(plan: Plan, verifier: Verifier, params: PlacementParams = PlacementParams()) -> tuple[list[Placement], list[tuple[int, int]]]:
    """Fewest placements found that together make every pass safe (greedy by scan
    length); returns (setups, passes no placement on the grid makes safe)."""
    if verifier.solver.geometry is None or verifier.solver.analytic is None:
        return [], [(int(s.id), pi) for s in plan.segments for pi in range(len(s.passes))]
    params = _for_robot(params, verifier)
    centre = _centre(plan)
    k = params.coarse_factor  # the coarse grid: every candidate is screened here
    cand = _candidates(dataclasses.replace(params, shift_step_mm=k * params.shift_step_mm,
                                           turn_step_deg=k * params.turn_step_deg), centre)
    screen = _Screen(plan, verifier, params.reach_extra_mm)
    strict = _strict(verifier, params)
    lengths = _scan_lengths(plan)
    length_vec = np.array([lengths[k] for k in screen.keys])
    remaining = np.ones(len(screen.keys), dtype=bool)
    ok_all = np.vstack([ok for _, ok in screen.blocks(centre, cand)])
    setups: list[Placement] = []
    while remaining.any() and len(setups) < params.max_setups:
        gain = (ok_all & remaining[None, :]) @ length_vec
        if gain.max() <= 0:
            break
        # the best-screened candidates (ties: the smaller move, which comes first)
        top = np.argsort(-gain, kind="stable")[: max(1, params.max_full_checks // params.max_setups)]
        best, best_gain, best_set = None, 0.0, set()
        among = {screen.keys[i] for i in np.flatnonzero(remaining)}
        for k in top:
            if gain[k] <= best_gain:
                break
            row = cand[k]
            T = move_matrix(centre, (float(row[0]), float(row[1])), float(row[2]))
            safe = _safe_passes(plan, strict, T, among)
            g = sum(lengths[s] for s in safe)
            if g > best_gain:
                best, best_gain, best_set = (T, row), g, safe
        if best is None:
            break
        T, row = best
        keys = sorted(best_set)
        setups.append(Placement(T, (float(row[0]), float(row[1])), float(row[2]), centre, keys, best_gain))
        for key in best_set:
            remaining[screen.keys.index(key)] = False
    return setups, [screen.keys[i] for i in np.flatnonzero(remaining)]
