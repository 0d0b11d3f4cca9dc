"""Pass construction between the primary edges (paper Sec. III-E, Algorithm 1).

Units and frames: mm, robot base frame; the probe is w (scan width) × b (breadth);
v1, v2, v3 the segment's scan axes (v3 towards the probe). Edge stations sit at
equal fractions of the edges' arc lengths; pass curves are Bézier curves over
τ ∈ [0, 1]; sampling uses the arc length σ along a pass.

Every pass runs *forward* along +v1 (before the boustrophedon order reverses every
other one): no move of a pass goes back over it, its heading turns gently, its pose x
follows the travel. That holds by construction, at three places:

- every fitted curve — the edge fits (:mod:`.edgefit`) and the shifted-edge and pass
  fits here — is constrained to advance along +v1 (:mod:`.bezier`, ``forward``): a
  least-squares Bézier fit is otherwise free to slide along itself, overshoot its end
  point and run back over it (at an edge's end, where its data hook round a corner,
  or wherever data are weighted out), and a pass sampled by arc length along such a
  curve turns round at its end;
- a pass is fitted to, and covers, only the stations that can guide it (see 1.): it
  is never an extrapolation;
- beyond its stations a pass continues along its end tangent, or, for the two edge
  passes at a rounded corner, bends in along an arc no tighter than R (default w);
  points are spaced d apart *on the surface*.

1. **Shift** (line 1): the two edge curves are moved inwards by w/2 *over the
   surface*, perpendicular to the edge within the surface: from each edge station
   the walk goes along n × t (n the surface normal, t the edge tangent) and follows
   the surface (ray casts along −v3) until it has covered w/2 of surface length, so
   a curved part is not under-shifted. Where the part is narrower than w along the
   walk, the shift stops at half that local width, so the two shifted curves meet and
   do not cross (where E1 and E2 meet at a point, both shift w/2 into the part).
   A station *guides* a pass only where the edge runs along v1 (its tangent within
   ``max_angle_deg`` of +v1), where the shifted edge turns no faster than 1/R (an
   inward offset by w/2 of a corner rounded to r has the radius r − w/2), outside
   the stretch next to a corner (``ranges``) and where the walk stayed on the
   surface. The shifted edge's guiding stretch is fitted with a Bézier curve of the
   edge order (C1, CN; chord-length parameters, free ends).
2. **Interpolate** (lines 2–4): pass i of N takes λ = (i − 1)/(N − 1) and the
   control points (1 − λ) C1 + λ CN. On a curved part equal steps of λ are not equal
   steps over the surface, so by default (``surface_spacing``) λ is corrected per
   station: the pass sits at the fraction λ of the *surface* distance between C1(τ)
   and CN(τ) (measured on the surface curve between them), and the pass's control
   points are fitted through those points. On a flat part the two are identical.
   N = 1 gives the middle pass.
3. **Ends**: a footprint centred on a pass end hangs off the part and loses the water
   column. Each pass continues beyond its curve (:class:`PassCurve`,
   :func:`_extended`) until its rays leave the segment, every position is tested with
   the coverage model's water-column test (the footprint, ≥ 95 % on the surface
   within ±4 mm), and the pass is kept from its first to its last valid position —
   each end found by bisection — so the ends are exact. A pass that crosses a hole is
   split there.
4. **Sample** (lines 5–11): points d apart in arc length along the pass *on the
   surface*, the last step shorter so the pass ends exactly at its end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import normalize
from ..types import ProbeSpec
from . import bezier as bz
from ..surface.poses import SurfaceQuery


@dataclass(frozen=True)
class PassParams:
    """spacing_mm: d, the arc-length step between pass points (≤ breadth).
    shift_step_mm: step of the surface walk that shifts the edges.
    stations: stations along the edges (u samples) for the shift and interpolation.
    cross_step_mm: step of the surface curve between the shifted edges.
    surface_spacing: space the passes evenly over the surface (else plain λ steps).
    extend_mm: how far each pass may run past its curve ends, along the end tangent,
    before it is trimmed (None: max(b, w/2)).
    end_margin_mm: pull each trimmed end this far inside the last valid position.
    min_pass_mm: drop pieces of passes shorter than this.
    bisect_iters: bisection steps when locating the pass ends.
    max_angle_deg: an edge station guides a pass only where the edge heads within
    this of +v1 (:func:`reliable_stations`).
    min_forward: every pass curve advances along +v1 at least this fraction of its
    mean rate (the fits' forward constraint, :mod:`.bezier`).
    min_turn_radius_mm: the tightest turn of a pass (None: the scan width w): edge
    stations whose shifted edge turns faster guide no pass (:func:`pass_curves`),
    and the edge passes' ends bend in no tighter (:func:`_extended`).
    bend_ends: allow those bends (else every continuation is straight).
    spacing_mode: with ``surface_spacing``, how the passes between the edge passes are
    spread (:func:`_offset_stations`). "auto" (default) — "edges" where the edge passes
    converge by more than w over the part, else "middle" (:func:`resolve_spacing_mode`). "middle" — they keep the spacing of
    the widest station, symmetric about the middle curve between the edge passes, and
    where the part narrows the outer ones run out over the edge passes (whose scanning
    the redundancy step then skips); "offset" — the same spacing, parallel to the first
    edge pass, running out over the last; "edges" — the first half parallel to the first
    edge pass, the rest parallel to the last (on a taper they cross each other at twice
    the edge angle instead of the edge passes at the edge angle); "fraction" — pass i sits at the fraction λ of
    the distance between the edge passes at every station (Algorithm 1 as printed: on
    a tapered part the passes crowd together at the narrow end).
    edge_overhang_mm: the edge passes follow E1, E2 shifted by w/2 − this, so their
    footprint's side reaches this far past the scanned edge (0: exactly to it).
    pass_overlap_mm: with "middle"/"offset", the passes are w − this apart where the
    widest station allows it (else evenly split); None: always evenly split."""

    spacing_mm: float | None = None   # set by the planner from its spacing d (EdgeFitParams.pass_params)
    shift_step_mm: float = 0.5
    stations: int | None = None
    cross_step_mm: float = 0.5
    surface_spacing: bool = True
    extend_mm: float | None = None
    end_margin_mm: float = 0.2
    min_pass_mm: float = 1.0
    bisect_iters: int = 12
    max_angle_deg: float = 45.0
    min_forward: float = 0.05
    min_turn_radius_mm: float | None = None
    bend_ends: bool = True
    spacing_mode: str = "auto"
    pass_overlap_mm: float | None = None
    edge_overhang_mm: float = 0.0


@dataclass
class PassCurves:
    """ctrl (N, n + 1, 3): pass control points, pass 1 next to E1; shifted (2, K, 3):
    the shifted edge stations; u (2, K): their parameters on E1, E2 (equal arc-length
    fractions); shift_mm (2, K) the surface distance shifted; cross_mm (K,): surface
    distance between the edges at each station pair; shifted_fit_max_mm (2,): max
    distance of the guiding shifted stations to their curve; guide_mm (2, 2): the
    stretch of E1, E2 (arc length from their u = 0 ends, mm) whose stations guide the
    passes; spacing_mode: the mode used (``auto`` resolved)."""

    ctrl: np.ndarray
    shifted: np.ndarray
    u: np.ndarray
    shift_mm: np.ndarray
    cross_mm: np.ndarray
    shifted_fit_max_mm: np.ndarray
    guide_mm: np.ndarray | None = None
    spacing_mode: str = ""


# ----------------------------------------------------------------------- surface helpers
def _surface_polyline(surface: SurfaceQuery, pts: np.ndarray) -> np.ndarray:
    """Points (…, 3) dropped onto the surface along −v3; misses keep their position."""
    flat = pts.reshape(-1, 3)
    hit_p, _, hit = surface.cast_down(flat)
    out = np.where(hit[:, None], hit_p, flat)
    return out.reshape(pts.shape)


def surface_cross_curves(surface: SurfaceQuery, a: np.ndarray, b: np.ndarray, step: float):
    """The surface curves between point pairs a[k] → b[k] (K, 3): chord points at a
    λ grid (M,) dropped onto the surface; returns (λ grid, points (K, M, 3),
    cumulative length (K, M) mm)."""
    span = float(np.max(np.linalg.norm(b - a, axis=1))) if len(a) else 0.0
    M = max(3, int(math.ceil(span / step)) + 1)
    lam = np.linspace(0.0, 1.0, M)
    chord = a[:, None, :] + lam[None, :, None] * (b - a)[:, None, :]
    pts = _surface_polyline(surface, chord)
    seg = np.linalg.norm(np.diff(pts, axis=1), axis=2)
    cum = np.concatenate([np.zeros((len(a), 1)), np.cumsum(seg, axis=1)], axis=1)
    return lam, pts, cum


def _ray_hits_polyline(p: np.ndarray, m: np.ndarray, poly: np.ndarray, eps: float) -> np.ndarray:
    """(K,) distance along the 2-D rays p[k] + s m[k] (m unit) to their first crossing
    of the 2-D polyline ``poly`` (S, 2) beyond ``eps``; inf where there is none."""
    a, b = poly[:-1], poly[1:]
    e = b - a                                                 # (S, 2)
    ap = a[None, :, :] - p[:, None, :]                        # (K, S, 2)
    den = m[:, None, 0] * e[None, :, 1] - m[:, None, 1] * e[None, :, 0]
    ok = np.abs(den) > 1e-12
    den = np.where(ok, den, 1.0)
    s = (ap[..., 0] * e[None, :, 1] - ap[..., 1] * e[None, :, 0]) / den
    r = (ap[..., 0] * m[:, None, 1] - ap[..., 1] * m[:, None, 0]) / den
    valid = ok & (r >= 0) & (r <= 1) & (s > eps)
    return np.where(valid, s, np.inf).min(axis=1)


def shift_over_surface(surface: SurfaceQuery, pts: np.ndarray, tangents: np.ndarray, side: float,
                       distance: float, step: float, other: np.ndarray | None = None,
                       axes2: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Walk from each edge point (K, 3) inwards over the surface, perpendicular to the
    edge within the surface (side · n × t), for ``distance`` mm of surface length.

    ``other`` (S, 3), the opposite edge as a polyline, and ``axes2`` (2, 3), the rows
    v1, v2: where the walk would reach the opposite edge within twice the distance,
    it stops half-way to it (the part is narrower than the probe there).
    Returns the shifted points (K, 3), on the surface, the distance walked (K,), and
    whether every ray of the walk found the surface (K,) (a walk along the outline,
    e.g. from a corner, does not, and its length is unreliable).
    """
    K = len(pts)
    t = normalize(tangents)
    v3 = surface.v3
    left = normalize(np.cross(v3, t)) * side
    # surface normal at the edge (or one step inside, if the edge point sits a hair
    # outside the mesh)
    hp0, nrm0, hit0 = surface.project(pts)
    _, nrm1, hit1 = surface.project(pts + min(distance, 1.0) * left)
    n = np.where(hit0[:, None], nrm0, np.where(hit1[:, None], nrm1, v3))
    m = normalize(np.cross(n, t)) * side
    J = int(math.ceil((1.6 * distance + 2.0) / step)) + 1
    sig = step * np.arange(J)
    walk = pts[:, None, :] + sig[None, :, None] * m[:, None, :]
    hp_w, _, hit_w = surface.cast_down(walk.reshape(-1, 3))
    hit_w = hit_w.reshape(K, J)
    surf = np.where(hit_w[..., None], hp_w.reshape(K, J, 3), walk)
    surf[:, 0] = np.where(hit0[:, None], hp0, pts)
    hit_w[:, 0] = True
    seg = np.linalg.norm(np.diff(surf, axis=1), axis=2)
    cum = np.concatenate([np.zeros((K, 1)), np.cumsum(seg, axis=1)], axis=1)
    target = np.full(K, float(distance))
    if other is not None and axes2 is not None and len(other) >= 2:
        p2 = pts @ axes2.T
        m2 = m @ axes2.T
        m2n = np.linalg.norm(m2, axis=1, keepdims=True)
        m2 = m2 / np.maximum(m2n, 1e-12)
        reach = _ray_hits_polyline(p2, m2, other @ axes2.T, eps=0.5 * step)
        # projected distance of the walk points along m2, to convert the crossing to
        # surface length along the walk
        proj = np.einsum("kjd,kd->kj", (surf - pts[:, None, :]) @ axes2.T, m2)
        near = np.isfinite(reach) & (reach < 2.0 * distance)
        for k in np.flatnonzero(near):
            half = float(np.interp(0.5 * reach[k], proj[k], cum[k]))
            target[k] = min(target[k], half)
    out = np.empty((K, 3))
    got = np.empty(K)
    clean = np.empty(K, dtype=bool)
    for k in range(K):  # K is small (stations); each row is a 1-D interpolation
        c = cum[k]
        tgt = min(target[k], c[-1])
        j = int(np.clip(np.searchsorted(c, tgt, side="left"), 1, J - 1))
        f = (tgt - c[j - 1]) / max(c[j] - c[j - 1], 1e-12)
        out[k] = surf[k, j - 1] + f * (surf[k, j] - surf[k, j - 1])
        got[k] = tgt
        clean[k] = bool(hit_w[k, : j + 1].all())
    return _surface_polyline(surface, out), got, clean


# ----------------------------------------------------------------------- Algorithm 1
def edge_range(ctrl: np.ndarray, trim_start_mm: float, trim_end_mm: float) -> tuple[float, float]:
    """Parameter range of an edge curve without the given arc lengths at its ends."""
    table = bz.arc_length_table(ctrl)
    L = table.total
    a = min(max(trim_start_mm, 0.0), 0.45 * L)
    b = min(max(trim_end_mm, 0.0), 0.45 * L)
    ua, ub = bz.t_at_arc_length(ctrl, np.array([a, L - b]), table)
    return float(ua), float(ub)


def reliable_stations(tangents: np.ndarray, axes2: np.ndarray, max_angle_deg: float) -> np.ndarray:
    """(K,) the stations where an edge *runs along v1*: its tangent, projected on the
    (v1, v2) plane, heads +v1 within ``max_angle_deg`` (the primary edges' own test,
    applied locally). Elsewhere — round a corner, or the rounded ends of an outline
    split at its v1 extremes — the edge turns away from the scan direction and its
    shifted curve is no guide for a pass."""
    t2 = np.asarray(tangents, dtype=float) @ np.asarray(axes2, dtype=float).T
    ang = np.degrees(np.arctan2(np.abs(t2[:, 1]), t2[:, 0]))
    return ang <= max_angle_deg


def turn_rates(points: np.ndarray, axes2: np.ndarray, window_mm: float) -> np.ndarray:
    """(K,) how fast an open polyline (K, 3) turns in the (v1, v2) plane, rad per mm:
    the angle between the chords from ``window_mm`` (arc length) behind each point to
    it and from it to ``window_mm`` ahead, over the arc length they span (near the
    ends the windows are cut short)."""
    xy = np.asarray(points, dtype=float) @ np.asarray(axes2, dtype=float).T
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    ell = np.concatenate([[0.0], np.cumsum(seg)])
    if ell[-1] <= 0 or len(xy) < 3:
        return np.zeros(len(xy))
    keep = np.concatenate([[True], seg > 1e-12])
    e, q = ell[keep], xy[keep]
    lo = np.clip(ell - window_mm, 0.0, ell[-1])
    hi = np.clip(ell + window_mm, 0.0, ell[-1])

    def at(t: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(t, e, q[:, 0]), np.interp(t, e, q[:, 1])], axis=1)

    a, b = xy - at(lo), at(hi) - xy
    ang = np.abs(np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], np.sum(a * b, axis=1)))
    span = 0.5 * (hi - lo)
    ok = (np.linalg.norm(a, axis=1) > 1e-9) & (np.linalg.norm(b, axis=1) > 1e-9) & (span > 0)
    return np.where(ok, ang / np.maximum(span, 1e-12), 0.0)


def _chord_parameters(points: np.ndarray, use: np.ndarray) -> np.ndarray:
    """(K,) chord-length parameters 0 … 1 of a station polyline (K, 3), measured over
    the stations in ``use`` only (the others — a walk that left the surface — take
    the value interpolated by station index)."""
    idx = np.flatnonzero(use)
    seg = np.linalg.norm(np.diff(points[idx], axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    tot = cum[-1] if cum[-1] > 0 else 1.0
    return np.interp(np.arange(len(points)), idx, cum / tot)


def pass_curves(e1_ctrl: np.ndarray, e2_ctrl: np.ndarray, n_pass: int, surface: SurfaceQuery,
                probe: ProbeSpec, params: PassParams, axes2: np.ndarray,
                ranges: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 1.0), (0.0, 1.0))) -> PassCurves:
    """Control points of the N passes between the edge curves E1 (−v2 side) and E2.

    Both edge curves run along +v1 (u = 0 at the smaller-v1 corners); stations sit at
    equal fractions of their arc lengths. Pass 1 follows E1 shifted by w/2, pass N
    follows E2 shifted by w/2. The shifted stations that guide a pass are those
    inside the edge's ``ranges`` (the stretch next to a corner is left out), where
    the edge runs along v1 (:func:`reliable_stations`), where the shifted edge turns
    no faster than 1/R (:func:`turn_rates`; R = ``min_turn_radius_mm``, None: w) and
    whose walk stayed on the surface. Each shifted edge is fitted over its guiding
    stretch only (chord-length parameters, free ends), so no pass follows a curve
    extrapolated beyond its data — past that stretch a pass continues along its end
    tangent (:class:`PassCurve`) until it is trimmed — and every fitted curve is
    constrained to run forward along +v1 (:mod:`.bezier`). The passes between take
    the same parameter on both shifted edges. ``axes2``: rows v1, v2.
    """
    order = max(len(e1_ctrl), len(e2_ctrl)) - 1
    v1 = np.asarray(axes2[0], dtype=float)
    tables = [bz.arc_length_table(e1_ctrl), bz.arc_length_table(e2_ctrl)]
    L = max(tables[0].total, tables[1].total)
    K = params.stations or int(np.clip(math.ceil(L / 2.0) + 1, 4 * order + 1, 401))
    frac = np.linspace(0.0, 1.0, K)
    u1 = bz.t_at_arc_length(e1_ctrl, frac * tables[0].total, tables[0])
    u2 = bz.t_at_arc_length(e2_ctrl, frac * tables[1].total, tables[1])
    u1[[0, -1]], u2[[0, -1]] = (0.0, 1.0), (0.0, 1.0)
    p1, p2 = bz.evaluate(e1_ctrl, u1), bz.evaluate(e2_ctrl, u2)
    t1, t2 = bz.derivative(e1_ctrl, u1), bz.derivative(e2_ctrl, u2)
    dense = np.linspace(0.0, 1.0, max(64, int(math.ceil(L))))
    poly1, poly2 = bz.evaluate(e1_ctrl, dense), bz.evaluate(e2_ctrl, dense)
    # surface distance across the part between the (unshifted) edges at each station
    _, _, cum = surface_cross_curves(surface, p1, p2, params.cross_step_mm)
    cross = cum[:, -1]
    half = 0.5 * probe.scan_width - params.edge_overhang_mm
    s1, got1, ok1 = shift_over_surface(surface, p1, t1, +1.0, half, params.shift_step_mm, poly2, axes2)
    s2, got2, ok2 = shift_over_surface(surface, p2, t2, -1.0, half, params.shift_step_mm, poly1, axes2)
    need = order + 3
    R = params.min_turn_radius_mm if params.min_turn_radius_mm is not None else probe.scan_width
    fwd = dict(forward=v1, min_forward=params.min_forward)
    edge_fits, fit_err, guide = [], [], []
    for (a, b), u, ok, tan, sh, tab in (((ranges[0]), u1, ok1, t1, s1, tables[0]),
                                        ((ranges[1]), u2, ok2, t2, s2, tables[1])):
        inside = (u >= a - 1e-12) & (u <= b + 1e-12)
        # a station guides its pass where the edge runs along v1 and the shifted edge
        # turns no faster than a pass may (round a corner it is far tighter: an inward
        # offset by w/2 of a corner rounded to r has the radius r − w/2)
        w = inside & ok & reliable_stations(tan, axes2, params.max_angle_deg)
        w &= turn_rates(sh, axes2, 0.5 * params.spacing_mm) <= 1.0 / R
        if w.sum() < need:          # too few: drop those two tests, then the rest
            w = inside & ok
        if w.sum() < need:
            w = np.ones(K, dtype=bool)
        lo, hi = np.flatnonzero(w)[[0, -1]]
        sub = slice(lo, hi + 1)
        tau = _chord_parameters(sh[sub], w[sub])
        c = bz.fit_fixed_parameters(sh[sub][None], tau, order, w[sub].astype(float), fix_ends=False, **fwd)[0]
        edge_fits.append(c)
        fit_err.append(float(np.max(np.linalg.norm(bz.evaluate(c, tau) - sh[sub], axis=1)[w[sub]])))
        guide.append([float(frac[lo] * tab.total), float(frac[hi] * tab.total)])
    c1, cn = edge_fits
    ctrl, mode = _between(c1, cn, n_pass, frac, surface, probe, params, order, fwd)
    return PassCurves(ctrl, np.stack([s1, s2]), np.stack([u1, u2]), np.stack([got1, got2]), cross,
                      np.array(fit_err), np.array(guide), mode)


def _between(c1: np.ndarray, cn: np.ndarray, n_pass: int, frac: np.ndarray, surface: SurfaceQuery,
             probe: ProbeSpec, params: PassParams, order: int, fwd: dict) -> tuple[np.ndarray, str]:
    """(control points (N, order+1, 3) of the N passes, the spacing mode used): the
    passes between the shifted edges c1 and cN, at equal fractions λ of the straight
    (``surface_spacing`` off) or the surface distance between them."""
    K = len(frac)
    if n_pass <= 1:
        lams = np.array([0.5])
    else:
        lams = np.arange(n_pass) / (n_pass - 1.0)            # λ = (i − 1)/(N − 1)
    mode = "fraction"
    if not params.surface_spacing:
        ctrl = (1.0 - lams)[:, None, None] * c1[None] + lams[:, None, None] * cn[None]
    else:
        # the point at the fraction λ of the surface distance between c1(τ) and cN(τ)
        a, b = bz.evaluate(c1, frac), bz.evaluate(cn, frac)
        lam_grid, pts, cum = surface_cross_curves(surface, a, b, params.cross_step_mm)
        tot = cum[:, -1:]
        fr = np.where(tot > 1e-9, cum / np.maximum(tot, 1e-300), lam_grid[None, :])
        data = np.empty((len(lams), K, 3))
        for k in range(K):
            x = np.interp(lams, fr[k], lam_grid)
            j = np.clip(np.searchsorted(lam_grid, x, side="right"), 1, len(lam_grid) - 1)
            f = ((x - lam_grid[j - 1]) / (lam_grid[j] - lam_grid[j - 1]))[:, None]
            data[:, k] = pts[k, j - 1] + f * (pts[k, j] - pts[k, j - 1])
        mode = resolve_spacing_mode(params.spacing_mode, cum[:, -1], probe.scan_width)
        if mode in ("offset", "middle", "edges") and n_pass > 2:
            spacing = None if params.pass_overlap_mm is None else probe.scan_width - params.pass_overlap_mm
            data = _offset_stations(pts, cum, n_pass, mode, spacing)
        data = _surface_polyline(surface, data)
        if n_pass > 1:
            data[0], data[-1] = a, b     # the edge passes are the shifted edges exactly
        ctrl = bz.fit_fixed_parameters(data, frac, order, **fwd)
        if n_pass > 1:
            ctrl[0], ctrl[-1] = c1, cn
    return ctrl, mode


def resolve_spacing_mode(mode: str, widths: np.ndarray, scan_width: float) -> str:
    """``auto`` → "edges" where the distance between the edge passes (``widths``, mm,
    per station) changes by more than one scan width over the middle 80 % of the part
    (the edges converge: passes parallel to them meet each other at twice the edge
    angle instead of meeting an edge pass at the edge angle), else "middle"; any other
    mode as given."""
    if mode != "auto":
        return mode
    w = np.asarray(widths, dtype=float)
    k = len(w)
    mid = w[int(0.1 * k):max(int(0.1 * k) + 1, int(math.ceil(0.9 * k)))]
    return "edges" if len(mid) and float(mid.max() - mid.min()) > scan_width else "middle"


def _offset_stations(pts: np.ndarray, cum: np.ndarray, n_pass: int, mode: str = "offset",
                     spacing: float | None = None) -> np.ndarray:
    """Station points (N, K, 3) of passes at fixed surface spacing d = (widest station
    distance)/(N − 1), or ``spacing`` where that is wider (the widest station then has
    room to spare at the outer passes), so they stay d apart wherever the part is
    narrower than at its widest. ``mode`` "offset": pass i (0 … N − 1) sits i·d from C1(τ_k) along
    the surface curve to CN(τ_k) (parallel to C1); "middle": (i − (N − 1)/2)·d from
    the curve's midpoint (parallel to the middle curve). A station beyond either end
    of the curve (the part narrows there) continues along the curve's end direction:
    the pass runs on, parallel, over the edge pass and out of the part, and the end
    trimming and the redundancy step take it from there. pts (K, M, 3), cum (K, M):
    the surface curves between C1 and CN and their cumulative lengths (mm)."""
    K, M, _ = pts.shape
    tot = cum[:, -1]
    d = float(tot.max()) / (n_pass - 1.0)
    if spacing is not None:
        d = max(d, float(spacing))
    i = np.arange(n_pass, dtype=float)[:, None]
    if mode == "middle":
        s = 0.5 * tot[None, :] + (i - 0.5 * (n_pass - 1)) * d            # (N, K)
    elif mode == "edges":
        low = i <= (n_pass - 1) // 2                                      # (N, 1)
        s = np.where(low, i * d, tot[None, :] - (n_pass - 1 - i) * d)
    else:
        s = np.broadcast_to(i * d, (n_pass, K))
    rows = np.arange(K)[None, :]
    # along each station's curve: the polyline segment holding s, and the fraction in it
    j = np.clip((cum[None, :, :] <= s[:, :, None]).sum(axis=2), 1, M - 1)   # (N, K)
    c0, c1 = cum[rows, j - 1], cum[rows, j]
    f = ((s - c0) / np.maximum(c1 - c0, 1e-12))[..., None]
    out = pts[rows, j - 1] + f * (pts[rows, j] - pts[rows, j - 1])
    # beyond either end: straight on along the curve's end direction
    end_dir = normalize(pts[:, -1] - pts[:, -2])
    start_dir = normalize(pts[:, 0] - pts[:, 1])
    before, after = s < 0.0, s > tot[None, :]
    out = np.where(before[..., None], pts[None, :, 0] - s[..., None] * start_dir[None], out)
    out = np.where(after[..., None], pts[None, :, -1] + (s - tot[None, :])[..., None] * end_dir[None], out)
    return out


# ----------------------------------------------------------------------- pass geometry


