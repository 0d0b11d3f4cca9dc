"""Passes sampled at equal arc length (paper Sec. III-C): each interpolated pass curve is
walked on the surface at the pass point spacing d, every sample given the probe pose,
and the stretches where the water column would not hold on the surface cut out. Units
mm, robot base frame."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..coverage import ModelConstants, SurfaceModel, column_holds
from . import bezier as bz
from ..geometry import frames_from_x_z, matrix_to_quat, normalize, true_runs
from ..types import Pass, ProbeSpec
from .passes import PassParams
from ..surface.poses import SurfaceQuery, pose_frames


class PassCurve:
    """One pass as a function of arc length σ (mm): the Bézier curve for σ ∈ [cut0,
    cut1] ⊂ [0, L] (σ → u by Newton on the arc-length integral) and, beyond, two
    continuations that leave the curve at those arc lengths along its tangent, for
    σ ∈ [cut0 − ext, cut0) and (cut1, cut1 + ext_hi] (``ext_hi`` None: ``ext``).

    With ``axes`` (rows v1, v2, v3) the continuations are drawn in the (v1, v2) plane
    — their points are dropped onto the surface along −v3, so only that plane matters
    and σ there is distance in it — and may bend: at end ``k`` (0 start, 1 end) the
    direction of travel turns at ``turn[k]`` rad per mm (signed, about +v3, per mm
    run away from the curve) until the pass heads ``max_angle_deg`` from +v1, then
    runs straight. Without ``axes``: straight 3-D continuations at the curve ends."""

    def __init__(self, ctrl: np.ndarray, ext: float, ext_hi: float | None = None, axes: np.ndarray | None = None,
                 turn: tuple[float, float] = (0.0, 0.0), max_angle_deg: float = 90.0,
                 cuts: tuple[float, float] | None = None):
        self.ctrl = np.asarray(ctrl, dtype=float)
        self.table = bz.arc_length_table(self.ctrl)
        self.length = self.table.total
        self.ext = float(ext)
        self.ext_hi = self.ext if ext_hi is None else float(ext_hi)
        self.axes = None if axes is None else np.asarray(axes, dtype=float)
        self.turn = (float(turn[0]), float(turn[1]))
        self.max_angle = math.radians(max_angle_deg)
        c0, c1 = (0.0, self.length) if cuts is None or self.axes is None else cuts
        self.cut0 = float(min(max(c0, 0.0), self.length))
        self.cut1 = float(min(max(c1, self.cut0), self.length))
        u = bz.t_at_arc_length(self.ctrl, np.array([self.cut0, self.cut1]), self.table)
        d = bz.derivative(self.ctrl, u)
        self.t0, self.t1 = normalize(d[0]), normalize(d[1])
        self.p0, self.p1 = bz.evaluate(self.ctrl, u)

    def with_ends(self, turn: tuple[float, float], ext: float, ext_hi: float,
                  cuts: tuple[float, float] | None = None) -> "PassCurve":
        """The same curve with other continuations."""
        return PassCurve(self.ctrl, ext, ext_hi, self.axes, turn, math.degrees(self.max_angle), cuts)

    @property
    def lo(self) -> float:
        return self.cut0 - self.ext

    @property
    def hi(self) -> float:
        return self.cut1 + self.ext_hi

    def heading(self, sigma: float) -> tuple[np.ndarray, float]:
        """Point on the curve at arc length σ ∈ [0, L] and its heading (rad from +v1 in
        the (v1, v2) plane)."""
        u = bz.t_at_arc_length(self.ctrl, np.array([sigma]), self.table)
        t = bz.derivative(self.ctrl, u)[0]
        return bz.evaluate(self.ctrl, u)[0], math.atan2(float(t @ self.axes[1]), float(t @ self.axes[0]))

    def continuation(self, end: int, s: np.ndarray, turn: float, depart: float | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Points (P, 3) and unit directions of travel (P, 3) at distances s ≥ 0 (P,)
        beyond the curve, leaving it at arc length ``depart`` (None: this end's cut)
        backwards (end 0) or forwards (end 1), bending at ``turn`` rad/mm."""
        s = np.asarray(s, dtype=float).reshape(-1)
        v1, v2 = self.axes[0], self.axes[1]
        base, a0 = self.heading(self.cut0 if end == 0 else self.cut1) if depart is None else self.heading(depart)
        lim = self.max_angle
        # the heading runs from a0 (the pass heading at the departure) towards ±lim;
        # going backwards from the start, the path's own direction is the reverse
        if turn == 0.0:
            s_turn = 0.0
        else:
            s_turn = max(0.0, ((lim if turn > 0 else -lim) - a0) / turn)
        st = np.minimum(s, s_turn)
        ang = a0 + turn * st
        if turn == 0.0:
            dx, dy = st * math.cos(a0), st * math.sin(a0)
        else:
            dx = (np.sin(ang) - math.sin(a0)) / turn
            dy = (math.cos(a0) - np.cos(ang)) / turn
        rest = s - st
        dx = dx + rest * np.cos(ang)
        dy = dy + rest * np.sin(ang)
        sgn = -1.0 if end == 0 else 1.0
        pts = base + sgn * (dx[:, None] * v1 + dy[:, None] * v2)
        tan = np.cos(ang)[:, None] * v1 + np.sin(ang)[:, None] * v2
        return pts, tan

    def at(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points (P, 3) and unit tangents (P, 3) at arc lengths σ (P,)."""
        s = np.asarray(sigma, dtype=float).reshape(-1)
        pts = np.empty((len(s), 3))
        tan = np.empty((len(s), 3))
        inner = (s >= self.cut0) & (s <= self.cut1)
        if inner.any():
            u = bz.t_at_arc_length(self.ctrl, s[inner], self.table)
            pts[inner] = bz.evaluate(self.ctrl, u)
            tan[inner] = normalize(bz.derivative(self.ctrl, u))
        lo, hi = s < self.cut0, s > self.cut1
        if self.axes is None:
            pts[lo] = self.p0 + (s[lo, None] - self.cut0) * self.t0
            tan[lo] = self.t0
            pts[hi] = self.p1 + (s[hi, None] - self.cut1) * self.t1
            tan[hi] = self.t1
        else:
            if lo.any():
                pts[lo], tan[lo] = self.continuation(0, self.cut0 - s[lo], self.turn[0])
            if hi.any():
                pts[hi], tan[hi] = self.continuation(1, s[hi] - self.cut1, self.turn[1])
        return pts, tan

    def sample(self, a: float, b: float, d: float, min_last_fraction: float = 0.05) -> np.ndarray:
        """Arc lengths from a to b, steps of d, the last step shorter and ending at b
        (two equal shorter steps instead of a sliver, as :func:`bezier.sample_arc_length`)."""
        length = b - a
        if length <= 0:
            return np.array([a])
        k = int(math.floor(length / d * (1 + 1e-12)))
        s = a + d * np.arange(k + 1)
        s = s[s < b - 1e-9 * d]
        rem = b - s[-1]
        if len(s) >= 2 and rem < min_last_fraction * d:
            s[-1] = b - 0.5 * (d + rem)
        return np.concatenate([s, [b]])


@dataclass
class PieceStats:
    """Per-segment counts from the end trimming (JSON-friendly); end_turns: pass ends
    that bend in (:func:`_extended`)."""

    pieces: int = 0
    dropped_passes: list[int] = field(default_factory=list)
    split_passes: list[int] = field(default_factory=list)
    interior_invalid_points: int = 0
    end_shrinks: int = 0
    end_turns: int = 0


class ColumnTest:
    """The coverage model's water-column test on one segment mesh (built once), from
    the project's judge (:func:`ndi_studio.coverage.column_holds`).

    By default only its footprint part is applied (≥ 95 % of the footprint grid on the
    surface within ±4 mm): the planner's pose axis *is* the surface normal under the
    origin (smoothed over its neighbours), so the model's 5° axis condition holds by
    construction — except against the single noisy triangle of a scanned mesh, which
    the trimming must not chase. ``strict`` applies the full test, axis included.
    """

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray, probe: ProbeSpec, strict: bool = False):
        self.model = SurfaceModel(vertices, triangles)
        self.probe = probe
        self.constants = ModelConstants() if strict else ModelConstants(hold_angle_deg=90.0)

    def holds(self, points: np.ndarray, rotations: np.ndarray) -> np.ndarray:
        if len(points) == 0:
            return np.zeros(0, dtype=bool)
        return column_holds(self.model, points, rotations, self.probe, self.constants).holds


def _poses_at(curve: PassCurve, sigma: np.ndarray, surface: SurfaceQuery):
    """On-surface points, frames (x = tangent in the tangent plane) and hit mask."""
    pts, tan = curve.at(sigma)
    hp, nrm, hit = surface.project(pts)
    rot = np.full((len(sigma), 3, 3), np.nan)
    if hit.any():
        rot[hit] = frames_from_x_z(tan[hit], nrm[hit])
    return hp, rot, hit


def _valid(curves: list[PassCurve], which: np.ndarray, sigma: np.ndarray, surface: SurfaceQuery,
           column: ColumnTest) -> np.ndarray:
    """Water column holds at arc length sigma[j] of pass curves[which[j]] (batched)."""
    ok = np.zeros(len(sigma), dtype=bool)
    pts_all = np.zeros((len(sigma), 3))
    rot_all = np.zeros((len(sigma), 3, 3))
    hit_all = np.zeros(len(sigma), dtype=bool)
    for i in np.unique(which):
        sel = np.flatnonzero(which == i)
        hp, rot, hit = _poses_at(curves[i], sigma[sel], surface)
        pts_all[sel], rot_all[sel], hit_all[sel] = hp, rot, hit
    if hit_all.any():
        ok[hit_all] = column.holds(pts_all[hit_all], rot_all[hit_all])
    return ok


def sample_passes(ctrl: np.ndarray, surface: SurfaceQuery, column: ColumnTest, probe: ProbeSpec,
                  params: PassParams, axes: np.ndarray | None = None) -> tuple[list[list[Pass]], PieceStats]:
    """Sample every pass, keep it where the footprint's water column holds, and give
    on-surface poses. Returns, per pass (in index order, all travelling along +v1),
    its pieces as :class:`Pass` objects (usually one; more where the pass crosses a
    hole), and the trimming statistics. ``axes`` (rows v1, v2, v3): the end
    continuations are drawn in the (v1, v2) plane and may turn (:func:`_extended`);
    None: straight continuations along the end tangents."""
    d = params.spacing_mm
    curves = _extended(ctrl, surface, column, probe, params, axes)
    stats = PieceStats(end_turns=int(sum((c.turn[0] != 0.0) + (c.turn[1] != 0.0) for c in curves)))
    # 1. coarse scan at d/2 along the extended passes
    step = 0.5 * d
    grids = [np.linspace(c.lo, c.hi, max(3, int(math.ceil((c.hi - c.lo) / step)) + 1)) for c in curves]
    which = np.concatenate([np.full(len(g), i) for i, g in enumerate(grids)])
    sig = np.concatenate(grids)
    hit_all = np.zeros(len(sig), dtype=bool)
    ok_all = np.zeros(len(sig), dtype=bool)
    pts_all = np.zeros((len(sig), 3))
    rot_all = np.zeros((len(sig), 3, 3))
    for i in range(len(curves)):
        sel = which == i
        hp, rot, hit = _poses_at(curves[i], sig[sel], surface)
        pts_all[sel], rot_all[sel], hit_all[sel] = hp, rot, hit
    if hit_all.any():
        ok_all[hit_all] = column.holds(pts_all[hit_all], rot_all[hit_all])
    # 2. pieces: runs of ray hits; within each, first … last valid sample
    brackets = []  # (pass, lo_invalid, hi_valid, is_start) for bisection
    pieces = []    # (pass, start_idx_in_brackets, end_idx_in_brackets)
    for i, g in enumerate(grids):
        sel = np.flatnonzero(which == i)
        hit, ok = hit_all[sel], ok_all[sel]
        # a lone missed sample between hits is a crack in the mesh, not a hole: it
        # does not split the pass (its point is dropped when the pass is resampled)
        crack = ~hit & np.roll(hit, 1) & np.roll(hit, -1)
        crack[[0, -1]] = False
        runs = [(a, b - 1) for a, b in true_runs(hit | crack)]   # inclusive
        kept = 0
        for a, b in runs:
            if g[b] < curves[i].cut0 or g[a] > curves[i].cut1:
                continue  # surface met by an end extension only: not this pass
            v = np.flatnonzero(ok[a:b + 1]) + a
            if len(v) == 0:
                continue
            f, l = int(v[0]), int(v[-1])
            stats.interior_invalid_points += int((~ok[f:l + 1]).sum())
            bs = len(brackets)
            brackets.append((i, g[f - 1] if f > 0 else g[f], g[f], True))
            brackets.append((i, g[l + 1] if l + 1 < len(g) else g[l], g[l], False))
            pieces.append((i, bs, bs + 1))
            kept += 1
        if kept == 0:
            stats.dropped_passes.append(i)
        elif kept > 1:
            stats.split_passes.append(i)
    # 3. bisection on every end at once: bad (invalid) side → good (valid) side
    ends = _bisect_ends(brackets, curves, surface, column, params)
    out: list[list[Pass]] = [[] for _ in curves]
    for i, bs, be in pieces:
        a, b = float(ends[bs]), float(ends[be])
        if b < a:  # a piece valid at a single sample only
            a = b = 0.5 * (a + b)
        if b - a < params.min_pass_mm:
            continue
        p = _final_pass(curves[i], a, b, d, surface, column, params, stats)
        if p is not None:
            out[i].append(p)
            stats.pieces += 1
    stats.dropped_passes = sorted(set(stats.dropped_passes) | {i for i in range(len(curves)) if not out[i]})
    return out, stats


def _bisect_ends(brackets: list, curves: list[PassCurve], surface: SurfaceQuery, column: ColumnTest,
                 params: PassParams) -> np.ndarray | None:
    """Every piece end located by bisection between its last valid and first invalid
    sample (all ends at once), then pulled inside by ``end_margin_mm``; σ, mm."""
    if not brackets:
        return None
    pi = np.array([b[0] for b in brackets])
    bad = np.array([b[1] for b in brackets], dtype=float)
    good = np.array([b[2] for b in brackets], dtype=float)
    active = bad != good
    for _ in range(params.bisect_iters):
        if not active.any():
            break
        mid = 0.5 * (bad + good)
        idx = np.flatnonzero(active)
        ok = _valid(curves, pi[idx], mid[idx], surface, column)
        good[idx[ok]] = mid[idx[ok]]
        bad[idx[~ok]] = mid[idx[~ok]]
    is_start = np.array([b[3] for b in brackets])
    # pull each located end inside by the margin
    pull = np.where(active, params.end_margin_mm, 0.0)
    ends = np.where(is_start, good + pull, good - pull)
    return ends


def _extended(ctrl: np.ndarray, surface: SurfaceQuery, column: ColumnTest, probe: ProbeSpec,
              params: PassParams, axes: np.ndarray | None) -> list[PassCurve]:
    """The pass curves with their end continuations (:class:`PassCurve`).

    Without ``axes`` (rows v1, v2, v3) or with ``extend_mm`` given: straight, that
    long (None: max(b, w/2)). Else each continuation runs until its rays leave the
    segment (at least that long), so the trimming sees all of it and nothing beyond.

    The two edge passes (pass 1 and pass N, N > 1) may also *bend in* at their ends,
    towards the other passes: where the outline rounds off ahead (a rounded corner),
    a straight edge pass loses the water column early, leaving the corner's edge
    band uncovered, while one that turns with the outline gets on. A bend leaves the
    curve up to w before its end (departures d/2 apart), along an arc of radius R =
    ``min_turn_radius_mm`` (None: w, so the inner end of the footprint still moves
    forward at half the pass speed and a step of d = b turns by at most b/w rad),
    until the pass heads ``max_angle_deg`` from +v1, then straight. Each candidate is
    followed every d/4 while the column holds; the bend is taken if its last holding
    position lies more than d/4 farther along the scan direction (±v1) than going
    straight, and of the bends within d/4 of the farthest, the one leaving latest.
    At a square end nothing changes.
    """
    base = params.extend_mm if params.extend_mm is not None else max(probe.breadth, 0.5 * probe.scan_width)
    if axes is None or params.extend_mm is not None:
        return [PassCurve(c, base, axes=axes, max_angle_deg=params.max_angle_deg) for c in ctrl]
    axes = np.asarray(axes, dtype=float)
    curves = [PassCurve(c, base, axes=axes, max_angle_deg=params.max_angle_deg) for c in ctrl]
    h = 0.25 * params.spacing_mm                  # sampling along the continuations
    dstep = 0.5 * params.spacing_mm               # spacing of the departures
    xy = surface.vertices @ axes[:2].T
    diam = float(np.linalg.norm(xy.max(axis=0) - xy.min(axis=0)))
    R = params.min_turn_radius_mm if params.min_turn_radius_mm is not None else probe.scan_width
    k = 1.0 / R if params.bend_ends and R > 0 and math.isfinite(R) else 0.0
    back = int(math.ceil(probe.scan_width / dstep)) if k > 0 else 0     # departures up to w before
    s_all = h * np.arange(1, int(math.ceil(diam / h)) + 2)
    ns = len(s_all)
    reach = int(math.ceil((back * dstep + probe.scan_width) / h)) + 2   # positions tested per bend

    def inward(i: int, end: int) -> float:
        """The turn towards the other passes at this end (0: none): pass 1 lies on
        the −v2 side, so it turns towards +v2 — heading up at its end, down at its
        start (where it runs backwards); pass N the other way."""
        if len(curves) < 2 or k == 0.0 or i not in (0, len(curves) - 1):
            return 0.0
        up = 1.0 if i == 0 else -1.0
        return up * k * (1.0 if end == 1 else -1.0)

    cands: dict[tuple[int, int], list[tuple[int, float]]] = {}
    keys, pts, tans = [], [], []
    for i, c in enumerate(curves):
        for end in (0, 1):
            kap = inward(i, end)
            opts = [(0, 0.0)] + ([(m, kap) for m in range(back + 1)] if kap else [])
            opts = [(m, kp) for m, kp in opts if m * dstep <= c.length]
            cands[(i, end)] = opts
            for m, kp in opts:
                dep = (m * dstep) if end == 0 else (c.length - m * dstep)
                pp, tt = c.continuation(end, s_all, kp, dep)
                keys.append((i, end, m, kp))
                pts.append(pp)
                tans.append(tt)
    P = np.concatenate(pts)
    Tn = np.concatenate(tans)
    nk = len(keys)
    hit = surface.cast_down(P)[2].reshape(nk, ns)
    lead = np.argmin(np.concatenate([hit, np.zeros((nk, 1), bool)], axis=1), axis=1)   # first miss
    # the column is tested only where there is a choice, and as far as a bend reaches
    choice = np.array([len(cands[(i, end)]) > 1 for (i, end, _, _) in keys])
    limit = np.where(choice, np.minimum(lead, reach), 0)
    take = (np.arange(ns)[None, :] < limit[:, None]).reshape(-1)
    flat = np.flatnonzero(take)
    ok = np.zeros(nk * ns, dtype=bool)
    if len(flat):
        hp, nrm, h2 = surface.project(P[flat])
        sel = flat[h2]
        if len(sel):
            ok[sel] = column.holds(hp[h2], frames_from_x_z(Tn[sel], nrm[h2]))
    valid = np.argmin(np.concatenate([ok.reshape(nk, ns), np.zeros((nk, 1), bool)], axis=1), axis=1)
    row = {key: r for r, key in enumerate(keys)}
    return [_with_chosen_ends(i, c, cands, row, P, lead, valid, s_all, base, dstep, h, axes)
            for i, c in enumerate(curves)]


def _with_chosen_ends(i: int, c: PassCurve, cands, row, P: np.ndarray, lead: np.ndarray, valid: np.ndarray,
                      s_all: np.ndarray, base: float, dstep: float, h: float, axes: np.ndarray) -> PassCurve:
    """Curve ``i`` with, at each end, the continuation that gets farthest along ±v1
    while the column holds (see :func:`_extended`)."""
    ns = len(s_all)
    turn, ext, cuts = [0.0, 0.0], [base, base], [0.0, c.length]
    for end in (0, 1):
        sgn = -1.0 if end == 0 else 1.0
        tip = c.p0 if end == 0 else c.p1
        if len(cands[(i, end)]) == 1:
            ext[end] = max(base, float(s_all[min(int(lead[row[(i, end, 0, 0.0)]]), ns - 1)]))
            continue
        gain = []
        for m, kp in cands[(i, end)]:
            r = row[(i, end, m, kp)]
            n = int(valid[r])
            dep = (m * dstep) if end == 0 else (c.length - m * dstep)
            far = P[r * ns + n - 1] if n else c.heading(dep)[0]
            gain.append(float(sgn * ((far - tip) @ axes[0])))
        best = 0
        if max(gain) > gain[0] + h:
            best = next(j for j in range(1, len(gain)) if gain[j] >= max(gain) - h)
        m, kp = cands[(i, end)][best]
        turn[end] = kp
        ext[end] = max(base, float(s_all[min(int(lead[row[(i, end, m, kp)]]), ns - 1)]))
        cuts[end] = (m * dstep) if end == 0 else (c.length - m * dstep)
    return c.with_ends((turn[0], turn[1]), ext[0], ext[1], (cuts[0], cuts[1]))


def _surface_samples(curve: PassCurve, a: float, b: float, d: float, surface: SurfaceQuery,
                     step_mm: float = 0.5) -> tuple[np.ndarray, np.ndarray] | None:
    """On-surface points and normals of the pass over σ ∈ [a, b], d apart in arc
    length *along the surface* (the pass curve is a fit near the surface and its
    points are dropped onto it along −v3, which stretches or shrinks its steps where
    the surface is steep or curved). The on-surface curve is traced every
    ``step_mm``; its length is sampled as :meth:`PassCurve.sample` does (the last step
    shorter, no slivers) and taken back to σ. None if fewer than two points hit."""
    h = min(float(step_mm), 0.125 * d)
    grid = np.linspace(a, b, max(2, int(math.ceil((b - a) / h)) + 1))
    pts, _ = curve.at(grid)
    q, _, hit = surface.cast_down(pts)
    grid, q = grid[hit], q[hit]
    if len(grid) < 2:
        return None
    ell = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    keep = np.concatenate([[True], np.diff(ell) > 1e-12])
    grid, ell = grid[keep], ell[keep]
    if len(grid) < 2:
        return None
    sigma = np.interp(curve.sample(0.0, float(ell[-1]), d), ell, grid)
    hp, nrm, hit = surface.project(curve.at(sigma)[0])
    if not hit.all():
        # a sample in a crack of the mesh: take the nearest traced position that hits
        j = np.clip(np.searchsorted(grid, sigma[~hit]), 0, len(grid) - 1)
        sigma[~hit] = grid[j]
        hp, nrm, hit = surface.project(curve.at(sigma)[0])
        hp, nrm = hp[hit], nrm[hit]
    if len(hp) < 2:
        return None
    return hp, nrm


def _final_pass(curve: PassCurve, a: float, b: float, d: float, surface: SurfaceQuery,
                column: ColumnTest, params: PassParams, stats: PieceStats) -> Pass | None:
    """Resample [a, b] at d *on the surface*, poses from the neighbours; if an end pose
    does not hold the water column (its x now comes from the neighbours), pull that
    end in."""
    for attempt in range(8):  # an end that keeps failing is pulled in up to ~50 mm
        got = _surface_samples(curve, a, b, d, surface)
        if got is None:
            return None
        hp, nrm = got
        rot = pose_frames(hp, nrm)
        ends = np.array([0, len(hp) - 1])
        ok = column.holds(hp[ends], rot[ends])
        if ok.all():
            return Pass(hp, matrix_to_quat(rot), np.ones(len(hp), dtype=bool))
        stats.end_shrinks += 1
        step = params.end_margin_mm * (2 ** attempt) + 0.05
        if not ok[0]:
            a += step
        if not ok[1]:
            b -= step
        if b - a < params.min_pass_mm:
            return None
    return None
