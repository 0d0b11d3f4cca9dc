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
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import NdiError
from ..types import DEFAULT_SCAN_WIDTH
from .parts import ParamSurface, SamplePart, build_part, dense_polygon, inside_outline
from .random_outlines import Reject, draw_holes, draw_outline, gauss_area, polygon_area_centroid, transform_loop
from .random_surfaces import MAX_SLOPE_DEG, draw_surface
from .scanner import ScanParams

#: default probe scan width w (``[probe] scan_width`` of cell_default.toml), mm
PROBE_WIDTH = DEFAULT_SCAN_WIDTH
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
#: lowest point of a part above the robot base plane, mm: [min, max]
LOWEST_Z = (0.0, 120.0)
#: attempts (seed, then sub-seeds) before giving up
MAX_ATTEMPTS = 30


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


# --------------------------------------------------------------------------------------
# outlines (parameter plane, mm, counter-clockwise outer loop)


# --------------------------------------------------------------------------------------
# surfaces (local frame: F(0, 0) near the origin, z up)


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
    raise Reject("no reachable placement found")


def _attempt(seed: int, attempt: int, rng: np.random.Generator, w: float) -> RandomSample:
    t0 = time.perf_counter()
    outer, o_spec = draw_outline(rng, w)
    # rotate the outline in the parameter plane (the surface's axes vs the outline), centre it
    gamma = rng.uniform(0.0, 2 * math.pi)
    poly = dense_polygon(transform_loop(outer, gamma, (0.0, 0.0)), 257)
    _, centroid = polygon_area_centroid(poly)
    outer = transform_loop(outer, gamma, -centroid)
    holes, h_spec = draw_holes(rng, outer)
    loops = [outer] + holes
    o_spec.update(uv_rotation_deg=round(math.degrees(gamma), 2), n_holes=len(holes), holes=h_spec)
    poly = dense_polygon(outer, 257)
    U, V = float(np.abs(poly[:, 0]).max()), float(np.abs(poly[:, 1]).max())
    surf, s_spec = draw_surface(rng, U, V)

    uv = _domain_samples(loops)
    pts, nrm = surf.point(uv), surf.normal(uv)
    if not np.all(np.isfinite(nrm)) or nrm[:, 2].min() < math.cos(math.radians(MAX_SLOPE_DEG)):
        raise Reject(f"{s_spec['kind']} on {o_spec['kind']}: slope over {MAX_SLOPE_DEG:g}°")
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
        raise Reject(f"mesh construction: {e}") from None
    n = part.normal_at(part.uv)
    if n[:, 2].min() < math.cos(math.radians(MAX_SLOPE_DEG)) - 1e-9:
        raise Reject(f"slope over {MAX_SLOPE_DEG:g}° at a vertex")
    if not reach_ok(part.vertices, n).all():
        raise Reject("a truth vertex is out of reach")
    mesh_area = part.mesh.get_surface_area()
    if abs(mesh_area - area) > 5e-3 * area:
        raise Reject(f"mesh area {mesh_area:.1f} vs exact {area:.1f} mm²")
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


def random_part(seed: int, scan_width: float = PROBE_WIDTH) -> RandomSample:
    """Draw part number ``seed`` (a non-negative integer) and its scan settings; deterministic.

    ``scan_width``: the probe's scan width w (mm) that outline features are sized by.
    Returns a :class:`RandomSample`; raises NdiError for a bad seed.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise NdiError(f"random part seed {seed!r} is invalid", "give a non-negative integer, e.g. --seed 7")
    seed = int(seed)
    rejected: list[str] = []
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng(seed if attempt == 0 else [seed, attempt])
        try:
            sample = _attempt(seed, attempt, rng, scan_width)
        except Reject as e:
            rejected.append(f"attempt {attempt}: {e}")
            continue
        sample.spec["rejected"] = rejected
        return sample
    raise NdiError(f"random part {seed}: no valid part in {MAX_ATTEMPTS} attempts", "; ".join(rejected[-3:]))
