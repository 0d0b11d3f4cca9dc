"""Generated parts of the cases the robot and the cell must shape a plan for (issue 28):
a taper near the wrist singularity, a holed cylinder patch whose near rim folds the
arm, a dome and a shell at the edge of the reach, a wavy strip on a fixture bar, a
plate with a locating post in its hole, a generated part held by two clamps. Each
family is drawn with its own seed (sizes, placement and lean in ranges), so a test or
a benchmark can take as many draws as it likes. Units mm, robot base frame.
"""

from __future__ import annotations

import math

import numpy as np

from .parts import ParamSurface, build_part, circle_hole, line, rounded_rectangle
from .random_parts import random_part
from .scanner import ScanParams

FAMILIES = ("taper", "cylinder", "dome", "shell", "strip_bar", "plate_post", "clamped")


def _cap(name: str, diameter: float, x: float, rng, spacing: float) -> tuple:
    R = float(rng.uniform(1.3, 1.8)) * diameter          # sphere radius: sag 7-10 % of the span
    top = float(rng.uniform(50.0, 70.0))
    y = float(rng.uniform(-30.0, 30.0))
    surf = ParamSurface(lambda uv: np.column_stack([x + uv[:, 0], y + uv[:, 1],
                                                    top - (uv[:, 0] ** 2 + uv[:, 1] ** 2) / (2.0 * R)]))
    r = diameter / 2.0
    part = build_part(name, f"{diameter:g} mm spherical cap, sphere radius {R:.0f} mm, at ({x:.0f}, {y:.0f}) mm",
                      [rounded_rectangle(diameter, diameter, r - 0.5)], surf, math.pi * r * r)
    return part, ScanParams(spacing=spacing, seed=int(rng.integers(1 << 30)))


def make_case(family: str, draw: int, spacing: float = 1.0):
    """(SamplePart, ScanParams) of one draw of a family, scanned at ``spacing`` mm (the
    clamped family: the generated part's own scan settings)."""
    rng = np.random.default_rng([FAMILIES.index(family), draw])
    if family == "taper":
        L, wide, narrow = rng.uniform(200, 260), rng.uniform(170, 220), rng.uniform(60, 90)
        tilt = math.radians(rng.uniform(6.0, 10.0))
        cx = rng.uniform(300.0, 350.0)
        origin = np.array([cx - 0.5 * L * math.cos(tilt), rng.uniform(-20, 20), 30.0])
        e1 = np.array([math.cos(tilt), 0.0, math.sin(tilt)])
        surf = ParamSurface(lambda uv: origin[None, :] + uv[:, :1] * e1[None, :] + uv[:, 1:2] * np.array([[0, 1.0, 0]]))
        loop = [line((0, -wide / 2), (L, -narrow / 2)), line((L, -narrow / 2), (L, narrow / 2)),
                line((L, narrow / 2), (0, wide / 2)), line((0, wide / 2), (0, -wide / 2))]
        part = build_part("taper", f"taper {L:.0f} mm, {wide:.0f} → {narrow:.0f} mm, {math.degrees(tilt):.1f}°, "
                          f"centre x {cx:.0f} mm", [loop], surf, 0.5 * (wide + narrow) * L)
        return part, ScanParams(spacing=spacing, seed=draw)
    if family == "cylinder":
        R, cx = rng.uniform(110.0, 160.0), rng.uniform(330.0, 350.0)
        W, H, z0 = rng.uniform(180.0, 220.0), rng.uniform(140.0, 180.0), rng.uniform(40.0, 60.0)
        surf = ParamSurface(lambda uv: np.column_stack([cx + R * np.sin(uv[:, 0] / R), uv[:, 1],
                                                        z0 + R * (np.cos(uv[:, 0] / R) - 1.0)]))
        hole = (rng.uniform(-30, 30), rng.uniform(-30, 30))
        part = build_part("cylinder", f"cylinder patch R {R:.0f} mm, {W:.0f} × {H:.0f} mm, 30 mm hole, x {cx:.0f} mm",
                          [rounded_rectangle(W, H, 10.0), circle_hole(hole, 15.0)], surf, W * H - math.pi * 225.0)
        return part, ScanParams(spacing=spacing, seed=draw)
    if family == "dome":
        return _cap("dome", 180.0, float(rng.uniform(330.0, 350.0)), rng, spacing)
    if family == "shell":
        return _cap("shell", 230.0, float(rng.uniform(360.0, 370.0)), rng, spacing)
    if family == "strip_bar":
        L, W, amp, wl = rng.uniform(260, 320), rng.uniform(50, 70), rng.uniform(3, 6), rng.uniform(120, 180)
        cx, cy, z0 = rng.uniform(320, 360), rng.uniform(-60, 60), rng.uniform(40, 60)
        ang = math.radians(rng.uniform(60, 120))
        c, s = math.cos(ang), math.sin(ang)
        surf = ParamSurface(lambda uv: np.column_stack([cx + c * uv[:, 0] - s * uv[:, 1], cy + s * uv[:, 0] + c * uv[:, 1],
                                                        z0 + amp * np.sin(2 * math.pi * uv[:, 0] / wl)]))
        part = build_part("strip_bar", f"wavy strip {L:.0f} × {W:.0f} mm, ±{amp:.0f} mm, on a fixture bar",
                          [rounded_rectangle(L, W, 5.0)], surf, L * W)
        return part, ScanParams(spacing=spacing, seed=draw, table=True)
    if family == "plate_post":
        W, H = rng.uniform(180, 240), rng.uniform(140, 180)
        cx, cy, z0 = rng.uniform(330, 370), rng.uniform(-40, 40), rng.uniform(30, 45)
        hx, hy = rng.uniform(-0.2, 0.2) * W, rng.uniform(-0.2, 0.2) * H
        surf = ParamSurface(lambda uv: np.column_stack([cx + uv[:, 0], cy + uv[:, 1], np.full(len(uv), z0)]))
        part = build_part("plate_post", f"plate {W:.0f} × {H:.0f} mm, 25 mm hole, 100 mm post in it",
                          [rounded_rectangle(W, H, 8.0), circle_hole((hx, hy), 12.5)], surf,
                          W * H - math.pi * 12.5 ** 2)
        px, py = cx + hx, cy + hy
        post = (px - 10.0, py - 10.0, z0 - 20.0, px + 10.0, py + 10.0, z0 + 100.0)
        return part, ScanParams(spacing=spacing, seed=draw, table=True, fixtures=(post,))
    if family == "clamped":
        rs = random_part(1000 + draw)
        lo, hi = rs.part.bounds()
        long_axis = 0 if hi[0] - lo[0] >= hi[1] - lo[1] else 1
        clamps = []
        for side in (0, 1):
            at = float(rng.uniform(0.3, 0.7))
            c = np.empty(2)
            c[long_axis] = lo[long_axis] + at * (hi[long_axis] - lo[long_axis])
            edge = lo[1 - long_axis] if side == 0 else hi[1 - long_axis]
            c[1 - long_axis] = edge + (-8.0 if side == 0 else 8.0)
            clamps.append((c[0] - 12.0, c[1] - 12.0, lo[2] - 30.0, c[0] + 12.0, c[1] + 12.0, hi[2] + 25.0))
        scan = ScanParams(**{**rs.scan.__dict__, "table": True, "fixtures": tuple(clamps)})
        return rs.part, scan
    raise ValueError(family)


