"""Candidate supplementary passes for an uncovered patch (beyond the paper): strokes
along the nearest pass and along the nearest edge (the patch's own axes where the
segment has neither) at several lateral offsets and along-positions — straight, or
following the patch's spine in the direction nearest its length — each screened on the
surface for the water column and for the red area it would cover.
Units mm, robot base frame."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..coverage import ModelConstants, column_holds
from ..surface.poses import travel_directions
from ..geometry import frames_from_x_z, matrix_to_quat, normalize, true_runs
from .patches import FillContext, Patch
from .scan_map import footprint_members, half_lengths


#: a patch axis within this of a pass or edge direction is taken as that direction, degrees
ALIGNED_DEG = 20.0
#: the score of a candidate across the pattern (along a patch axis, not a pass or an
#: edge) is multiplied by this: it is taken only where it covers clearly more per mm
OFF_PATTERN_SCORE = 0.75
#: candidate families that run along the pattern
ALONG_PATTERN = ("pass", "edge", "around")


@dataclass
class _Candidate:
    points: np.ndarray
    quats: np.ndarray
    rot: np.ndarray
    family: str


def candidates(ctx: FillContext, patch: Patch, spacing: float, offsets: int) -> list[_Candidate]:
    """Short passes that could inspect ``patch`` (module docstring, step 2)."""
    m = ctx.model
    w, b = ctx.probe.scan_width, ctx.probe.breadth
    cen = m.centroids[patch.tris]
    lines: list[tuple[str, np.ndarray]] = []
    dirs = ctx.directions(patch.centroid, patch.normal)
    for fam, u in (("long", patch.e1), ("short", patch.e2)):   # the patch's own axes, off the pattern
        if all(abs(float(u @ v)) < math.cos(math.radians(ALIGNED_DEG)) for _, v in dirs):
            dirs.append((fam, u))
    along = max(range(len(dirs)), key=lambda i: abs(float(dirs[i][1] @ patch.e1)))   # nearest the patch's length
    for i, (fam, u) in enumerate(dirs):
        v = normalize(np.cross(patch.normal, u))
        su = (cen - patch.centroid) @ u
        sv = (cen - patch.centroid) @ v
        lo_u, hi_u = float(su.min()), float(su.max())
        s = along_positions(lo_u, hi_u, b, spacing)
        ns = len(s)
        spines = [("straight", np.zeros(ns))]
        if i == along and hi_u - lo_u > 2.0 * b:
            # the patch's spine: area-weighted mean of sv per station, smoothed
            area = m.areas[patch.tris]
            edges = np.linspace(lo_u, hi_u, max(3, int(math.ceil((hi_u - lo_u) / spacing)) + 1))
            k = np.clip(np.searchsorted(edges, su, side="right") - 1, 0, len(edges) - 2)
            wsum = np.bincount(k, weights=area, minlength=len(edges) - 1)
            vsum = np.bincount(k, weights=area * sv, minlength=len(edges) - 1)
            mids = 0.5 * (edges[:-1] + edges[1:])
            okb = wsum > 0
            if okb.sum() >= 2:
                sp = np.interp(mids, mids[okb], vsum[okb] / wsum[okb])
                if len(sp) >= 3:
                    sp = np.convolve(np.pad(sp, 1, mode="edge"), np.ones(3) / 3.0, mode="valid")
                spine = np.interp(s, mids, sp)
                if float(np.ptp(spine)) > 0.5:
                    spines.append(("spine", spine))
        for shape, spine in spines:
            resid = sv - np.interp(su, s, spine)
            for o in lateral_offsets(float(resid.min()), float(resid.max()), w, offsets):
                base = patch.centroid + s[:, None] * u + (spine + o)[:, None] * v
                lines.append((f"{fam}-{shape}", base))
    lines += _around_lines(ctx, patch, cen)
    if not lines:
        return []
    # one batched projection for every candidate line
    sizes = [len(b_) for _, b_ in lines]
    hp, nrm, hit = ctx.query.project(np.concatenate([b_ for _, b_ in lines]))
    out: list[_Candidate] = []
    for (fam, _), lo, hi in zip(lines, np.cumsum([0] + sizes[:-1]), np.cumsum(sizes)):
        h = hit[lo:hi]
        if h.sum() < 2:
            continue
        pts, nn = hp[lo:hi][h], nrm[lo:hi][h]
        rot = frames_from_x_z(travel_directions(pts), nn)
        out.append(_Candidate(pts, matrix_to_quat(rot), rot, fam))
    return out


def _around_lines(ctx: FillContext, patch: Patch, cen: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Candidate lines along the loops kept clear of an obstacle (``ctx.around``): the
    longest stretch of each loop whose footprint reaches the patch, at the patch's
    height — a pass that hugs a locating post or a clamp at the probe's clearance."""
    out: list[tuple[str, np.ndarray]] = []
    if not ctx.around:
        return out
    tree = cKDTree(cen)
    reach = 0.5 * ctx.probe.scan_width + ctx.probe.breadth
    for origin, e1, e2, e3, loop in ctx.around:
        h = float((patch.centroid - origin) @ e3)
        base = origin + loop[:, :1] * e1 + loop[:, 1:2] * e2 + h * e3
        near = tree.query(base, distance_upper_bound=reach)[0] <= reach
        if near.sum() < 2:
            continue
        if near.all():
            out.append(("around", base))
            continue
        k = int(np.flatnonzero(~near)[0])          # start the cyclic loop where it is away from the patch
        near, base = np.roll(near, -k), np.roll(base, -k, axis=0)
        a, b = max(true_runs(near, 2), key=lambda r: r[1] - r[0])
        out.append(("around", base[a:b]))
    return out


#: how far short of the patch's far side (mm) the footprint's side is placed: near an
#: edge the footprint must stay a little inside the part to keep 95 % on it
_SHORT_OF_SIDE = (0.0, 0.3, 0.6, 1.0, 1.5, 2.5, 4.0)


def along_positions(lo_u: float, hi_u: float, b: float, spacing: float, reach: float = 4.0) -> np.ndarray:
    """Positions (mm) along a candidate for a patch spanning [lo_u, hi_u] along it:
    from where the footprint's back reaches the patch's start to where its front
    reaches the patch's end, ``reach`` mm further on both sides (trimmed later where
    the water column fails), every ``spacing`` mm, with extra positions stepped in
    from both ends by ``_SHORT_OF_SIDE`` so that the trimmed ends sit close to an edge."""
    mid = 0.5 * (lo_u + hi_u)
    s0 = min(lo_u + 0.5 * b, mid - 0.5) - reach
    s1 = max(hi_u - 0.5 * b, mid + 0.5) + reach
    n = max(2, int(math.ceil((s1 - s0) / spacing)) + 1)
    steps = np.asarray(_SHORT_OF_SIDE)
    s = np.concatenate([np.linspace(s0, s1, n), s0 + steps, s1 - steps])
    return np.unique(np.round(s, 6))


def lateral_offsets(lo_v: float, hi_v: float, w: float, count: int) -> np.ndarray:
    """Lateral positions (mm, across the candidate) of the footprint centre for a patch
    spanning [lo_v, hi_v] across: the footprint's side at the patch's far side on one
    side or the other, then stepped back by ``_SHORT_OF_SIDE``, plus positions in
    between, at least ``count`` − 2 and at most w/2 apart."""
    a, b = hi_v - 0.5 * w, lo_v + 0.5 * w        # footprint [hi−w, hi] and [lo, lo+w]
    steps = np.asarray(_SHORT_OF_SIDE)
    # at least every w/2 in between: across a long patch, each position is a stamp
    n_mid = max(count, int(math.ceil(abs(b - a) / (0.5 * w))) + 1, 3)
    mid = np.linspace(min(a, b), max(a, b), n_mid)[1:-1]
    raw = np.concatenate([a - steps, b + steps, mid])
    raw = np.round(raw, 6)
    return np.unique(raw)


@dataclass
class _Screen:
    """Per candidate: best run of holding points (start, stop), its red area (mm²),
    length (mm) and score (red area per mm of scan plus the per-pass cost)."""

    run: tuple[int, int] | None
    gain: float
    length: float = 0.0
    score: float = 0.0


def screen_candidates(ctx: FillContext, cands: list[_Candidate], red_tree: cKDTree, red_ids: np.ndarray,
            pass_cost_mm: float = 20.0) -> tuple[list[_Screen], dict]:
    """Water-column test and red area in the footprint boxes of every candidate point."""
    m = ctx.model
    probe, c = ctx.probe, ctx.constants
    if not cands:
        return [], {}
    pts = np.concatenate([cd.points for cd in cands])
    rot = np.concatenate([cd.rot for cd in cands])
    hold = column_holds(m, pts, rot, probe, c)
    backs, aheads = zip(*(half_lengths(cd.points, probe.breadth) for cd in cands))
    back, ahead = np.concatenate(backs), np.concatenate(aheads)
    reach_c = ModelConstants(**{**asdict(c), "inspect_angle_deg": 90.0})
    own, mem = footprint_members(red_tree, m.centroids[red_ids], ctx.normals[red_ids], pts, rot, probe,
                                 back, ahead, reach_c)
    reach = np.zeros(len(pts), dtype=bool)
    reach[own] = True
    cosang = np.einsum("ij,ij->i", ctx.normals[red_ids][mem], rot[own][:, :, 2])
    if c.two_sided:
        cosang = np.abs(cosang)
    in_angle = cosang >= math.cos(math.radians(c.inspect_angle_deg)) - 1e-12
    own, mem = own[in_angle], mem[in_angle]
    angle_ok = np.zeros(len(pts), dtype=bool)
    angle_ok[own] = True
    info = {
        "reach": int(reach.sum()),
        "reach_hold": int((reach & hold.holds).sum()),
        "reach_hold_angle": int((angle_ok & hold.holds).sum()),
        "max_fraction": float(hold.fraction[reach].max()) if reach.any() else 0.0,
        "fraction_ok_axis_bad": int((reach & (hold.fraction >= c.hold_fraction - 1e-9) &
                                     (hold.axis_angle_deg > c.hold_angle_deg)).sum()),
    }
    keep = hold.holds[own]
    own, mem = own[keep], mem[keep]
    area = m.areas[red_ids]
    out = []
    starts = np.concatenate([[0], np.cumsum([len(cd.points) for cd in cands])])
    for i, cd in enumerate(cands):
        lo, hi = starts[i], starts[i + 1]
        h = hold.holds[lo:hi]
        sel = (own >= lo) & (own < hi)
        o_i, m_i = own[sel] - lo, mem[sel]
        best = _Screen(None, 0.0)
        seg_len = np.linalg.norm(np.diff(cd.points, axis=0), axis=1)
        for a, z in ((a, b - 1) for a, b in true_runs(h)):   # inclusive
            if z - a < 1:              # a single point inspects nothing
                continue
            in_run = (o_i >= a) & (o_i <= z)
            if not in_run.any():
                continue
            tri = np.unique(m_i[in_run])
            g = float(area[tri].sum())
            used = o_i[in_run]
            ra, rz = int(used.min()), int(used.max())
            if rz == ra:               # keep a move: add a holding neighbour
                if ra + 1 <= z:
                    rz = ra + 1
                else:
                    ra = ra - 1
            length = float(seg_len[ra:rz].sum())
            score = g / (length + pass_cost_mm)
            if score > best.score:
                best = _Screen((ra, rz), g, length, score)
        out.append(best)
    return out, info
