"""Random outlines of generated parts: filleted polygons, tapers, inner corners,
inflected edges, strips, and holes kept clear of the outline; each drawn from a seeded
generator and refused (:class:`Reject`) when it is not a part a probe of width w can
follow. Units mm."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from scipy.spatial import cKDTree

from .parts import ParamSurface, Piece, arc, circle_hole, dense_polygon, inside_outline, line

#: shortest corner fillet arc, mm (a shorter one is left a sharp corner)
_MIN_FILLET_ARC = 3.0
OUTLINE_KINDS = ("rounded_polygon", "taper", "inner_corner", "inflected_edge", "strip")


class Reject(Exception):
    """A drawn combination failed a check; redraw with the next sub-seed."""


def filleted_polygon(vertices: Sequence[Sequence[float]], radii: Sequence[float]) -> list[Piece]:
    """A closed loop through ``vertices`` (K, 2) with each corner rounded by a circular arc.

    ``radii[k]`` (mm in the parameter plane, 0 = sharp) is the fillet at vertex k; convex
    and reflex corners alike (the arc is tangent to both edges). Counter-clockwise
    vertices give a counter-clockwise loop. Raises Reject if fillets do not fit.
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
        raise Reject("corner fillets do not fit the edges")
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


def polygon_area_centroid(P: np.ndarray) -> tuple[float, np.ndarray]:
    x, y = P[:, 0], P[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    a = 0.5 * cr.sum()
    return float(a), np.array([((x + xn) * cr).sum(), ((y + yn) * cr).sum()]) / (6.0 * a)


def draw_outline(rng: np.random.Generator, w: float) -> tuple[list[Piece], dict[str, Any]]:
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
        raise Reject("polygon corner too sharp")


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
            raise Reject("edge period below 2.5 w")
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


def draw_holes(rng: np.random.Generator, outer: list[Piece], clearance: float = 8.0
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
