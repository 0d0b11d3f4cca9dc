"""Random surfaces of generated parts (flat, cylinder, cone, revolution, saddle, dome,
bumps, twist) as parametric surfaces over the outline's plane, drawn from a seeded
generator. Units mm."""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np
from scipy.interpolate import PchipInterpolator

from .parts import ParamSurface

#: steepest surface slope allowed (normal from +z), degrees
MAX_SLOPE_DEG = 70.0
SURFACE_KINDS = ("flat", "cylinder", "cone", "revolution", "saddle", "dome", "bumps", "twist")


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


def _flat(rng: np.random.Generator, kind: str, U: float, V: float, ext_u: float, ext_v: float,
          spec: dict[str, Any]) -> ParamSurface:
    """A plane, tilted about v (``spec`` gets its figures)."""
    tilt = math.radians(rng.uniform(0.0, 30.0)) if rng.random() < 0.6 else 0.0
    ct, st = math.cos(tilt), math.sin(tilt)
    surf = ParamSurface(lambda uv: np.column_stack([uv[:, 0] * ct, uv[:, 1], uv[:, 0] * st]))
    spec.update(tilt_deg=round(math.degrees(tilt), 2))
    return surf


def _cylinder(rng: np.random.Generator, kind: str, U: float, V: float, ext_u: float, ext_v: float,
              spec: dict[str, Any]) -> ParamSurface:
    """A cylinder along u: a crest or a trough (``spec`` gets its figures)."""
    slope = math.radians(rng.uniform(20.0, MAX_SLOPE_DEG - 1.0))
    R = V / slope
    sign = 1.0 if rng.random() < 0.6 else -1.0  # crest or trough

    def fn(uv, R=R, sign=sign):
        a = uv[:, 1] / R
        return np.column_stack([uv[:, 0], R * np.sin(a), sign * (R * np.cos(a) - R)])

    surf = ParamSurface(fn)
    spec.update(variant="crest" if sign > 0 else "trough", radius_mm=round(R, 2),
                edge_slope_deg=round(math.degrees(slope), 2))
    return surf


def _revolved(rng: np.random.Generator, kind: str, U: float, V: float, ext_u: float, ext_v: float,
              spec: dict[str, Any]) -> ParamSurface:
    """A cone or a surface of revolution about u: barrel or waist (``spec`` gets its figures)."""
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
    return surf


def _quadric(rng: np.random.Generator, kind: str, U: float, V: float, ext_u: float, ext_v: float,
             spec: dict[str, Any]) -> ParamSurface:
    """A saddle, a dome or a bowl (separable arc-length profiles) (``spec`` gets its figures)."""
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
    return surf


def _bumps(rng: np.random.Generator, kind: str, U: float, V: float, ext_u: float, ext_v: float,
           spec: dict[str, Any]) -> ParamSurface:
    """Bumps: ridges or an egg crate (``spec`` gets its figures)."""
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
    return surf


def _twist(rng: np.random.Generator, kind: str, U: float, V: float, ext_u: float, ext_v: float,
           spec: dict[str, Any]) -> ParamSurface:
    """A helicoid strip about u, gently tilted (``spec`` gets its figures)."""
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
    return surf


def draw_surface(rng: np.random.Generator, U: float, V: float) -> tuple[ParamSurface, dict[str, Any]]:
    """A surface over |u| <= U, |v| <= V (the outline's half extents, mm)."""
    kind = SURFACE_KINDS[int(rng.integers(len(SURFACE_KINDS)))]
    spec: dict[str, Any] = {"kind": kind}
    ext_u, ext_v = U + 10.0, V + 10.0
    make = {"flat": _flat, "cylinder": _cylinder, "cone": _revolved, "revolution": _revolved, "saddle": _quadric,
            "dome": _quadric, "bumps": _bumps, "twist": _twist}[kind]
    return make(rng, kind, U, V, ext_u, ext_v, spec), spec
