"""Modified potential field refinement of the pass points (paper Sec. IV, eq. 6).

Units and frames: mm, robot base frame; poses as in ``shared/coverage-model.md``
(origin on the surface, x along the travel, z the surface normal towards the probe).

Unscanned (red) vertices of the :class:`~.scan_map.ScanMap` attract the pass points.
For a point p and the red vertices v_i in its neighbourhood N_r,

    δ = Σ ω_i (v_i − p),   ω_i = exp(−|v_i − p| / σ),   σ = 20 mm      (eq. 6)

The neighbourhood is the reach of a footprint that may still move: radius
sqrt((b/2)² + (w/2)²) + the move limit, unless given. A point moves along δ (its
component in the tangent plane, so it slides over the surface) by at most ``step_mm``
per iteration and at most ``max_move_mm`` (3 mm) in total from where the planner put
it; it is then dropped onto the surface along −v3 (:class:`~.poses.SurfaceQuery`), its
z becomes the surface normal there and its x the travel direction from its
neighbours (the planner's pose rule). Edge passes — the two outermost passes of a
segment, which follow the fitted edges — are held (``edge_max_move_mm`` = 0). Points
without red vertices within reach do not move.

Each iteration is checked pass by pass on the scan map: a pass's moves are kept only
if they cover more red area than they uncover, and the iteration only if the red
area shrinks; a pass whose moves do not pay is not moved again. Only points whose
footprint could reach a red vertex within their remaining move budget take part. It
stops when no red vertex is left, nothing improves, no point can move further, or
after ``max_iterations``. Only the moved points (and their
neighbours, whose travel direction changes) are recomputed in the scan map.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..surface.poses import SurfaceQuery, travel_directions
from ..errors import NdiError
from ..geometry import frames_from_x_z, matrix_to_quat, normalize, quat_to_matrix
from ..types import Pass
from .scan_map import ScanMap, flatten_rows


@dataclass(frozen=True)
class FieldParams:
    """sigma_mm: decay of the attraction (eq. 6); max_move_mm: total displacement limit
    per point; step_mm: displacement per iteration; radius_mm: neighbourhood N (None:
    footprint half-diagonal + max_move_mm); edge_max_move_mm: limit for the edge
    passes (held to their edge fit); max_iterations; min_gain_mm2: red area an
    iteration (or a pass's move) must cover to count as an improvement."""

    sigma_mm: float = 20.0
    max_move_mm: float = 3.0
    step_mm: float = 1.0
    radius_mm: float | None = None
    edge_max_move_mm: float = 0.0
    max_iterations: int = 12
    min_gain_mm2: float = 0.01

    def check(self) -> None:
        for name in ("sigma_mm", "step_mm"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise NdiError(f"potential field parameter {name} must be positive, got {v}", "use the default")
        for name in ("max_move_mm", "edge_max_move_mm", "min_gain_mm2"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise NdiError(f"potential field parameter {name} must be zero or positive, got {v}",
                               "use the default")
        if self.radius_mm is not None and not self.radius_mm > 0:
            raise NdiError(f"potential field radius must be positive, got {self.radius_mm}", "use None (default)")
        if self.max_iterations < 0:
            raise NdiError("max_iterations must be zero or positive", "use the default (12)")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class FieldReport:
    """What the potential field did (JSON-ready via :meth:`to_dict`)."""

    iterations: int = 0
    red_area_mm2: list[float] | None = None
    moved_points: int = 0
    moved_passes: int = 0
    max_displacement_mm: float = 0.0
    stop: str = ""
    points_recomputed: int = 0

    def to_dict(self) -> dict:
        return {"iterations": self.iterations, "red_area_mm2": [round(a, 3) for a in (self.red_area_mm2 or [])],
                "moved_points": self.moved_points, "moved_passes": self.moved_passes,
                "max_displacement_mm": round(self.max_displacement_mm, 6), "stop": self.stop,
                "points_recomputed": self.points_recomputed}


def correction_vectors(points: np.ndarray, red_points: np.ndarray, sigma: float, radius: float,
                       tree: cKDTree | None = None) -> np.ndarray:
    """Eq. 6: δ (P, 3) for each point from the red vertices within ``radius``."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    delta = np.zeros_like(points)
    if len(points) == 0 or len(red_points) == 0:
        return delta
    tree = tree if tree is not None else cKDTree(red_points)
    own, mem = flatten_rows(tree.query_ball_point(points, radius, workers=-1, return_sorted=True))
    if len(mem) == 0:
        return delta
    diff = red_points[mem] - points[own]
    w = np.exp(-np.linalg.norm(diff, axis=1) / sigma)
    for k in range(3):
        delta[:, k] = np.bincount(own, weights=w * diff[:, k], minlength=len(points))
    return delta


def repose(p: Pass, new_points: np.ndarray, new_z: np.ndarray, moved: np.ndarray) -> Pass:
    """The pass with ``moved`` points at ``new_points`` (on the surface) with normals
    ``new_z``; the poses of the moved points and their neighbours get x from the
    neighbours (central differences) and keep their z; the others are unchanged."""
    pts = p.points.copy()
    pts[moved] = new_points[moved]
    R = quat_to_matrix(p.quats)
    z = R[:, :, 2].copy()
    z[moved] = normalize(new_z[moved])
    touched = moved.copy()
    touched[1:] |= moved[:-1]
    touched[:-1] |= moved[1:]
    quats = p.quats.copy()
    if touched.any():
        x = travel_directions(pts)
        quats[touched] = matrix_to_quat(frames_from_x_z(x[touched], z[touched]))
    return p.like(pts, quats, p.scan.copy())


def _can_reach(p: Pass, tree: cKDTree, red_pts: np.ndarray, scan_map: ScanMap, grow: np.ndarray) -> np.ndarray:
    """(N,) bool: a red vertex lies in the point's footprint box grown by ``grow`` (N,)
    mm along and across (the box it could reach by moving that far)."""
    from dataclasses import replace

    from .scan_map import footprint_members, half_lengths

    if len(red_pts) == 0:
        return np.zeros(len(p), dtype=bool)
    g = float(grow.max()) if len(grow) else 0.0
    probe = scan_map.probe
    wide = replace(probe, scan_width=probe.scan_width + 2.0 * g)
    back, ahead = half_lengths(p.points, probe.breadth)
    nrm = np.tile(np.array([0.0, 0.0, 1.0]), (len(red_pts), 1))
    c = replace(scan_map.constants, inspect_angle_deg=90.0, box_half_height_mm=scan_map.constants.box_half_height_mm + g)
    own, _ = footprint_members(tree, red_pts, nrm, p.points, p.rotations(), wide, back + grow, ahead + grow, c)
    out = np.zeros(len(p), dtype=bool)
    out[own] = True
    return out


def point_gains(scan_map: ScanMap, k: int, prop) -> np.ndarray:
    """(N,) red area (mm²) each point of a proposed pass would cover minus the area
    only it covered before and no longer would — its own contribution, the rest of the
    map fixed."""
    old = scan_map.marks[k]
    new = prop.marks
    counts = scan_map.counts
    areas = scan_map.areas
    n = len(old)
    act = ScanMap.active_points(prop.new_pass.scan)
    lens = np.array([len(m) for m in old], dtype=np.int64)
    mult = np.bincount(np.concatenate(old), minlength=len(counts)) if lens.sum() else np.zeros(len(counts), np.int64)
    if n == 0:
        return np.zeros(0)
    # the changed active points, all at once: (point, vertex) pairs of old and new marks
    sel = np.array([bool(act[i]) and not (len(new[i]) == len(old[i]) and np.array_equal(new[i], old[i]))
                    for i in range(n)], dtype=bool)
    out = np.zeros(n)
    idx = np.flatnonzero(sel)
    if len(idx) == 0:
        return out
    V = np.int64(len(counts))
    o_own, o_mem = flatten_rows([old[i] for i in idx])
    n_own, n_mem = flatten_rows([new[i] for i in idx])
    m = len(idx)
    gained = np.bincount(n_own, weights=np.where(counts[n_mem] == 0, areas[n_mem], 0.0), minlength=m)
    # marks are sorted ids per point, so both key arrays are sorted: a binary search
    o_key, n_key = o_own * V + o_mem, n_own * V + n_mem
    if len(n_key) == 0:
        gone = np.ones(len(o_key), dtype=bool)
    elif np.all(n_key[1:] > n_key[:-1]):
        gone = n_key[np.minimum(np.searchsorted(n_key, o_key), len(n_key) - 1)] != o_key
    else:                                   # not sorted (never from ScanMap): the general test
        gone = ~np.isin(o_key, n_key)
    only = gone & (counts[o_mem] == 1) & (mult[o_mem] == 1)
    lost = np.bincount(o_own, weights=np.where(only, areas[o_mem], 0.0), minlength=m)
    out[idx] = gained - lost
    return out


def _propose(scan_map: ScanMap, surface: SurfaceQuery, k: int, p: Pass, start_k: np.ndarray, cap: float,
             tree: cKDTree, red_pts: np.ndarray, radius: float, prm: FieldParams):
    """One iteration's move of pass ``k``: (whether any of its points could move, the
    scan map's proposal or None, whether the pass is to be frozen — its moves do not pay)."""
    z = quat_to_matrix(p.quats)[:, :, 2]
    used = np.linalg.norm(p.points - start_k, axis=1)
    # only points whose footprint, moved by what is left of their budget, can
    # reach a red vertex (its box grown by that much) take part
    grow = np.maximum(cap - used, 0.0)
    reach = _can_reach(p, tree, red_pts, scan_map, grow)
    delta = np.zeros_like(p.points)
    if reach.any():
        delta[reach] = correction_vectors(p.points[reach], red_pts, prm.sigma_mm, radius, tree)
    delta -= np.sum(delta * z, axis=1, keepdims=True) * z        # slide over the surface
    norm = np.linalg.norm(delta, axis=1)
    can = p.scan & reach & (norm > 1e-12) & (used < cap - 1e-9)
    if not can.any():
        return False, None, False
    step = np.minimum(prm.step_mm, cap)
    target = p.points + step * delta / np.maximum(norm, 1e-300)[:, None]
    off = target - start_k
    d = np.linalg.norm(off, axis=1)
    over = d > cap
    target[over] = start_k[over] + off[over] * (cap / d[over])[:, None]
    hp, nrm, hit = surface.project(target[can])
    new_pts = p.points.copy()
    new_z = z.copy()
    ok = np.zeros(len(p), dtype=bool)
    ci = np.flatnonzero(can)
    good = hit & (np.linalg.norm(np.where(hit[:, None], hp, 0.0) - start_k[ci], axis=1) <= cap + 1e-9)
    # a drop onto a sloped surface can lengthen the move: pull back once and retry
    retry = hit & ~good
    if retry.any():
        off2 = hp[retry] - start_k[ci[retry]]
        back = start_k[ci[retry]] + off2 * (cap / np.linalg.norm(off2, axis=1))[:, None] * (1 - 1e-9)
        hp2, nrm2, hit2 = surface.project(back)
        fine = hit2 & (np.linalg.norm(np.where(hit2[:, None], hp2, 0.0) - start_k[ci[retry]], axis=1)
                       <= cap + 1e-9)
        r_idx = np.flatnonzero(retry)
        hp[r_idx[fine]] = hp2[fine]
        nrm[r_idx[fine]] = nrm2[fine]
        good[r_idx[fine]] = True
    ok[ci[good]] = True
    new_pts[ci[good]] = hp[good]
    new_z[ci[good]] = nrm[good]
    if not ok.any():
        return True, None, False
    prop = scan_map.propose(k, repose(p, new_pts, new_z, ok))
    # keep only the moves that pay for themselves (a point pulled over an edge
    # loses its water column; its neighbours' moves may still be good)
    bad = ok & (point_gains(scan_map, k, prop) <= 0)
    if bad.any():
        ok &= ~bad
        if not ok.any():
            return True, None, False
        prop = scan_map.propose(k, repose(p, new_pts, new_z, ok), base=prop)
    if scan_map.gain(prop) > prm.min_gain_mm2:
        return True, prop, False
    return True, None, True


def apply_potential_field(scan_map: ScanMap, surface: SurfaceQuery, held: list[bool],
                          params: FieldParams | None = None) -> tuple[list[Pass], FieldReport]:
    """Run the potential field on the passes held by ``scan_map`` (updated in place);
    ``held[k]``: pass k is an edge pass. Returns the refined passes and a report."""
    prm = params or FieldParams()
    prm.check()
    probe = scan_map.probe
    radius = prm.radius_mm if prm.radius_mm is not None else (
        math.hypot(0.5 * probe.breadth, 0.5 * probe.scan_width) + prm.max_move_mm)
    start = [p.points.copy() for p in scan_map.passes]
    caps = np.array([prm.edge_max_move_mm if h else prm.max_move_mm for h in held], dtype=float)
    rep = FieldReport(red_area_mm2=[scan_map.red_area()])
    before_eval = scan_map.points_evaluated
    V = scan_map.vertices
    frozen: set[int] = set()
    for it in range(prm.max_iterations):
        red_before = scan_map.red_area()
        if red_before <= 0:
            rep.stop = "no red vertices"
            break
        red_ids = np.flatnonzero(scan_map.red)
        red_pts = V[red_ids]
        tree = cKDTree(red_pts)
        proposals = []
        movable = False
        for k, p in enumerate(scan_map.passes):
            cap = caps[k]
            if cap <= 0 or len(p) == 0 or k in frozen:
                continue
            could, prop, freeze = _propose(scan_map, surface, k, p, start[k], cap, tree, red_pts, radius, prm)
            movable |= could
            if prop is not None:
                proposals.append((k, prop, p))
            elif freeze:
                frozen.add(k)          # its moves do not pay; the others' rarely change that
        if not proposals:
            rep.stop = "no improvement" if movable else "no point can move (limits reached or nothing in reach)"
            break
        for _, prop, _ in proposals:
            scan_map.commit(prop)
        red_after = scan_map.red_area()
        if red_after > red_before - prm.min_gain_mm2:
            for k, _, old in reversed(proposals):
                scan_map.update_pass(k, old)
            rep.stop = "no improvement"
            break
        rep.iterations = it + 1
        rep.red_area_mm2.append(red_after)
    else:
        rep.stop = "iteration limit" if prm.max_iterations else "disabled"
    if not rep.stop:
        rep.stop = "no improvement"
    passes = [p.copy() for p in scan_map.passes]
    disp = [np.linalg.norm(p.points - s, axis=1) for p, s in zip(passes, start)]
    rep.moved_points = int(sum(int((d > 0).sum()) for d in disp))
    rep.moved_passes = int(sum(bool((d > 0).any()) for d in disp))
    rep.max_displacement_mm = float(max((float(d.max()) for d in disp if len(d)), default=0.0))
    rep.points_recomputed = int(scan_map.points_evaluated - before_eval)
    return passes, rep


def verify_with_judge(model, before: list[Pass], after: list[Pass], probe, constants=None,
                      min_gain_mm2: float = 0.0):
    """Keep a pass's potential-field moves only if the coverage judge agrees that they
    pay: passes that moved are swapped in one by one (in index order) and kept if the
    judge's inspected area of the segment grows by more than ``min_gain_mm2``.
    Returns (passes, their :class:`~.pass_atlas.PassAtlas`, indices of reverted passes)."""
    from .pass_atlas import PassAtlas

    atl_before = [PassAtlas(model, p, probe, constants) for p in before]
    T = model.n_triangles
    count = np.zeros(T, dtype=np.int32)
    ids = [a.inspected_ids(p.scan) for a, p in zip(atl_before, before)]
    for i in ids:
        count[i] += 1
    area = model.areas
    out, atl, reverted = list(before), list(atl_before), []
    for k, (b, a) in enumerate(zip(before, after)):
        if np.array_equal(a.points, b.points) and np.array_equal(a.quats, b.quats):
            continue
        na = PassAtlas(model, a, probe, constants)
        new_ids = na.inspected_ids(a.scan)
        trial = count.copy()
        trial[ids[k]] -= 1
        trial[new_ids] += 1
        gain = float(area[trial > 0].sum() - area[count > 0].sum())
        if gain > min_gain_mm2:
            count, ids[k], out[k], atl[k] = trial, new_ids, a, na
        else:
            reverted.append(k)
    return out, atl, reverted
