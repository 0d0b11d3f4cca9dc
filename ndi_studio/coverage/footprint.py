"""The probe footprint: does the water column hold, and what does it inspect.

Frames and units: a pose is an origin ``p`` (mm, on the part surface) and a rotation
``R`` whose columns are the pose's x (travel), y (= z × x) and z (the probe axis,
pointing out of the part towards the probe), all in the plan's (robot base) frame.
The footprint is the w × b rectangle in the pose x-y plane centred on ``p``:
|x| ≤ b/2 along the travel, |y| ≤ w/2 across it (w = scan_width, b = breadth).

1. :func:`column_holds` — the water column holds at a pose only if at least 95 % of
   the footprint, sampled on a 1 mm grid with both ends included (ceil(b)+1 by
   ceil(w)+1 points, evenly spaced), has the surface within ±4 mm along the probe
   axis (a ray from 30 mm above the grid point along −z hits within 30 ± 4 mm), AND
   the probe axis is within 5° of the normal of the triangle closest to ``p``.
2. :func:`inspected_by` — where it holds, a triangle is inspected if its centroid is
   in the footprint box (|x| ≤ b/2, |y| ≤ w/2, |z| ≤ 4 mm in the pose frame) and its
   normal is within 20° of the probe axis.

Triangle normals are taken as *undirected* by default (``two_sided``): the winding of
a scanned mesh is arbitrary, and the pose's z already says which side the probe is
on. Set ``ModelConstants(two_sided=False)`` to require the mesh normal itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from ..types import ProbeSpec
from .surface import SurfaceModel

# numerical slack on the model's inclusive bounds (mm, and on cosines); far below any
# physical meaning, it only keeps points exactly on a bound from flipping on rounding
EPS_MM = 1e-6
EPS_COS = 1e-12


@dataclass(frozen=True)
class ModelConstants:
    """The numbers of the coverage model (shared/coverage-model.md). Do not change them
    to report figures; they are named here so tests and studies can refer to them.

    sample_step_mm: spacing of sweep positions along a move.
    grid_step_mm: spacing of the footprint ray grid.
    hold_fraction: share of the footprint grid that must find the surface.
    column_tol_mm: ± band around the footprint plane where the surface must be.
    ray_start_mm: rays start this far above the footprint plane.
    hold_angle_deg: max angle between the probe axis and the normal under the pose.
    inspect_angle_deg: max angle between the probe axis and an inspected triangle's normal.
    box_half_height_mm: |z| bound of the inspected box in the pose frame.
    two_sided: treat triangle normals as undirected (see module docstring).
    ray_batch: rays per RaycastingScene call (memory/speed only, no effect on results).
    """

    sample_step_mm: float = 1.0
    grid_step_mm: float = 1.0
    hold_fraction: float = 0.95
    column_tol_mm: float = 4.0
    ray_start_mm: float = 30.0
    hold_angle_deg: float = 5.0
    inspect_angle_deg: float = 20.0
    box_half_height_mm: float = 4.0
    two_sided: bool = True
    ray_batch: int = 400_000


@dataclass
class HoldResult:
    """Water-column test at P poses: holds (P,) bool; fraction (P,) share of the
    footprint grid on the part; axis_angle_deg (P,) angle between the probe axis and
    the normal of the triangle closest to the pose origin; closest_triangle (P,) its
    index; rays (int) rays cast."""

    holds: np.ndarray
    fraction: np.ndarray
    axis_angle_deg: np.ndarray
    closest_triangle: np.ndarray
    rays: int


def footprint_grid(probe: ProbeSpec, step: float = 1.0) -> np.ndarray:
    """(G, 2) footprint grid (x along the travel, y across), mm, both ends included.

    ceil(b/step)+1 points from −b/2 to b/2 and ceil(w/step)+1 from −w/2 to w/2,
    evenly spaced; x varies fastest. For w = 32, b = 10: 11 × 33 = 363 points.
    """
    nx = int(math.ceil(probe.breadth / step - 1e-9)) + 1
    ny = int(math.ceil(probe.scan_width / step - 1e-9)) + 1
    gx = np.linspace(-probe.breadth / 2, probe.breadth / 2, nx)
    gy = np.linspace(-probe.scan_width / 2, probe.scan_width / 2, ny)
    yy, xx = np.meshgrid(gy, gx, indexing="ij")
    return np.stack([xx.ravel(), yy.ravel()], axis=1)


def _cos_between(normals: np.ndarray, axes: np.ndarray, two_sided: bool) -> np.ndarray:
    c = np.einsum("ij,ij->i", normals, axes)
    return np.abs(c) if two_sided else c


def _rotated(R: np.ndarray, local: np.ndarray) -> np.ndarray:
    """(P, G, 3): R_p · local_g for P rotations (P, 3, 3) and G points (G, 3), written
    out per component (3× faster than ``einsum("pij,gj->pgi")`` for a footprint grid)."""
    out = np.empty((len(R), len(local), 3))
    for i in range(3):
        out[:, :, i] = (R[:, None, i, 0] * local[None, :, 0] + R[:, None, i, 1] * local[None, :, 1]
                        + R[:, None, i, 2] * local[None, :, 2])
    return out


def column_holds(surface: SurfaceModel, points: np.ndarray, rotations: np.ndarray,
                 probe: ProbeSpec, constants: ModelConstants | None = None) -> HoldResult:
    """Water-column test (step 1 of the model) at P poses, vectorised."""
    c = constants or ModelConstants()
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    rotations = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    P = len(points)
    grid = footprint_grid(probe, c.grid_step_mm)
    G = len(grid)
    if P == 0:
        e = np.zeros(0)
        return HoldResult(np.zeros(0, bool), e, e, np.zeros(0, np.int64), 0)
    # normal under the pose origin: the closest triangle's
    cp = surface.scene.compute_closest_points(o3d.core.Tensor(points.astype(np.float32)))
    prim = cp["primitive_ids"].numpy().astype(np.int64)
    tri = surface.scene_to_triangle[prim]
    z = rotations[:, :, 2]
    cosang = np.clip(_cos_between(surface.normals[tri], z, c.two_sided), -1.0, 1.0)
    angle = np.degrees(np.arccos(cosang))
    angle_ok = cosang >= math.cos(math.radians(c.hold_angle_deg)) - EPS_COS
    # footprint rays: from 30 mm above each grid point along −z of the pose
    on_count = np.zeros(P, dtype=np.int64)
    per = max(1, c.ray_batch // G)
    lo_t = c.ray_start_mm - c.column_tol_mm - EPS_MM
    hi_t = c.ray_start_mm + c.column_tol_mm + EPS_MM
    local = np.concatenate([grid, np.full((G, 1), c.ray_start_mm)], axis=1)  # (G, 3)
    for s in range(0, P, per):
        R = rotations[s:s + per]
        o = points[s:s + per, None, :] + _rotated(R, local)
        d = np.broadcast_to(-R[:, None, :, 2], o.shape)
        rays = np.concatenate([o, d], axis=2).reshape(-1, 6).astype(np.float32)
        hit = surface.scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
        on = (hit >= lo_t) & (hit <= hi_t)  # inf (miss) is never on
        on_count[s:s + per] = on.reshape(-1, G).sum(axis=1)
    fraction = on_count / G
    frac_ok = on_count >= c.hold_fraction * G - 1e-9
    return HoldResult(frac_ok & angle_ok, fraction, angle, tri, P * G)


def _chunks(points: np.ndarray, most: int, travel: float) -> list[slice]:
    """Consecutive runs of at most ``most`` poses that travel at most ``travel`` mm along
    the path through them: a chunk's poses see mostly the same triangles, and what one
    chunk inspects is not looked at again by the next (a dense pass, 0.1 mm between
    positions, would otherwise test every triangle under a hundred poses at once)."""
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(step)]
    key = np.floor(s / max(travel, 1e-9)).astype(np.int64)
    cut = np.flatnonzero(np.diff(key)) + 1
    out = []
    for a, b in zip(np.r_[0, cut], np.r_[cut, len(points)]):
        out += [slice(int(k), int(min(k + most, b))) for k in range(int(a), int(b), most)]
    return out


def inspected_by(surface: SurfaceModel, points: np.ndarray, rotations: np.ndarray,
                 probe: ProbeSpec, constants: ModelConstants | None = None,
                 chunk: int = 64) -> np.ndarray:
    """(T,) bool: triangles inspected from at least one of the given poses (step 2).

    The caller passes only poses where the column holds. Candidates come from a
    cKDTree ball query (a chunk of nearby poses at once, holding each pose's ball of
    the footprint box's half-diagonal); the box and angle tests are exact, in the pose
    frame, per pose and candidate.
    """
    c = constants or ModelConstants()
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    rotations = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    T = surface.n_triangles
    mask = np.zeros(T, dtype=bool)
    if len(points) == 0:
        return mask
    hx, hy, hz = probe.breadth / 2 + EPS_MM, probe.scan_width / 2 + EPS_MM, c.box_half_height_mm + EPS_MM
    radius = math.sqrt(hx * hx + hy * hy + hz * hz) + EPS_MM
    cos_min = math.cos(math.radians(c.inspect_angle_deg)) - EPS_COS
    half = (hx, hy, hz)
    for sl in _chunks(points, chunk, hx):
        P, R = points[sl], rotations[sl]
        # one ball around the chunk holds every pose's ball; of it only the triangles
        # not yet inspected are tested, against each pose of the chunk
        centre = P.mean(axis=0)
        reach = radius + float(np.linalg.norm(P - centre, axis=1).max()) + EPS_MM
        tri = np.asarray(surface.tree.query_ball_point(centre, reach, return_sorted=True), dtype=np.int64)
        tri = tri[~mask[tri]]
        if len(tri) == 0:
            continue
        rel = [surface.centroids[tri, j][None, :] - P[:, j, None] for j in range(3)]   # (n_p, n_f) each
        ok = np.ones((len(P), len(tri)), dtype=bool)
        for i in range(3):  # Rᵀ (c − p), axis i of the pose frame
            loc = rel[0] * R[:, 0, i, None] + rel[1] * R[:, 1, i, None] + rel[2] * R[:, 2, i, None]
            ok &= np.abs(loc) <= half[i]
        n = surface.normals[tri]
        cos = n[None, :, 0] * R[:, 0, 2, None] + n[None, :, 1] * R[:, 1, 2, None] + n[None, :, 2] * R[:, 2, 2, None]
        ok &= (np.abs(cos) if c.two_sided else cos) >= cos_min
        mask[tri[ok.any(axis=0)]] = True
    return mask
