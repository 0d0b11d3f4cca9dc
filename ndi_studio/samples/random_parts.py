"""Seeded random sample parts: a corpus of parts nobody hand-picked.

:func:`random_part` (seed) draws, from ``numpy.random.default_rng(seed)``:

* an **outline** in the surface's parameter plane (u, v roughly mm along the surface):
  a convex polygon with rounded corners, a taper, a shape with inner corners (L, T, U,
  notch), an edge with 1-4 inflections (S-curve, wave, scallops), or a narrow strip
  (straight or bent), with 0-3 round holes kept clear of the outline and of each other;
  every loop is made of analytic :class:`~.parts.Piece` curves, so boundaries are exact;
* a **surface** (local frame, z up): flat (possibly tilted), cylinder section (crest or
  trough), cone section, shell of revolution (barrel or waist), saddle, dome (or bowl),
  bumps, gentle twist; close to an isometry in (u, v), slopes at most 70°, facing up;
* a **placement**: a rotation about the vertical and a position, uniformly among those
  where the IRB-120 reaches every truth vertex with the default tool (:func:`reach_ok`)
  and the part sits above a table;
* **scan artefacts** (:class:`~.scanner.ScanParams`): noise, spacing (for ~100k-250k
  points), outliers, specular dropouts, a thinned or missing band on steep faces, with or
  without table and fixture.

A drawn combination that fails a check (slope, reach, mesh construction) is redrawn from
the sub-seed ``default_rng([seed, attempt])``; the spec records the rejections.

Units: millimetres, degrees in the spec. Frame: the ABB IRB-120 base frame (origin at the
robot base, z up, x forward).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.spatial import cKDTree

from ..errors import NdiError
from .parts import ParamSurface, Piece, SamplePart, build_part, dense_polygon, inside_outline, arc, circle_hole, line
from .scanner import ScanParams

#: default probe scan width w (``[probe] scan_width`` of cell_default.toml), mm
PROBE_WIDTH = 32.0
#: IRB-120 shoulder (axis 2) position in the base frame, mm
SHOULDER = (0.0, 0.0, 290.0)
#: wrist centre offset above the surface along the normal with the default tool, mm
WRIST_OFFSET = 232.0
#: largest wrist-centre distance from the shoulder accepted, mm (IRB-120 reach 580)
MAX_REACH = 560.0
#: smallest horizontal wrist-centre distance from the base axis, mm (singular near it)
MIN_AXIS_DISTANCE = 150.0
#: smallest horizontal distance of any part point from the base axis (robot base), mm
MIN_PART_AXIS_DISTANCE = 130.0
#: steepest surface slope allowed (normal from +z), degrees
MAX_SLOPE_DEG = 70.0
#: lowest point of a part above the robot base plane, mm: [min, max]
LOWEST_Z = (0.0, 120.0)
#: shortest corner fillet arc, mm (a shorter one is left a sharp corner)
_MIN_FILLET_ARC = 3.0
#: attempts (seed, then sub-seeds) before giving up
MAX_ATTEMPTS = 30

OUTLINE_KINDS = ("rounded_polygon", "taper", "inner_corner", "inflected_edge", "strip")
SURFACE_KINDS = ("flat", "cylinder", "cone", "revolution", "saddle", "dome", "bumps", "twist")


class _Reject(Exception):
    """A drawn combination failed a check; redraw with the next sub-seed."""


@dataclass(eq=False)
class RandomSample:
    """One drawn part and its scan settings.

    ``part``: the :class:`~.parts.SamplePart` (name ``random_<seed>``, exact truth mesh and
    analytic boundary loops, Gauss-Legendre area), mm, base frame. ``scan``: the drawn
    :class:`~.scanner.ScanParams`. ``spec``: a JSON-ready dict of what was drawn
    (keys ``name``, ``description``, ``seed``, ``attempt``, ``rejected``, ``outline``, ``surface``, ``placement``,
    ``scan``, ``area_mm2``, ``mesh``; deterministic per seed). ``seed``: the seed asked
    for; ``attempt``: 0 for the seed itself, k for sub-seed ``[seed, k]``;
    ``build_seconds``: wall time of the successful attempt.
    """

    seed: int
    part: SamplePart
    scan: ScanParams
    spec: dict[str, Any]
    attempt: int = 0
    build_seconds: float = 0.0


# --------------------------------------------------------------------------------------
# reach


def wrist_centres(points: np.ndarray, normals: np.ndarray, wrist_offset: float = WRIST_OFFSET) -> np.ndarray:
    """Wrist centres (N, 3) mm for the probe normal to the surface at ``points``."""
    return np.asarray(points, float) + wrist_offset * np.asarray(normals, float)


def reach_ok(points: np.ndarray, normals: np.ndarray, max_reach: float = MAX_REACH,
             min_axis: float = MIN_AXIS_DISTANCE, min_part_axis: float = MIN_PART_AXIS_DISTANCE) -> np.ndarray:
    """Per point (N,) bool: the IRB-120 with the default tool can stand normal to the surface.

    The wrist centre ``p + 232 n`` must lie within ``max_reach`` mm of the shoulder
    (0, 0, 290) and at least ``min_axis`` mm from the base (z) axis, and the point itself
    at least ``min_part_axis`` mm from it (clear of the robot base). mm, base frame. The
    same test as tests/test_samples.py, with the generator's limits.
    """
    p = np.asarray(points, float)
    w = wrist_centres(p, normals)
    return ((np.linalg.norm(w - np.asarray(SHOULDER)[None, :], axis=1) <= max_reach)
            & (np.hypot(w[:, 0], w[:, 1]) >= min_axis) & (np.hypot(p[:, 0], p[:, 1]) >= min_part_axis))


# --------------------------------------------------------------------------------------
# generic helpers: filleted polygons, loop transforms, Gauss-Legendre area


def filleted_polygon(vertices: Sequence[Sequence[float]], radii: Sequence[float]) -> list[Piece]:
    """A closed loop through ``vertices`` (K, 2) with each corner rounded by a circular arc.

    ``radii[k]`` (mm in the parameter plane, 0 = sharp) is the fillet at vertex k; convex
    and reflex corners alike (the arc is tangent to both edges). Counter-clockwise
    vertices give a counter-clockwise loop. Raises _Reject if fillets do not fit.
    """
    P = np.asarray(vertices, float)
    k = len(P)
    r = np.asarray(radii, float)
    d_in = P - np.roll(P, 1, axis=0)
    d_out = np.roll(P, -1, axis=0) - P
    d_in /= np.linalg.norm(d_in, axis=1, keepdims=True)
    d_out /= np.linalg.norm(d_out, axis=1, keepdims=True)
    turn = np.arctan2(d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0], (d_in * d_out).sum(1))
    tan_len = r * np.tan(np.abs(turn) / 2)
    edge = np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1)
    if np.any(tan_len + np.roll(tan_len, -1) > 0.95 * edge):
        raise _Reject("corner fillets do not fit the edges")
    pieces: list[Piece] = []
    start = P[0] + d_out[0] * tan_len[0]
    for i in range(k):
        j = (i + 1) % k
        end = P[j] - d_in[j] * tan_len[j]
        pieces.append(line(start, end))
        if r[j] > 0 and abs(turn[j]) > 1e-9:
            left = np.array([-d_in[j, 1], d_in[j, 0]])
            c = end + math.copysign(r[j], turn[j]) * left
            a0 = math.atan2(end[1] - c[1], end[0] - c[0])
            pieces.append(arc(c, float(r[j]), a0, a0 + float(turn[j])))
        start = P[j] + d_out[j] * tan_len[j]
    return pieces


def transform_loop(loop: Sequence[Piece], angle: float, shift: Sequence[float]) -> list[Piece]:
    """The loop rotated by ``angle`` (radians) about the uv origin, then moved by ``shift``."""
    c, s = math.cos(angle), math.sin(angle)
    R = np.array([[c, -s], [s, c]])
    sh = np.asarray(shift, float)

    def wrap(p: Piece) -> Piece:
        return Piece(lambda t, p=p: p(t) @ R.T + sh[None, :], p.kind)

    return [wrap(p) for p in loop]


def gauss_area(loops: Sequence[Sequence[Piece]], surface: ParamSurface, n_piece: int = 64, n_inner: int = 40) -> float:
    """Surface area (mm²) of ``surface`` over the domain bounded by ``loops``, by Green's theorem.

    area = ∮ G dv with G(u, v) = ∫_0^u |F_u × F_v|(s, v) ds, both integrals by
    Gauss-Legendre (``n_piece`` nodes per piece, ``n_inner`` along u), so holes
    (clockwise loops) subtract themselves. Spectrally accurate for smooth pieces.
    """
    xt, wt = np.polynomial.legendre.leggauss(n_piece)
    t = 0.5 * (xt + 1.0)
    wt = 0.5 * wt
    xs, ws = np.polynomial.legendre.leggauss(n_inner)
    total = 0.0
    h = 1e-6
    for loop in loops:
        for piece in loop:
            uv = piece(t)
            dv = (piece(t + h)[:, 1] - piece(t - h)[:, 1]) / (2 * h)
            u, v = uv[:, 0], uv[:, 1]
            s = 0.5 * u[:, None] * (xs[None, :] + 1.0)  # (n_piece, n_inner) nodes on [0, u]
            q = np.column_stack([s.ravel(), np.repeat(v, n_inner)])
            fu, fv = surface.jacobian(q)
            jac = np.linalg.norm(np.cross(fu, fv), axis=1).reshape(s.shape)
            G = 0.5 * u * (jac * ws[None, :]).sum(1)
            total += float(np.sum(G * dv * wt))
    return total


def _polygon_area_centroid(P: np.ndarray) -> tuple[float, np.ndarray]:
    x, y = P[:, 0], P[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    a = 0.5 * cr.sum()
    return float(a), np.array([((x + xn) * cr).sum(), ((y + yn) * cr).sum()]) / (6.0 * a)


# --------------------------------------------------------------------------------------
# outlines (parameter plane, mm, counter-clockwise outer loop)


def _draw_outline(rng: np.random.Generator, w: float) -> tuple[list[Piece], dict[str, Any]]:
    kind = OUTLINE_KINDS[int(rng.integers(len(OUTLINE_KINDS)))]
    spec: dict[str, Any] = {"kind": kind}
    if kind == "rounded_polygon":
        n = int(rng.integers(3, 8))
        a, b = rng.uniform(60.0, 300.0), rng.uniform(60.0, 260.0)
        a, b = max(a, b), min(a, b)
        gaps = rng.uniform(0.6, 1.4, size=n)
        ang = np.cumsum(gaps / gaps.sum() * 2 * math.pi) + rng.uniform(0, 2 * math.pi)
        P = np.column_stack([0.5 * a * np.cos(ang), 0.5 * b * np.sin(ang)])
        _check_angles(P, 40.0)
        r = rng.uniform(3.0, 30.0, size=n)
        loop = _fillet_fitting(P, r)
        spec.update(variant=f"{n}-gon", size_mm=[round(a, 1), round(b, 1)])
    elif kind == "taper":
        L = rng.uniform(100.0, 300.0)
        wide = rng.uniform(90.0, 240.0)
        narrow = rng.uniform(1.2 * w, max(1.2 * w + 1, 0.7 * wide))
        skew = rng.uniform(-0.25, 0.25) * (wide - narrow)
        P = np.array([[0, -wide / 2], [L, skew - narrow / 2], [L, skew + narrow / 2], [0, wide / 2]])
        loop = _fillet_fitting(P, rng.uniform(0.0, 15.0, size=4))
        spec.update(variant="trapezoid", size_mm=[round(L, 1), round(wide, 1)], narrow_mm=round(narrow, 1))
    elif kind == "inner_corner":
        variant = ("L", "T", "U", "notch")[int(rng.integers(4))]
        A, B = rng.uniform(110.0, 290.0), rng.uniform(110.0, 260.0)
        arm = lambda lim: rng.uniform(1.3 * w, max(1.3 * w + 1, lim))  # noqa: E731
        if variant == "L":
            a, b = arm(0.55 * A), arm(0.55 * B)
            P = [(0, 0), (A, 0), (A, b), (a, b), (a, B), (0, B)]
        elif variant == "T":
            t, s = arm(0.5 * B), arm(0.5 * A)
            P = [(-s / 2, 0), (s / 2, 0), (s / 2, B - t), (A / 2, B - t), (A / 2, B), (-A / 2, B), (-A / 2, B - t),
                 (-s / 2, B - t)]
        elif variant == "U":
            a, b = arm(0.35 * A), arm(0.5 * B)
            P = [(0, 0), (A, 0), (A, B), (A - a, B), (A - a, b), (a, b), (a, B), (0, B)]
        else:
            nw = rng.uniform(20.0, 0.4 * A)
            d = rng.uniform(15.0, max(16.0, min(0.45 * B, 1.2 * nw)))  # a V tip of at least ~45°
            c = rng.uniform(0.3, 0.7) * A
            if rng.random() < 0.5:
                P = [(0, 0), (A, 0), (A, B), (c + nw / 2, B), (c + nw / 2, B - d), (c - nw / 2, B - d),
                     (c - nw / 2, B), (0, B)]
                variant = "notch_rect"
            else:
                P = [(0, 0), (A, 0), (A, B), (c + nw / 2, B), (c, B - d), (c - nw / 2, B), (0, B)]
                variant = "notch_v"
        P = np.asarray(P, float)
        reflex = _turns(P) < 0
        r = np.where(reflex, rng.uniform(3.0, 20.0, size=len(P)), rng.uniform(0.0, 15.0, size=len(P)))
        loop = _fillet_fitting(P, r)
        spec.update(variant=variant, size_mm=[round(A, 1), round(B, 1)], inner_corners=int(reflex.sum()))
    elif kind == "inflected_edge":
        loop, sub = _inflected(rng, w)
        spec.update(sub)
    else:  # strip
        W = rng.uniform(1.0, 2.5) * w
        L = rng.uniform(4.0, 12.0) * w
        if rng.random() < 0.6:
            r = rng.uniform(0.0, 0.45 * W)
            loop = _fillet_fitting(np.array([[-L / 2, -W / 2], [L / 2, -W / 2], [L / 2, W / 2], [-L / 2, W / 2]]),
                                   np.full(4, r))
            spec.update(variant="straight", size_mm=[round(L, 1), round(W, 1)])
        else:
            Rc = rng.uniform(1.2, 4.0) * L
            th = L / Rc
            Ro, Ri, c = Rc + W / 2, Rc - W / 2, (0.0, -Rc)
            a0, a1 = math.pi / 2 - th / 2, math.pi / 2 + th / 2

            def pt(R, a):
                return (c[0] + R * math.cos(a), c[1] + R * math.sin(a))

            loop = [arc(c, Ro, a0, a1), line(pt(Ro, a1), pt(Ri, a1)), arc(c, Ri, a1, a0), line(pt(Ri, a0), pt(Ro, a0))]
            spec.update(variant="bent", size_mm=[round(L, 1), round(W, 1)], bend_radius_mm=round(Rc, 1))
    return loop, spec


def _turns(P: np.ndarray) -> np.ndarray:
    d_in = P - np.roll(P, 1, axis=0)
    d_out = np.roll(P, -1, axis=0) - P
    return np.arctan2(d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0], (d_in * d_out).sum(1))


def _check_angles(P: np.ndarray, min_interior_deg: float) -> None:
    if np.any(180.0 - np.degrees(np.abs(_turns(P))) < min_interior_deg):
        raise _Reject("polygon corner too sharp")


def _fillet_fitting(P: np.ndarray, r: np.ndarray) -> list[Piece]:
    """filleted_polygon with the radii scaled down where two fillets would overlap on an edge."""
    P = np.asarray(P, float)
    t = np.tan(np.abs(_turns(P)) / 2) * r
    edge = np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1)
    need = t + np.roll(t, -1)
    f_edge = np.minimum(1.0, 0.8 * edge / np.maximum(need, 1e-12))
    f = np.minimum(f_edge, np.roll(f_edge, 1))
    r = r * f
    # a fillet shorter than a few mesh edges would only make slivers: keep that corner sharp
    r[r * np.abs(_turns(P)) < _MIN_FILLET_ARC] = 0.0
    return filleted_polygon(P, r)


def _inflected(rng: np.random.Generator, w: float) -> tuple[list[Piece], dict[str, Any]]:
    """A rectangle whose long edge(s) are an S-curve, a wave or a row of scallops."""
    style = ("s_curve", "wave", "scallops")[int(rng.integers(3))]
    # waves repeat every 2L/(k+1), scallops every L/(k+1): at least 2.5 w either way
    L = rng.uniform(160.0 if style == "scallops" else 120.0, 300.0)
    W = rng.uniform(70.0, 200.0)
    both = bool(rng.random() < 0.5)
    edges = []
    for _ in range(2 if both else 1):
        amp = rng.uniform(0.08, 0.3) * w
        if style == "s_curve":
            k = 1
        elif style == "wave":
            k = int(rng.integers(2, min(4, max(2, int(math.floor(2 * L / (2.5 * w) - 1)))) + 1))
        else:
            k = int(rng.integers(1, min(4, max(1, int(math.floor(L / (2.5 * w) - 1)))) + 1))
        period = (2 if style != "scallops" else 1) * L / (k + 1)
        if period < 2.5 * w - 1e-9:
            raise _Reject("edge period below 2.5 w")
        edges.append((k, amp, period, float(rng.choice([-1.0, 1.0]))))
    lo = -W / 2
    hi = W / 2

    def wave(v0, k, amp, sign, forward):
        def fn(t):
            s = t if forward else 1.0 - t
            u = -L / 2 + L * s
            return np.column_stack([u, v0 + sign * amp * np.sin(math.pi * (k + 1) * s)])

        return Piece(fn, "wave")

    def scallops(v0, k, sag, forward, inward):
        n = k + 1  # k cusps between n scallops
        chord = L / n
        rho = (chord * chord / 4 + sag * sag) / (2 * sag)
        half = math.asin(chord / (2 * rho))
        out = []
        for j in range(n):
            idx = j if forward else n - 1 - j
            u_mid = -L / 2 + (idx + 0.5) * chord
            # the arc's sagitta points into the part: centre outside it
            cv = v0 + inward * (sag - rho)
            base = math.pi / 2 if inward > 0 else -math.pi / 2  # the apex direction from the centre
            if inward > 0:  # bottom edge: arc above its centre; +u is decreasing angle
                a0, a1 = (base + half, base - half) if forward else (base - half, base + half)
            else:  # top edge: arc below its centre; -u is decreasing angle
                a0, a1 = (base - half, base + half) if forward else (base + half, base - half)
            out.append(arc((u_mid, cv), rho, a0, a1))
        return out

    info = []
    # bottom edge (runs +u), right side, top edge (runs -u), left side
    k, amp, per, sign = edges[0]
    if style == "scallops":
        bottom = scallops(lo, k, amp, True, +1.0)
    else:
        bottom = [wave(lo, k, amp, sign, True)]
    info.append({"edge": "bottom", "inflections" if style != "scallops" else "cusps": k, "amplitude_mm": round(amp, 2),
                 "period_mm": round(per, 1)})
    if both:
        k2, amp2, per2, sign2 = edges[1]
        top = scallops(hi, k2, amp2, False, -1.0) if style == "scallops" else [wave(hi, k2, amp2, sign2, False)]
        info.append({"edge": "top", "inflections" if style != "scallops" else "cusps": k2,
                     "amplitude_mm": round(amp2, 2), "period_mm": round(per2, 1)})
    else:
        top = [line((L / 2, hi), (-L / 2, hi))]
    pieces = bottom + [line((L / 2, lo), (L / 2, hi))] + top + [line((-L / 2, hi), (-L / 2, lo))]
    return pieces, {"variant": style, "size_mm": [round(L, 1), round(W, 1)], "edges": info}


def _draw_holes(rng: np.random.Generator, outer: list[Piece], clearance: float = 8.0
                ) -> tuple[list[list[Piece]], list[dict[str, Any]]]:
    """0-3 round holes 10-70 mm across, ``clearance`` mm clear of the outline and each other."""
    want = int(rng.choice(4, p=[0.4, 0.3, 0.2, 0.1]))
    if want == 0:
        return [], []
    poly = dense_polygon(outer, 513)
    tree = cKDTree(poly)
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    holes: list[tuple[np.ndarray, float]] = []
    for _ in range(want):
        d = rng.uniform(10.0, 70.0)
        cand = rng.uniform(lo, hi, size=(200, 2))
        ok = inside_outline([poly], cand)
        dist, _ = tree.query(cand)
        ok &= dist >= d / 2 + clearance
        for c, r in holes:
            ok &= np.linalg.norm(cand - c[None, :], axis=1) >= r + d / 2 + clearance
        if not ok.any():
            continue
        holes.append((cand[int(np.flatnonzero(ok)[0])], d / 2))
    loops = [circle_hole(tuple(c), r) for c, r in holes]
    return loops, [{"centre_uv": [round(float(c[0]), 2), round(float(c[1]), 2)], "diameter_mm": round(2 * r, 2)}
                   for c, r in holes]


# --------------------------------------------------------------------------------------
# surfaces (local frame: F(0, 0) near the origin, z up)


def _arc_length_profile(f: Callable[[np.ndarray], np.ndarray], df: Callable[[np.ndarray], np.ndarray],
                        extent: float) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Profile z = f(x) re-parametrised by arc length s from x = 0: s → (x(s), z(s)).

    Tabulated every 0.02 mm over |x| <= extent, inverted with a monotone cubic (C1).
    """
    x = np.linspace(-extent, extent, int(2 * extent / 0.02) + 1)
    g = np.sqrt(1.0 + df(x) ** 2)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(x))])
    s -= np.interp(0.0, x, s)
    inv = PchipInterpolator(s, x, extrapolate=True)

    def prof(sv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xv = inv(sv)
        return xv, f(xv)

    return prof


def _separable(px, py) -> ParamSurface:
    """Graph z = f(x) + g(y), each profile by arc length: |F_u| = |F_v| = 1 exactly."""

    def fn(uv):
        x, zx = px(uv[:, 0])
        y, zy = py(uv[:, 1])
        return np.column_stack([x, y, zx + zy])

    return ParamSurface(fn)


def _flat_profile(s):
    return s, np.zeros_like(s)


def _draw_surface(rng: np.random.Generator, U: float, V: float) -> tuple[ParamSurface, dict[str, Any]]:
    """A surface over |u| <= U, |v| <= V (the outline's half extents, mm)."""
    kind = SURFACE_KINDS[int(rng.integers(len(SURFACE_KINDS)))]
    spec: dict[str, Any] = {"kind": kind}
    ext_u, ext_v = U + 10.0, V + 10.0
    if kind == "flat":
        tilt = math.radians(rng.uniform(0.0, 30.0)) if rng.random() < 0.6 else 0.0
        ct, st = math.cos(tilt), math.sin(tilt)
        surf = ParamSurface(lambda uv: np.column_stack([uv[:, 0] * ct, uv[:, 1], uv[:, 0] * st]))
        spec.update(tilt_deg=round(math.degrees(tilt), 2))
    elif kind == "cylinder":
        slope = math.radians(rng.uniform(20.0, MAX_SLOPE_DEG - 1.0))
        R = V / slope
        sign = 1.0 if rng.random() < 0.6 else -1.0  # crest or trough

        def fn(uv, R=R, sign=sign):
            a = uv[:, 1] / R
            return np.column_stack([uv[:, 0], R * np.sin(a), sign * (R * np.cos(a) - R)])

        surf = ParamSurface(fn)
        spec.update(variant="crest" if sign > 0 else "trough", radius_mm=round(R, 2),
                    edge_slope_deg=round(math.degrees(slope), 2))
    elif kind in ("cone", "revolution"):
        phi_max = math.radians(rng.uniform(20.0, 60.0))
        if kind == "cone":
            beta = math.radians(rng.uniform(4.0, 18.0))
            r_narrow = V / phi_max
            r0 = r_narrow + U * math.sin(beta)

            def meridian(m, r0=r0, beta=beta):
                return m * math.cos(beta), r0 - m * math.sin(beta)

            spec.update(half_angle_deg=round(math.degrees(beta), 2), mid_radius_mm=round(r0, 2))
        else:
            bend = rng.uniform(0.15, 0.45)  # meridian angle at |m| = U, radians
            rho = U / bend
            sgn = 1.0 if rng.random() < 0.5 else -1.0  # barrel (+) or waist (-)
            r_min = V / phi_max
            r0 = r_min + (rho * (1 - math.cos(bend)) if sgn > 0 else 0.0)

            def meridian(m, r0=r0, rho=rho, sgn=sgn):
                a = m / rho
                return rho * np.sin(a), r0 - sgn * rho * (1 - np.cos(a))

            spec.update(variant="barrel" if sgn > 0 else "waist", meridian_radius_mm=round(rho, 2),
                        mid_radius_mm=round(r0, 2))

        def fn(uv, meridian=meridian, r0=r0):
            x, r = meridian(uv[:, 0])
            phi = uv[:, 1] / r
            return np.column_stack([x, r * np.sin(phi), r * np.cos(phi) - r0])

        surf = ParamSurface(fn)
        spec.update(max_phi_deg=round(math.degrees(phi_max), 2))
    elif kind in ("saddle", "dome"):
        total = math.radians(rng.uniform(12.0, 55.0))
        share = rng.uniform(0.25, 0.75)
        t1, t2 = math.tan(total) * math.sqrt(share), math.tan(total) * math.sqrt(1 - share)
        Ra, Rb = U / max(t1, 1e-3), V / max(t2, 1e-3)
        if kind == "saddle":
            s1, s2, variant = 1.0, -1.0, "saddle"
        else:
            s = -1.0 if rng.random() < 0.7 else 1.0
            s1, s2, variant = s, s, ("dome" if s < 0 else "bowl")
        px = _arc_length_profile(lambda x: s1 * x * x / (2 * Ra), lambda x: s1 * x / Ra, ext_u)
        py = _arc_length_profile(lambda y: s2 * y * y / (2 * Rb), lambda y: s2 * y / Rb, ext_v)
        surf = _separable(px, py)
        spec.update(variant=variant, radii_mm=[round(Ra, 1), round(Rb, 1)],
                    corner_slope_deg=round(math.degrees(total), 2))
    elif kind == "bumps":
        lam = rng.uniform(70.0, 220.0, size=2)
        slope = np.tan(np.radians(rng.uniform(8.0, 30.0, size=2)))
        amp = slope * lam / (2 * math.pi)
        ph = rng.uniform(0, 2 * math.pi, size=2)
        k = 2 * math.pi / lam
        px = _arc_length_profile(lambda x: amp[0] * np.sin(k[0] * x + ph[0]),
                                 lambda x: amp[0] * k[0] * np.cos(k[0] * x + ph[0]), ext_u)
        if rng.random() < 0.3:  # ridges along one direction only
            py = _flat_profile
            variant = "ridges"
        else:
            py = _arc_length_profile(lambda y: amp[1] * np.sin(k[1] * y + ph[1]),
                                     lambda y: amp[1] * k[1] * np.cos(k[1] * y + ph[1]), ext_v)
            variant = "egg_crate"
        surf = _separable(px, py)
        spec.update(variant=variant, wavelength_mm=[round(float(x), 1) for x in lam],
                    amplitude_mm=[round(float(x), 2) for x in amp])
    else:  # twist: a helicoid strip about the u axis, gently tilted
        total = math.radians(rng.uniform(8.0, 35.0))
        tau = total / max(U, 1.0)
        tilt = math.radians(rng.uniform(0.0, 15.0))
        ct, st = math.cos(tilt), math.sin(tilt)

        def fn(uv, tau=tau):
            u, v = uv[:, 0], uv[:, 1]
            x, y, z = u, v * np.cos(tau * u), v * np.sin(tau * u)
            return np.column_stack([x * ct - z * st, y, x * st + z * ct])

        surf = ParamSurface(fn)
        spec.update(twist_deg_per_100mm=round(math.degrees(tau) * 100, 2), end_twist_deg=round(math.degrees(total), 2),
                    tilt_deg=round(math.degrees(tilt), 2))
    return surf, spec


# --------------------------------------------------------------------------------------
# the generator


def _domain_samples(loops, n_grid: int = 40) -> np.ndarray:
    """uv samples (N, 2) covering the domain: a grid inside plus the dense boundary."""
    polys = [dense_polygon(loop, 65) for loop in loops]
    bnd = np.vstack(polys)
    lo, hi = bnd.min(axis=0), bnd.max(axis=0)
    g = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], n_grid), np.linspace(lo[1], hi[1], n_grid)), -1).reshape(-1, 2)
    return np.vstack([bnd, g[inside_outline(polys, g)]])


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _draw_placement(rng: np.random.Generator, pts: np.ndarray, nrm: np.ndarray, batch: int = 256, rounds: int = 8):
    """(rotation about z, translation) uniform among reachable ones; pts/nrm in the local frame."""
    z_lo_local = pts[:, 2].min()
    for _ in range(rounds):
        psi = rng.uniform(0.0, 2 * math.pi, size=batch)
        rad = np.sqrt(rng.uniform(0.0, 620.0 ** 2, size=batch))
        az = rng.uniform(-math.pi, math.pi, size=batch)
        z_lo = rng.uniform(*LOWEST_Z, size=batch)
        for k in range(batch):
            R = _rot_z(psi[k])
            t = np.array([rad[k] * math.cos(az[k]), rad[k] * math.sin(az[k]), z_lo[k] - z_lo_local])
            if reach_ok(pts @ R.T + t, nrm @ R.T).all():
                return float(psi[k]), t
    raise _Reject("no reachable placement found")


def _attempt(seed: int, attempt: int, rng: np.random.Generator, w: float) -> RandomSample:
    t0 = time.perf_counter()
    outer, o_spec = _draw_outline(rng, w)
    # rotate the outline in the parameter plane (the surface's axes vs the outline), centre it
    gamma = rng.uniform(0.0, 2 * math.pi)
    poly = dense_polygon(transform_loop(outer, gamma, (0.0, 0.0)), 257)
    _, centroid = _polygon_area_centroid(poly)
    outer = transform_loop(outer, gamma, -centroid)
    holes, h_spec = _draw_holes(rng, outer)
    loops = [outer] + holes
    o_spec.update(uv_rotation_deg=round(math.degrees(gamma), 2), n_holes=len(holes), holes=h_spec)
    poly = dense_polygon(outer, 257)
    U, V = float(np.abs(poly[:, 0]).max()), float(np.abs(poly[:, 1]).max())
    surf, s_spec = _draw_surface(rng, U, V)

    uv = _domain_samples(loops)
    pts, nrm = surf.point(uv), surf.normal(uv)
    if not np.all(np.isfinite(nrm)) or nrm[:, 2].min() < math.cos(math.radians(MAX_SLOPE_DEG)):
        raise _Reject(f"{s_spec['kind']} on {o_spec['kind']}: slope over {MAX_SLOPE_DEG:g}°")
    psi, trans = _draw_placement(rng, pts, nrm)
    R = _rot_z(psi)
    local = surf

    def placed(q, local=local, R=R, trans=trans):
        return local.point(q) @ R.T + trans[None, :]

    surface = ParamSurface(placed)
    area = gauss_area(loops, surface)
    name = f"random_{seed}"
    desc = (f"random part (seed {seed}{'' if attempt == 0 else f', sub-seed {attempt}'}): {o_spec['kind']}"
            f"{' ' + str(o_spec.get('variant')) if o_spec.get('variant') else ''} outline, {len(holes)} hole(s), "
            f"{s_spec['kind']}{' ' + s_spec['variant'] if s_spec.get('variant') else ''} surface")
    try:
        part = build_part(name, desc, loops, surface, area)
    except RuntimeError as e:
        raise _Reject(f"mesh construction: {e}") from None
    n = part.normal_at(part.uv)
    if n[:, 2].min() < math.cos(math.radians(MAX_SLOPE_DEG)) - 1e-9:
        raise _Reject(f"slope over {MAX_SLOPE_DEG:g}° at a vertex")
    if not reach_ok(part.vertices, n).all():
        raise _Reject("a truth vertex is out of reach")
    mesh_area = part.mesh.get_surface_area()
    if abs(mesh_area - area) > 5e-3 * area:
        raise _Reject(f"mesh area {mesh_area:.1f} vs exact {area:.1f} mm²")
    max_slope = math.degrees(math.acos(float(np.clip(n[:, 2].min(), -1, 1))))
    s_spec["max_slope_deg"] = round(max_slope, 2)

    scan, a_spec = _draw_scan(rng, seed, part, max_slope)
    lo, hi = part.bounds()
    spec = {
        "name": name,
        "description": desc,
        "seed": seed,
        "attempt": attempt,
        "outline": o_spec,
        "surface": s_spec,
        "placement": {"x": round(float(trans[0]), 2), "y": round(float(trans[1]), 2), "z": round(float(trans[2]), 2),
                      "rotation_deg": round(math.degrees(psi), 2), "lowest_z": round(float(lo[2]), 2),
                      "highest_z": round(float(hi[2]), 2),
                      "centre_radius": round(float(math.hypot(trans[0], trans[1])), 2)},
        "scan": a_spec,
        "area_mm2": round(area, 3),
        "mesh": {"vertices": int(len(part.vertices)), "triangles": int(len(part.triangles))},
    }
    return RandomSample(seed, part, scan, spec, attempt, time.perf_counter() - t0)


def _draw_scan(rng: np.random.Generator, seed: int, part: SamplePart, max_slope: float
               ) -> tuple[ScanParams, dict[str, Any]]:
    """Scanner settings for ``part``: ~100k-250k points, artefacts as described in the module."""
    v, f = part.vertices, part.triangles
    p = v[f]
    a, b = p[:, 1, :2] - p[:, 0, :2], p[:, 2, :2] - p[:, 0, :2]
    proj = 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum()  # projected (xy) area, mm²
    table = bool(rng.random() < 0.5)
    lo, hi = part.bounds()
    # a table reaching 20-60 mm beyond the part: the part keeps a fair share of the points
    margin = round(float(rng.uniform(20.0, 60.0)), 1) if table else ScanParams.table_margin
    covered = (hi[0] - lo[0] + 2 * margin) * (hi[1] - lo[1] + 2 * margin) if table else proj
    target = rng.uniform(100_000, 250_000)
    spacing = float(np.clip(math.sqrt(covered / target), 0.3, 1.0))
    noise = float(rng.uniform(0.02, 0.1))
    outliers = float(rng.uniform(0.0, 0.003))
    n_drop = int(rng.choice(7, p=[0.15, 0.2, 0.2, 0.15, 0.1, 0.1, 0.1]))
    drops = []
    for _ in range(n_drop):
        d = float(rng.uniform(1.0, 10.0))
        if rng.random() < 0.7:  # on the part
            c = v[int(rng.integers(len(v)))]
            on = True
        else:
            c = rng.uniform(lo - 40.0, hi + 40.0)
            on = False
        drops.append((round(float(c[0]), 3), round(float(c[1]), 3), round(d, 3), on))
    steep_angle, steep_keep = 90.0, 1.0
    if max_slope > 40.0 and rng.random() < 0.7:  # a band on the steepest faces only
        steep_angle = float(rng.uniform(max(35.0, max_slope - 15.0), max_slope - 3.0))
        steep_keep = 0.0 if rng.random() < 0.4 else float(rng.uniform(0.1, 0.5))
    params = ScanParams(spacing=round(spacing, 4), noise=round(noise, 4), outlier_fraction=round(outliers, 5),
                        seed=seed, table=table, table_margin=margin, dropouts=tuple(d[:3] for d in drops),
                        steep_angle=round(steep_angle, 2), steep_keep=round(steep_keep, 3))
    spec = {"spacing": params.spacing, "noise": params.noise, "outlier_fraction": params.outlier_fraction,
            "seed": seed, "table": table, "table_margin": margin if table else None, "target_points": int(target),
            "dropouts": [{"x": x, "y": y, "diameter": d, "on_part": on} for x, y, d, on in drops],
            "steep_band": None if steep_keep >= 1.0 else {"angle_deg": params.steep_angle, "keep": params.steep_keep,
                                                          "kind": "missing" if steep_keep == 0 else "thinned"}}
    return params, spec


def random_part(seed: int, probe_width: float = PROBE_WIDTH) -> RandomSample:
    """Draw part number ``seed`` (a non-negative integer) and its scan settings; deterministic.

    ``probe_width``: the probe's scan width w (mm) that outline features are sized by.
    Returns a :class:`RandomSample`; raises NdiError for a bad seed.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise NdiError(f"random part seed {seed!r} is invalid", "give a non-negative integer, e.g. --seed 7")
    seed = int(seed)
    rejected: list[str] = []
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng(seed if attempt == 0 else [seed, attempt])
        try:
            sample = _attempt(seed, attempt, rng, probe_width)
        except _Reject as e:
            rejected.append(f"attempt {attempt}: {e}")
            continue
        sample.spec["rejected"] = rejected
        return sample
    raise NdiError(f"random part {seed}: no valid part in {MAX_ATTEMPTS} attempts", "; ".join(rejected[-3:]))
