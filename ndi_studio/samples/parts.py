"""Sample parts with exactly known true surfaces: the project's test and benchmark set.

Every part is an analytic surface ``F(u, v)`` over a planar parameter domain ``D``
bounded by analytic loops (straight lines, circular arcs, smooth curves). The
parameters are chosen so that ``F`` is close to an isometry (``u`` and ``v`` are
roughly millimetres along the surface), so a ~1 mm triangulation of ``D`` maps to
~1 mm triangles in 3-D.

Construction of the true mesh (:func:`_triangulate`):

1. each boundary piece is sampled at equal **3-D** arc length, ~``h`` apart, with every
   piece end (corner) a vertex, by evaluating the analytic piece, so boundary vertices
   lie exactly on the analytic outline;
2. interior points lie on a hexagonal grid of spacing ``h`` in ``D``, kept at least
   ``0.6 h`` away from the boundary;
3. scipy Delaunay triangulates all points; triangles whose centroid is outside ``D``
   (or in a hole) are dropped; every boundary segment must come out as a mesh edge
   used by one triangle (checked);
4. interior vertices get a few steps of Laplacian smoothing in ``D`` (the boundary
   stays exact) and are mapped to 3-D; triangles are oriented so normals point up.

Units: millimetres. Frame: the ABB IRB-120 base frame (origin at the robot base, z up,
x forward). Every part faces up (surface normal z component > 0 everywhere) and is
placed inside the robot's reach for a probe whose wrist centre sits ~232 mm above the
surface along its normal (see ``tests/test_samples.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from types import MappingProxyType
from typing import Callable, Mapping, Sequence

import numpy as np
import open3d as o3d
from matplotlib.path import Path as _MplPath
from scipy.interpolate import PchipInterpolator
from scipy.spatial import Delaunay, cKDTree

from ..errors import NdiError
from . import PART_NAMES  # noqa: F401 (the names live in the package, light for the command line)

#: target edge length of the true meshes, mm
EDGE_LENGTH = 1.0
#: spacing of the exposed analytic boundary polylines, mm (3-D arc length)
BOUNDARY_SPACING = 0.2
#: step of the central differences that give the surface normal from F, parameter mm
_FD_STEP = 1e-4

Map = Callable[[np.ndarray], np.ndarray]  # (N, 2) uv -> (N, 3) xyz, mm


# --------------------------------------------------------------------------------------
# analytic outline pieces in the parameter plane


@dataclass(frozen=True)
class Piece:
    """One analytic piece of a boundary loop: ``fn(t)`` for t in [0, 1] → (N, 2) uv."""

    fn: Callable[[np.ndarray], np.ndarray]
    kind: str = "curve"

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return np.asarray(self.fn(np.asarray(t, dtype=float)), dtype=float).reshape(-1, 2)


def line(p0: Sequence[float], p1: Sequence[float]) -> Piece:
    a, b = np.asarray(p0, float), np.asarray(p1, float)
    return Piece(lambda t: a[None, :] + t[:, None] * (b - a)[None, :], "line")


def arc(centre: Sequence[float], radius: float, a0: float, a1: float) -> Piece:
    """Circular arc from angle a0 to a1 (radians; a1 < a0 runs clockwise)."""
    c = np.asarray(centre, float)

    def fn(t: np.ndarray) -> np.ndarray:
        a = a0 + t * (a1 - a0)
        return np.column_stack([c[0] + radius * np.cos(a), c[1] + radius * np.sin(a)])

    return Piece(fn, "arc")


def rounded_rectangle(width: float, height: float, radius: float, centre=(0.0, 0.0)) -> list[Piece]:
    """Counter-clockwise rounded rectangle (u across ``width``, v across ``height``)."""
    cx, cy = centre
    w, h, r = width / 2.0, height / 2.0, radius
    if r <= 0:
        pts = [(cx - w, cy - h), (cx + w, cy - h), (cx + w, cy + h), (cx - w, cy + h)]
        return [line(pts[i], pts[(i + 1) % 4]) for i in range(4)]
    hp = math.pi / 2
    return [
        line((cx - w + r, cy - h), (cx + w - r, cy - h)),
        arc((cx + w - r, cy - h + r), r, -hp, 0.0),
        line((cx + w, cy - h + r), (cx + w, cy + h - r)),
        arc((cx + w - r, cy + h - r), r, 0.0, hp),
        line((cx + w - r, cy + h), (cx - w + r, cy + h)),
        arc((cx - w + r, cy + h - r), r, hp, 2 * hp),
        line((cx - w, cy + h - r), (cx - w, cy - h + r)),
        arc((cx - w + r, cy - h + r), r, 2 * hp, 3 * hp),
    ]


def circle_hole(centre: Sequence[float], radius: float) -> list[Piece]:
    """A clockwise circle (a hole loop), in four quarter arcs."""
    hp = math.pi / 2
    return [arc(centre, radius, -k * hp, -(k + 1) * hp) for k in range(4)]


# --------------------------------------------------------------------------------------
# the analytic surface


@dataclass(frozen=True)
class ParamSurface:
    """An analytic surface ``point(uv) -> xyz`` (mm), orientation-preserving (up)."""

    point_fn: Map

    def point(self, uv: np.ndarray) -> np.ndarray:
        uv = np.atleast_2d(np.asarray(uv, dtype=float))
        return np.asarray(self.point_fn(uv), dtype=float).reshape(-1, 3)

    def jacobian(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dF/du, dF/dv), each (N, 3), by central differences (error ~1e-9)."""
        uv = np.atleast_2d(np.asarray(uv, dtype=float))
        du = np.array([_FD_STEP, 0.0])
        dv = np.array([0.0, _FD_STEP])
        fu = (self.point(uv + du) - self.point(uv - du)) / (2 * _FD_STEP)
        fv = (self.point(uv + dv) - self.point(uv - dv)) / (2 * _FD_STEP)
        return fu, fv

    def normal(self, uv: np.ndarray) -> np.ndarray:
        """Unit surface normal (N, 3) of the analytic surface, pointing up/out."""
        fu, fv = self.jacobian(uv)
        n = np.cross(fu, fv)
        return n / np.linalg.norm(n, axis=1, keepdims=True)


# --------------------------------------------------------------------------------------
# the part


@dataclass(eq=False)
class SamplePart:
    """A sample part with an exactly known true surface.

    ``mesh``: the true surface as a ~1 mm triangle mesh (vertex normals = analytic
    normals, triangles oriented up). ``boundary``: the analytic boundary as closed
    polylines (M, 3), sampled every ``BOUNDARY_SPACING`` mm of arc length, the last
    point joining the first (not repeated); outer loop first (counter-clockwise seen
    from above), then hole loops (clockwise). ``area``: the exact (analytic or
    Gauss-Legendre) surface area, mm². ``uv``: parameter coordinates of the mesh
    vertices. All coordinates mm, IRB-120 base frame.
    """

    name: str
    description: str
    mesh: o3d.geometry.TriangleMesh
    boundary: list[np.ndarray]
    area: float
    uv: np.ndarray
    surface: ParamSurface
    loops: tuple[tuple[Piece, ...], ...]
    build_seconds: float = 0.0

    @property
    def n_holes(self) -> int:
        """Number of holes; the mesh boundary has ``n_holes + 1`` closed loops."""
        return len(self.loops) - 1

    @property
    def vertices(self) -> np.ndarray:
        return np.asarray(self.mesh.vertices)

    @property
    def triangles(self) -> np.ndarray:
        return np.asarray(self.mesh.triangles)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(min xyz, max xyz) of the true surface, mm."""
        v = self.vertices
        return v.min(axis=0), v.max(axis=0)

    def point_at(self, uv: np.ndarray) -> np.ndarray:
        return self.surface.point(uv)

    def normal_at(self, uv: np.ndarray) -> np.ndarray:
        """Analytic unit normal (N, 3) at parameter points ``uv`` (N, 2)."""
        return self.surface.normal(uv)

    def vertex_normals(self) -> np.ndarray:
        return np.asarray(self.mesh.vertex_normals)

    def boundary_distance(self, points: np.ndarray) -> np.ndarray:
        """3-D distance (mm) from ``points`` (N, 3) to the analytic boundary curves.

        Nearest of a dense (0.05 mm) sampling of every analytic piece, refined by a
        golden-section search on the piece parameter: exact to ~1e-9 mm for points on
        or near the boundary (an upper bound further away).
        """
        return _boundary_distance(self.loops, self.surface, np.asarray(points, float))


# --------------------------------------------------------------------------------------
# construction helpers


def _sample_piece(piece: Piece, surface: ParamSurface, spacing: float, n_dense: int = 4097,
                  at_most: bool = False) -> np.ndarray:
    """Parameters t (n+1,) splitting the piece into n equal 3-D arc lengths.

    n = round(length / spacing), or with ``at_most`` ceil(length / spacing) so that no
    step exceeds ``spacing``; arc length from a dense chord sum (n_dense samples).
    """
    t = np.linspace(0.0, 1.0, n_dense)
    xyz = surface.point(piece(t))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))])
    ratio = s[-1] / spacing
    n = max(1, int(math.ceil(ratio - 1e-9) if at_most else round(ratio)))
    ts = np.interp(np.linspace(0.0, s[-1], n + 1), s, t)
    ts[0], ts[-1] = 0.0, 1.0
    return ts


def _sample_loop(loop: Sequence[Piece], surface: ParamSurface, spacing: float, at_most: bool = False) -> np.ndarray:
    """uv samples (M, 2) of a closed loop, piece ends included, last point not repeated."""
    return np.vstack([piece(_sample_piece(piece, surface, spacing, at_most=at_most)[:-1]) for piece in loop])


def dense_polygon(loop: Sequence[Piece], n_per_piece: int = 2049) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n_per_piece)[:-1]
    return np.vstack([p(t) for p in loop])


def inside_outline(polygons: Sequence[np.ndarray], uv: np.ndarray) -> np.ndarray:
    """True where uv lies inside the outer polygon and outside every hole polygon."""
    inside = _MplPath(polygons[0]).contains_points(uv)
    for hole in polygons[1:]:
        inside &= ~_MplPath(hole).contains_points(uv)
    return inside


def _triangulate(loops, surface: ParamSurface, h: float = EDGE_LENGTH, keep_away: float = 0.6,
                 smooth_iters: int = 3):
    """uv (V, 2), triangles (T, 3) counter-clockwise in (u, v), and the boundary vertex count.

    The first ``nb`` vertices are the boundary samples, loop by loop, in loop order.
    """
    bnd = [_sample_loop(loop, surface, h) for loop in loops]
    nb = sum(len(b) for b in bnd)
    bnd_uv = np.vstack(bnd)
    # interior hexagonal grid
    lo, hi = bnd_uv.min(axis=0), bnd_uv.max(axis=0)
    dy = h * math.sqrt(3.0) / 2.0
    rows = np.arange(lo[1] + dy / 2, hi[1], dy)
    cols = np.arange(lo[0], hi[0] + h, h)
    gu = cols[None, :] + 0.5 * h * (np.arange(len(rows)) % 2)[:, None]
    gv = np.broadcast_to(rows[:, None], gu.shape)
    grid = np.column_stack([gu.ravel(), gv.ravel()])
    # the boundary samples themselves form the polygons: every polygon edge becomes a
    # mesh edge, so a triangle is inside iff its centroid is inside these polygons
    grid = grid[inside_outline(bnd, grid)]
    dense = np.vstack([dense_polygon(loop, 8193) for loop in loops])
    d, _ = cKDTree(dense).query(grid, distance_upper_bound=keep_away * h, workers=-1)
    grid = grid[d >= keep_away * h]
    uv = np.vstack([bnd_uv, grid])

    tri = Delaunay(uv).simplices.astype(np.int64)
    cen = uv[tri].mean(axis=1)
    tri = tri[inside_outline(bnd, cen)]
    a = uv[tri]
    signed = 0.5 * ((a[:, 1, 0] - a[:, 0, 0]) * (a[:, 2, 1] - a[:, 0, 1])
                    - (a[:, 2, 0] - a[:, 0, 0]) * (a[:, 1, 1] - a[:, 0, 1]))
    tri = tri[np.abs(signed) > 1e-9 * h * h]
    signed = signed[np.abs(signed) > 1e-9 * h * h]
    tri[signed < 0] = tri[signed < 0][:, [0, 2, 1]]

    # every boundary segment must be an edge of exactly one triangle, and no other edge
    expected = []
    start = 0
    for b in bnd:
        idx = np.arange(start, start + len(b))
        expected.append(np.column_stack([idx, np.roll(idx, -1)]))
        start += len(b)
    nv = len(uv)
    expected = np.sort(np.vstack(expected), axis=1)
    expected_keys = np.unique(expected[:, 0] * nv + expected[:, 1])
    edges = np.sort(np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    keys, counts = np.unique(edges[:, 0] * nv + edges[:, 1], return_counts=True)
    open_keys = keys[counts == 1]
    if np.any(counts > 2) or not np.array_equal(expected_keys, open_keys):
        raise RuntimeError("sample mesh construction failed: boundary not recovered")
    uniq = np.column_stack([keys // nv, keys % nv])

    # Laplacian smoothing of interior vertices in the parameter plane
    if smooth_iters:
        e = uniq
        interior = np.arange(nv) >= nb
        deg = np.bincount(e.ravel(), minlength=nv).astype(float)
        for _ in range(smooth_iters):
            acc = np.zeros_like(uv)
            np.add.at(acc, e[:, 0], uv[e[:, 1]])
            np.add.at(acc, e[:, 1], uv[e[:, 0]])
            new = acc / deg[:, None]
            trial = uv.copy()
            trial[interior] = 0.5 * uv[interior] + 0.5 * new[interior]
            a = trial[tri]
            s2 = ((a[:, 1, 0] - a[:, 0, 0]) * (a[:, 2, 1] - a[:, 0, 1])
                  - (a[:, 2, 0] - a[:, 0, 0]) * (a[:, 1, 1] - a[:, 0, 1]))
            if np.all(s2 > 0):
                uv = trial
    return uv, tri, nb


def build_part(name: str, description: str, loops, surface: ParamSurface, area: float) -> SamplePart:
    t0 = time.perf_counter()
    loops = tuple(tuple(loop) for loop in loops)
    uv, tri, _ = _triangulate(loops, surface)
    xyz = surface.point(uv)
    normals = surface.normal(uv)
    if np.any(normals[:, 2] <= 0):
        raise RuntimeError(f"sample part {name}: surface not facing up everywhere")
    # the triangles are counter-clockwise in (u, v) and every map is orientation-preserving,
    # so every 3-D triangle normal must point up: check it
    p = xyz[tri]
    fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    if np.any(fn[:, 2] <= 0):
        raise RuntimeError(f"sample part {name}: parameter map is not orientation-preserving")
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(xyz), o3d.utility.Vector3iVector(tri.astype(np.int32)))
    mesh.vertex_normals = o3d.utility.Vector3dVector(normals)
    mesh.compute_triangle_normals()
    boundary = [surface.point(_sample_loop(loop, surface, BOUNDARY_SPACING, at_most=True)) for loop in loops]
    part = SamplePart(name, description, mesh, boundary, float(area), uv, surface, loops)
    part.build_seconds = time.perf_counter() - t0
    return part


def _boundary_distance(loops, surface: ParamSurface, points: np.ndarray) -> np.ndarray:
    points = np.atleast_2d(points)
    pieces = [p for loop in loops for p in loop]
    ts, ids = [], []
    for k, piece in enumerate(pieces):
        t = _sample_piece(piece, surface, 0.05, n_dense=8193)
        ts.append(t)
        ids.append(np.full(len(t), k))
    ids_all = np.concatenate(ids)
    dense = np.vstack([surface.point(pieces[k](t)) for k, t in enumerate(ts)])
    _, j = cKDTree(dense).query(points, workers=-1)
    out = np.empty(len(points))
    gr = (math.sqrt(5.0) - 1.0) / 2.0
    for k, piece in enumerate(pieces):
        sel = np.flatnonzero(ids_all[j] == k)
        if len(sel) == 0:
            continue
        tk = ts[k]
        pos = j[sel] - np.flatnonzero(ids_all == k)[0]
        a = tk[np.maximum(pos - 1, 0)]
        b = tk[np.minimum(pos + 1, len(tk) - 1)]
        p = points[sel]

        def dist(t):
            return np.linalg.norm(surface.point(piece(t)) - p, axis=1)

        c, d = b - gr * (b - a), a + gr * (b - a)
        fc, fd = dist(c), dist(d)
        for _ in range(60):
            left = fc < fd
            b = np.where(left, d, b)
            a = np.where(left, a, c)
            c, d = b - gr * (b - a), a + gr * (b - a)
            fc, fd = dist(c), dist(d)
        out[sel] = np.minimum.reduce([fc, fd, dist(a), dist(b)])
    return out


def _gauss(a: float, b: float, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (b - a) * x + 0.5 * (b + a), 0.5 * (b - a) * w


# --------------------------------------------------------------------------------------
# the parts


def _plate() -> SamplePart:
    W, H, r, centre, z0 = 260.0, 180.0, 25.0, (350.0, 0.0), 40.0
    surf = ParamSurface(lambda uv: np.column_stack([centre[0] + uv[:, 0], centre[1] + uv[:, 1], np.full(len(uv), z0)]))
    area = W * H - (4.0 - math.pi) * r * r
    return build_part("plate", f"flat {W:g} x {H:g} mm plate, {r:g} mm corner radii, top at z = {z0:g} mm",
                  [rounded_rectangle(W, H, r)], surf, area)


def _plate_hole() -> SamplePart:
    W, H, r, centre, z0 = 250.0, 170.0, 10.0, (355.0, 0.0), 35.0
    hole_c, hole_r = (35.0, 15.0), 30.0
    surf = ParamSurface(lambda uv: np.column_stack([centre[0] + uv[:, 0], centre[1] + uv[:, 1], np.full(len(uv), z0)]))
    area = W * H - (4.0 - math.pi) * r * r - math.pi * hole_r ** 2
    return build_part("plate_hole", f"flat {W:g} x {H:g} mm plate, {r:g} mm corner radii, {2 * hole_r:g} mm hole "
                  f"off centre, at z = {z0:g} mm", [rounded_rectangle(W, H, r), circle_hole(hole_c, hole_r)], surf, area)


def _taper() -> SamplePart:
    L, wide, narrow, tilt = 250.0, 200.0, 70.0, math.radians(8.0)
    origin = np.array([245.0, 0.0, 30.0])
    e1 = np.array([math.cos(tilt), 0.0, math.sin(tilt)])
    e2 = np.array([0.0, 1.0, 0.0])
    surf = ParamSurface(lambda uv: origin[None, :] + uv[:, :1] * e1[None, :] + uv[:, 1:2] * e2[None, :])
    loop = [line((0, -wide / 2), (L, -narrow / 2)), line((L, -narrow / 2), (L, narrow / 2)),
            line((L, narrow / 2), (0, wide / 2)), line((0, wide / 2), (0, -wide / 2))]
    return build_part("taper", f"flat trapezoid panel {L:g} mm long, {wide:g} mm wide near the robot tapering to "
                  f"{narrow:g} mm, rising {math.degrees(tilt):g}° away from the robot",
                  [loop], surf, 0.5 * (wide + narrow) * L)


def _stiffener() -> SamplePart:
    width, length, r_corner, bend, x0, z0 = 64.0, 380.0, 4.0, 1200.0, 345.0, 70.0

    def fn(uv):
        a = uv[:, 1] / bend
        return np.column_stack([x0 + uv[:, 0], bend * np.sin(a), z0 - bend + bend * np.cos(a)])

    area = width * length - (4.0 - math.pi) * r_corner ** 2
    return build_part("stiffener", f"stiffener flange {width:g} x {length:g} mm (arc length) along y, bent over a "
                  f"{bend:g} mm radius about x (crest at z = {z0:g} mm), {r_corner:g} mm corner radii",
                  [rounded_rectangle(width, length, r_corner)], ParamSurface(fn), area)


def _nosecone(Rb=120.0, L_ogive=320.0, R_wide=105.0, R_narrow=40.0, x_wide=175.0, z_axis=20.0) -> SamplePart:
    """Upper band of a tangent ogive lying with its axis along x, tip away from the robot.

    Parameters: m = meridian arc length from the wide end, s = circumferential arc
    length from the top line (area-preserving: dA = dm ds). The band is cut where the
    normal is 60° from +z: cos(phi_max) = cos 60° / cos(beta).
    """
    max_tilt = math.radians(60.0)
    rho = (Rb * Rb + L_ogive * L_ogive) / (2.0 * Rb)
    beta_w = math.acos((R_wide - Rb + rho) / rho)
    beta_n = math.acos((R_narrow - Rb + rho) / rho)
    M = rho * (beta_n - beta_w)
    a_wide = rho * math.sin(beta_w)

    def radius(m):
        return Rb - rho + rho * np.cos(beta_w + m / rho)

    def half_width(m):  # s extent of the band at meridian station m
        beta = beta_w + m / rho
        return radius(m) * np.arccos(np.cos(max_tilt) / np.cos(beta))

    def fn(uv):
        m, s = uv[:, 0], uv[:, 1]
        beta = beta_w + m / rho
        R = Rb - rho + rho * np.cos(beta)
        phi = s / R
        return np.column_stack([x_wide + rho * np.sin(beta) - a_wide, R * np.sin(phi), z_axis + R * np.cos(phi)])

    loop = [
        Piece(lambda t: np.column_stack([M * t, -half_width(M * t)])),
        line((M, -float(half_width(M))), (M, float(half_width(M)))),
        Piece(lambda t: np.column_stack([M * (1 - t), half_width(M * (1 - t))])),
        line((0.0, float(half_width(0.0))), (0.0, -float(half_width(0.0)))),
    ]
    x, w = _gauss(0.0, M, 400)
    area = float(np.sum(2.0 * half_width(x) * w))
    return build_part("nosecone", f"upper band of a tangent ogive (base R {Rb:g}, length {L_ogive:g} mm) lying along x, "
                  f"radius {R_wide:g} → {R_narrow:g} mm over {M:.0f} mm of meridian, normals within "
                  f"{math.degrees(max_tilt):g}° of +z; doubly curved, near-degenerate PCA",
                  [loop], ParamSurface(fn), area)


@dataclass(frozen=True)
class _Naca4:
    """NACA 4-digit section, unit chord; ``upper(xi)`` → (x, y) of the upper surface."""

    m: float
    p: float
    t: float

    def upper(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xi = np.asarray(xi, float)
        yt = 5 * self.t * (0.2969 * np.sqrt(xi) - 0.1260 * xi - 0.3516 * xi ** 2 + 0.2843 * xi ** 3 - 0.1036 * xi ** 4)
        m, p = self.m, self.p
        fore = xi < p
        yc = np.where(fore, m / p ** 2 * (2 * p * xi - xi ** 2), m / (1 - p) ** 2 * ((1 - 2 * p) + 2 * p * xi - xi ** 2))
        dyc = np.where(fore, 2 * m / p ** 2 * (p - xi), 2 * m / (1 - p) ** 2 * (p - xi))
        th = np.arctan(dyc)
        return xi - yt * np.sin(th), yc + yt * np.cos(th)


def _airfoil(x0=215.0, y_mid=35.0, z0=55.0, span=240.0, c_root=180.0, c_tip=140.0) -> SamplePart:
    """Upper skin of a NACA 4412 wing panel, span along x, leading edge towards -y.

    Exact surface: (s, xi) → (x0 + s, y_mid + c(s) (xu(xi) - 1/2) ... mirrored, z0 + c(s) yu(xi)),
    chord c(s) linear (root at the robot side). The mesh parameter replaces xi by the
    arc length t along the section (t = c(s) A(xi)), so edges come out ~1 mm.
    """
    naca = _Naca4(0.04, 0.4, 0.12)
    xi0 = 0.02

    def chord(s):
        return c_root + (c_tip - c_root) * s / span

    # arc length along the unit-chord upper curve, xi0 → 1, and its inverse
    xi_tab = xi0 + (1 - xi0) * (0.5 - 0.5 * np.cos(np.linspace(0.0, math.pi, 20001)))
    xu, yu = naca.upper(xi_tab)
    arc_len = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xu), np.diff(yu)))])
    total = float(arc_len[-1])
    inv = PchipInterpolator(arc_len, xi_tab, extrapolate=True)

    def exact(s, xi):
        c = chord(s)
        x, y = naca.upper(xi)
        # leading edge at -y: section x runs towards +y
        return np.column_stack([x0 + s, y_mid + c * (x - 0.5), z0 + c * y])

    def fn(uv):
        s, t = uv[:, 0], uv[:, 1]
        xi = np.clip(inv(np.clip(t / chord(s), 0.0, total)), xi0, 1.0)
        return exact(s, xi)

    # the (s, t) outline is a trapezoid: t from 0 (xi = xi0) to c(s) * total (xi = 1)
    loop = [line((0.0, 0.0), (span, 0.0)), line((span, 0.0), (span, c_tip * total)),
            line((span, c_tip * total), (0.0, c_root * total)), line((0.0, c_root * total), (0.0, 0.0))]
    # orientation: F_s ~ +x, F_t ~ +y  →  normal up
    # exact area by Gauss-Legendre over (s, xi), split at the camber break xi = p
    ss, ws = _gauss(0.0, span, 64)
    area = 0.0
    for a, b in ((xi0, naca.p), (naca.p, 1.0)):
        xs, wx = _gauss(a, b, 200)
        S, X = np.meshgrid(ss, xs, indexing="ij")
        S, X = S.ravel(), X.ravel()
        hs, hx = 1e-4, 1e-7
        fs = (exact(S + hs, X) - exact(S - hs, X)) / (2 * hs)
        fx = (exact(S, X + hx) - exact(S, X - hx)) / (2 * hx)
        dA = np.linalg.norm(np.cross(fs, fx), axis=1)
        area += float(np.sum(dA * np.outer(ws, wx).ravel()))
    return build_part("airfoil", f"upper skin of a NACA 4412 wing panel, span {span:g} mm along x, chord {c_root:g} → "
                  f"{c_tip:g} mm along y (leading edge towards -y), from {xi0:g} chord to the trailing edge",
                  [loop], ParamSurface(fn), area)


_BUILDERS: Mapping[str, Callable[[], SamplePart]] = MappingProxyType({
    "plate": _plate,
    "airfoil": _airfoil,
    "nosecone": _nosecone,
    "stiffener": _stiffener,
    "taper": _taper,
    "plate_hole": _plate_hole,
})


def make_part(name: str) -> SamplePart:
    """Build the sample part ``name`` (one of :data:`PART_NAMES`); deterministic."""
    if name not in PART_NAMES:
        raise NdiError(f"unknown sample part {name!r}", f"choose one of: {', '.join(PART_NAMES)}")
    return _BUILDERS[name]()
