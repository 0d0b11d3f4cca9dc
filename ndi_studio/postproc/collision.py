"""Collision and clearance of the robot's shapes against the cell's obstacles, over
sampled motions.

The model is Pinocchio's geometry model with coal: the robot's links and the probe
tool (:mod:`~ndi_studio.robots.link_shapes`, every shape but the water column grown
by the cell's ``[collision] margin``) on their joints, the obstacles
(:mod:`~ndi_studio.postproc.obstacles`) on the universe joint, one collision pair per
moving shape and obstacle except the exempt ones (the water column with the part). The
base is fixed and is not paired.

A motion is a sequence of joint samples (rad). :func:`densify` adds joint-space
samples wherever a step would move any point of any shape by more than ``step_mm``
(the margin), so a sequence whose samples are all clear keeps the real (un-grown)
shapes clear between them too. :meth:`CollisionModel.check` returns for every pair the
smallest signed distance over the samples (mm; negative = penetration), where it
happened and the first sample in collision. Half-spaces are measured in closed form,
meshes with coal (a BVH) only where a bound from the obstacle's box cannot rule the
pair out — exact minima at a fraction of the queries.

Units: mm and radians here; coal works in metres. Frames: the robot base frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.spatial import cKDTree

from ..robots.link_shapes import Capsule, geometry_model
from .obstacles import Obstacle
from ..robots.robot_model import RobotModel
from ..geometry import unique_rows

_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}


def _axis_rotations(axis: int, q: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations by angles q (rad) about the unit axis ``axis`` (0 x, 1 y, 2 z)."""
    c, s = np.cos(q), np.sin(q)
    r = np.zeros((len(q), 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r[:, axis, axis] = 1.0
    r[:, i, i], r[:, j, j] = c, c
    r[:, i, j], r[:, j, i] = -s, s
    return r


class JointFrames:
    """Vectorised forward kinematics of a serial chain of revolute x/y/z joints (the
    ABB arms'): world rotations and origins of every joint for N joint vectors at once
    (the same numbers as Pinocchio's ``data.oMi``, mm)."""

    def __init__(self, robot: RobotModel):
        model = robot.model
        self.axes, self.offsets, self.rots = [], [], []
        for j in range(1, model.njoints):
            name = model.joints[j].shortname()
            if name not in _AXES:
                raise ValueError(f"joint {j} of {robot.name} is {name}: only revolute x/y/z joints are handled")
            self.axes.append(_AXES[name])
            self.offsets.append(np.array(model.jointPlacements[j].translation) * 1000.0)
            self.rots.append(np.array(model.jointPlacements[j].rotation))

    def __call__(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, nq) rad → (N, njoints, 3, 3) rotations and (N, njoints, 3) origins (mm),
        joint 0 the fixed base frame."""
        qs = np.asarray(qs, dtype=float).reshape(len(qs), -1)
        n = len(qs)
        rs = [np.broadcast_to(np.eye(3), (n, 3, 3))]
        ps = [np.zeros((n, 3))]
        for k, (axis, off, rot) in enumerate(zip(self.axes, self.offsets, self.rots)):
            r_parent, p_parent = rs[-1], ps[-1]
            ps.append(p_parent + r_parent @ off)
            rs.append(r_parent @ rot @ _axis_rotations(axis, qs[:, k]))
        return np.stack(rs, axis=1), np.stack(ps, axis=1)


def _segment_points(frames, shapes) -> tuple[np.ndarray, np.ndarray]:
    """World end points (N, K, 3) of each shape's segment, mm."""
    rs, ps = frames
    idx = np.array([s.parent_joint for s in shapes])
    a = np.array([s.a for s in shapes])
    b = np.array([s.b for s in shapes])
    r, p = rs[:, idx], ps[:, idx]
    return np.einsum("nkij,kj->nki", r, a) + p, np.einsum("nkij,kj->nki", r, b) + p


def densify(robot_frames: JointFrames, shapes, qs: np.ndarray, step_mm) -> np.ndarray:
    """The joint samples ``qs`` (S, nq) with joint-space samples inserted so that no
    point of any shape moves more than ``step_mm`` (one number, or one per shape)
    between neighbours (bound: the segment ends' travel plus the radius times the
    summed joint change). A shape grown by g and sampled every 2 g or less stays clear
    between its samples when it is clear at them."""
    return densify_map(robot_frames, shapes, qs, step_mm)[0]


def densify_map(robot_frames: JointFrames, shapes, qs: np.ndarray, step_mm) -> tuple[np.ndarray, np.ndarray]:
    """:func:`densify` and, per dense sample, the index of the sample of ``qs`` whose
    incoming step it lies on (0 for the first): which move of a motion a hit is on."""
    qs = np.asarray(qs, dtype=float)
    if len(qs) < 2:
        return qs, np.zeros(len(qs), dtype=int)
    a, b = _segment_points(robot_frames(qs), shapes)
    radius = np.array([s.radius for s in shapes])
    travel = np.maximum(np.linalg.norm(np.diff(a, axis=0), axis=2), np.linalg.norm(np.diff(b, axis=0), axis=2))
    turn = np.abs(np.diff(qs, axis=0)).sum(axis=1)
    step = np.maximum(np.broadcast_to(np.asarray(step_mm, dtype=float), radius.shape), 1e-6)
    move = ((travel + radius[None, :] * turn[:, None]) / step[None, :]).max(axis=1)
    n_sub = np.maximum(1, np.ceil(move).astype(int))
    origin = np.concatenate([[0], np.repeat(np.arange(1, len(qs)), n_sub)])
    if (n_sub == 1).all():
        return qs, origin
    rows = [qs[:1]]
    for k, m in enumerate(n_sub):
        t = (np.arange(1, m + 1) / m)[:, None]
        rows.append(qs[k] + t * (qs[k + 1] - qs[k]))
    return np.vstack(rows), origin


@dataclass
class PairClearance:
    """The smallest signed distance (mm) between one robot shape and one obstacle over
    a set of samples: ``sample`` where it is, ``point`` the obstacle's closest point
    (mm, base frame; None for a half-space or an estimate), ``first_hit`` the first
    sample in collision (-1: none)."""

    shape: str
    obstacle: str
    distance: float
    sample: int
    point: tuple[float, float, float] | None
    first_hit: int = -1
    #: with an estimate (``check(exact=False)``): (estimated distance, q) of the nearest samples
    candidates: list = field(default_factory=list)


#: size of the vertex clustering of an obstacle's collision copy and the spacing of its
#: surface samples, mm (the copy's surface lies within √3/2 of it of the mesh's)
COARSE_MM = 3.0
#: beyond this distance (mm) a shape's clearance to a mesh is not estimated per sample:
#: the samples nearest the obstacle's box are measured instead
HORIZON_MM = 100.0


def _bvh(vertices: np.ndarray, triangles: np.ndarray):
    """A coal BVH (OBBRSS) of a mesh given in mm (coal works in metres)."""
    import coal

    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(triangles), len(vertices))
    bvh.addVertices(np.asarray(vertices, dtype=float) / 1000.0)
    bvh.addTriangles(np.asarray(triangles, dtype=np.int64))
    bvh.endModel()
    return bvh


def coarse_copy(vertices: np.ndarray, triangles: np.ndarray, cell_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """The mesh simplified by vertex clustering at ``cell_mm`` (Open3D), for distance
    queries (coal's BVH distance is slow on large flat meshes; its collision test is not)."""
    import open3d as o3d

    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(
        np.asarray(triangles, dtype=np.int32)))
    c = m.simplify_vertex_clustering(cell_mm)
    c.remove_degenerate_triangles()
    c.remove_unreferenced_vertices()
    if len(c.triangles) == 0:
        return np.asarray(vertices, dtype=float), np.asarray(triangles)
    return np.asarray(c.vertices), np.asarray(c.triangles)


def surface_samples(vertices: np.ndarray, triangles: np.ndarray, spacing_mm: float,
                    max_points: int = 400_000) -> np.ndarray:
    """Points on a mesh's surface about ``spacing_mm`` apart (wider where the surface
    would need more than ``max_points``): its vertices, points along every edge longer
    than the spacing and, inside triangles wider than it, a seeded uniform fill of one
    point per spacing² (deterministic); then one point per cube of half the spacing
    (the first, in that order), so a mesh denser than the spacing (a 0.5 mm scan mesh
    for 3 mm samples) gives about as many samples as a coarse one: a nearest-sample
    query from a link 100 mm above a dense sheet is as slow as the sheet is dense."""
    v = np.asarray(vertices, dtype=float)
    t = np.asarray(triangles, dtype=np.int64)
    p = v[t]                                                    # (T, 3 corners, 3)
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    edges = np.roll(p, -1, axis=1) - p                          # edge k from corner k to k+1
    length = np.linalg.norm(edges, axis=2)
    spacing_mm = max(spacing_mm, float(np.sqrt((area.sum() + length.sum() * spacing_mm) / max_points)))
    out = [v]
    n_div = np.ceil(length / spacing_mm).astype(int)
    for n in np.unique(n_div[n_div > 1]):
        tri, k = np.nonzero(n_div == n)
        f = (np.arange(1, n) / n)[None, :, None]
        out.append((p[tri, k][:, None, :] + f * edges[tri, k][:, None, :]).reshape(-1, 3))
    wide = np.flatnonzero(2.0 * area / np.maximum(length.max(axis=1), 1e-12) > spacing_mm)
    if len(wide):
        count = np.ceil(area[wide] / spacing_mm ** 2).astype(int)
        owner = np.repeat(wide, count)
        rng = np.random.default_rng(0)
        a, b = rng.random(len(owner)), rng.random(len(owner))
        flip = a + b > 1.0
        a[flip], b[flip] = 1.0 - a[flip], 1.0 - b[flip]
        q = p[owner]
        out.append(q[:, 0] + a[:, None] * (q[:, 1] - q[:, 0]) + b[:, None] * (q[:, 2] - q[:, 0]))
    pts = np.vstack(out)
    cells = np.floor((pts - pts.min(axis=0)) / (0.5 * spacing_mm)).astype(np.int64)
    _, first = unique_rows(cells, return_index=True)
    return pts[np.sort(first)]


class CollisionModel:
    """The robot's shapes and the cell's obstacles in one Pinocchio geometry model.

    shapes: robot shapes (mm, already grown by the margin where wanted); obstacles: the
    cell's; the pairs are every moving shape (parent joint > 0) × every obstacle the
    shape is not exempt from.
    """

    def __init__(self, robot: RobotModel, shapes: list[Capsule], obstacles: list[Obstacle]):
        self.robot = robot
        self.shapes = list(shapes)
        self.obstacles = list(obstacles)
        self.frames = JointFrames(robot)
        self._last = max((s.parent_joint for s in self.shapes), default=0)   # the joint the tool is on
        self._tcp_in_last = self._tcp_in_joint(self._last)
        self.geom_model = gm = geometry_model(robot, self.shapes)
        self._mesh_ids: dict[int, int] = {}
        self._trees: dict[int, cKDTree] = {}
        self._bounds = {k: ob.bounds for k, ob in enumerate(self.obstacles)}
        self._coarse: dict[int, object] = {}
        self._coal_shapes = [s.coal_geometry() for s in self.shapes]
        for k, ob in enumerate(self.obstacles):
            if ob.kind != "mesh":
                continue
            bvh = _bvh(ob.vertices, ob.triangles)
            self._mesh_ids[k] = gm.addGeometryObject(pin.GeometryObject(f"obstacle:{ob.name}", 0, pin.SE3.Identity(),
                                                                        bvh))
            self._trees[k] = cKDTree(surface_samples(ob.vertices, ob.triangles, COARSE_MM))
            self._coarse[k] = _bvh(*coarse_copy(ob.vertices, ob.triangles, COARSE_MM))
        self.pairs: list[tuple[int, int]] = []        # (shape index, obstacle index)
        self._pair_ids: dict[tuple[int, int], int] = {}
        for si, s in enumerate(self.shapes):
            if s.parent_joint == 0:
                continue
            for oi, ob in enumerate(self.obstacles):
                if s.name in ob.exempt:
                    continue
                self.pairs.append((si, oi))
                if ob.kind == "mesh":
                    gm.addCollisionPair(pin.CollisionPair(si, self._mesh_ids[oi]))
                    self._pair_ids[(si, oi)] = len(gm.collisionPairs) - 1
        self.geom_data = pin.GeometryData(gm)
        self._data = robot.model.createData()

    # ------------------------------------------------------------------ measures
    def _halfspace(self, a: np.ndarray, b: np.ndarray, shape: Capsule, plane) -> np.ndarray:
        """Signed distance (N,) of a capsule / flat cylinder (ends a, b) above a plane, mm."""
        n, off = np.asarray(plane[:3]), plane[3]
        ha, hb = a @ n + off, b @ n + off
        if not shape.flat_ends:
            return np.minimum(ha, hb) - shape.radius
        u = b - a
        length = np.linalg.norm(u, axis=1)
        cos = np.where(length > 1e-12, (u @ n) / np.maximum(length, 1e-12), 1.0)
        sin = np.sqrt(np.clip(1.0 - cos ** 2, 0.0, 1.0))
        return np.minimum(ha, hb) - shape.radius * sin

    def _box_bounds(self, a: np.ndarray, b: np.ndarray):
        """The mesh pairs, per pair a lower bound (S,) of the shape's distance to the
        obstacle's box (mm) at the samples (shape ends a, b (S, K, 3)), and the samples
        near some obstacle's box (bound ≤ 0): where coal's test is needed."""
        mesh_pairs = [(si, oi) for si, oi in self.pairs if self.obstacles[oi].kind == "mesh"]
        near = np.zeros(len(a), dtype=bool)
        lower = {}
        for si, oi in mesh_pairs:
            lo, hi = self._bounds[oi]
            centre = 0.5 * (a[:, si] + b[:, si])
            half = 0.5 * np.linalg.norm(b[:, si] - a[:, si], axis=1)
            gap = np.linalg.norm(np.maximum(0.0, np.maximum(lo - centre, centre - hi)), axis=1)
            lower[(si, oi)] = gap - half - self.shapes[si].radius
            near |= lower[(si, oi)] <= 0.0
        return mesh_pairs, lower, near

    def _collisions(self, qs: np.ndarray, near: np.ndarray) -> np.ndarray:
        """(S, P_mesh) bool: which mesh pairs collide at the samples flagged ``near``
        (coal's collision test of the full meshes, one Pinocchio call per sample)."""
        model, data, gm, gd = self.robot.model, self._data, self.geom_model, self.geom_data
        hit = np.zeros((len(qs), len(gm.collisionPairs)), dtype=bool)
        for k in np.flatnonzero(near):
            if pin.computeCollisions(model, data, gm, gd, qs[k], False):
                hit[k] = [r.isCollision() for r in gd.collisionResults]
        return hit

    def _proxy(self, a: np.ndarray, b: np.ndarray, shape: Capsule, oi: int, lower: np.ndarray) -> np.ndarray:
        """(S,) approximate distance of a shape to a mesh obstacle: the shape's axis
        points (every 20 mm at most) to the obstacle's surface samples, less the radius.
        Only within :data:`HORIZON_MM`: samples farther (by the box bound ``lower`` or
        the search) get the box bound plus the horizon, so they rank after every near one."""
        out = lower + HORIZON_MM
        rows = np.flatnonzero(lower < HORIZON_MM)
        if len(rows) == 0:
            return out
        tree = self._trees[oi]
        m = max(2, int(np.ceil(np.linalg.norm(b[0] - a[0]) / 20.0)) + 1)
        t = np.linspace(0.0, 1.0, m)
        pts = a[rows, None, :] + t[None, :, None] * (b[rows] - a[rows])[:, None, :]
        d, _ = tree.query(pts.reshape(-1, 3), distance_upper_bound=HORIZON_MM + shape.radius,
                          workers=-1 if pts.size > 60_000 else 1)
        near = d.reshape(len(rows), m).min(axis=1) - shape.radius
        out[rows] = np.where(np.isfinite(near), near, out[rows])
        return out

    def _exact(self, frames, si: int, oi: int, k: int) -> tuple[float, tuple]:
        """coal's distance (mm) of shape ``si`` at sample ``k`` to mesh obstacle ``oi``
        (its collision copy), and the obstacle's closest point (mm)."""
        import coal

        rs, ps = frames
        s = self.shapes[si]
        pl = s.placement()
        r = rs[k, s.parent_joint] @ np.array(pl.rotation)
        p = ps[k, s.parent_joint] / 1000.0 + rs[k, s.parent_joint] @ np.array(pl.translation)
        res = coal.DistanceResult()
        d = coal.distance(self._coal_shapes[si], coal.Transform3s(r, p), self._coarse[oi], coal.Transform3s(),
                          coal.DistanceRequest(), res)
        return float(d) * 1000.0, tuple(float(v) * 1000.0 for v in res.getNearestPoint2())

    def check(self, qs: np.ndarray, distances: bool = True, exact: bool = True) -> list[PairClearance]:
        """Per pair, the smallest signed distance over the samples ``qs`` (S, nq) rad
        and the first sample in collision.

        Half-spaces: exact, closed form. Meshes: collision from coal's test of the full
        mesh at every sample near the obstacle's box; the distance is coal's, on the
        obstacle's collision copy (within :data:`COARSE_MM`), at the samples a
        point-sample estimate puts nearest. ``exact=False``: the estimate itself, with
        those samples as ``candidates`` for :meth:`exact_at` (what a whole program
        needs once, not per motion). ``distances=False``: the collision test alone
        (mesh distances are then 0 in collision, else infinite).
        """
        qs = np.asarray(qs, dtype=float).reshape(-1, self.robot.nq)
        frames = self.frames(qs)
        a, b = _segment_points(frames, self.shapes)
        mesh_pairs, lower, near = self._box_bounds(a, b)
        hits = self._collisions(qs, near) if mesh_pairs else np.zeros((len(qs), 0), dtype=bool)
        out: list[PairClearance] = []
        for si, oi in self.pairs:
            shape, ob = self.shapes[si], self.obstacles[oi]
            if ob.kind == "halfspace":
                d = self._halfspace(a[:, si], b[:, si], shape, ob.plane)
                k = int(np.argmin(d))
                hit = np.flatnonzero(d < 0)
                out.append(PairClearance(shape.name, ob.name, float(d[k]), k, None, int(hit[0]) if len(hit) else -1))
                continue
            col = hits[:, self._pair_ids[(si, oi)]]
            first = int(np.flatnonzero(col)[0]) if col.any() else -1
            if not distances:
                out.append(PairClearance(shape.name, ob.name, 0.0 if col.any() else np.inf, max(first, 0), None, first))
                continue
            if col.any():  # the depth where it first hits
                d, pt = self._exact(frames, si, oi, first)
                out.append(PairClearance(shape.name, ob.name, min(d, 0.0), first, pt, first))
                continue
            proxy = self._proxy(a[:, si], b[:, si], shape, oi, lower[(si, oi)])
            cand = np.argsort(proxy, kind="stable")[:3]
            if not exact:
                out.append(PairClearance(shape.name, ob.name, float(proxy[cand[0]]), int(cand[0]), None, -1,
                                         [(float(proxy[k]), qs[k].copy()) for k in cand]))
                continue
            d, pt, k = min((self._exact(frames, si, oi, int(k)) + (int(k),) for k in cand), key=lambda t: t[0])
            out.append(PairClearance(shape.name, ob.name, d, k, pt, -1))
        return out

    def exact_at(self, shape: str, obstacle: str, q: np.ndarray) -> tuple[float, tuple]:
        """coal's distance (mm) of one shape to one mesh obstacle at joint values ``q``."""
        si = [s.name for s in self.shapes].index(shape)
        oi = [o.name for o in self.obstacles].index(obstacle)
        return self._exact(self.frames(np.asarray(q, dtype=float)[None]), si, oi, 0)

    def sample_hits(self, qs: np.ndarray) -> list[tuple[str, str, np.ndarray]]:
        """Every colliding pair over the samples ``qs`` (S, nq) rad: (shape, obstacle,
        (S,) bool of the samples in collision) — the collision test alone, per sample
        (what a pass must give up where it cannot be run another way)."""
        qs = np.asarray(qs, dtype=float).reshape(-1, self.robot.nq)
        frames = self.frames(qs)
        a, b = _segment_points(frames, self.shapes)
        mesh_pairs, _, near = self._box_bounds(a, b)
        hits = self._collisions(qs, near) if mesh_pairs else np.zeros((len(qs), 0), dtype=bool)
        out = []
        for si, oi in self.pairs:
            shape, ob = self.shapes[si], self.obstacles[oi]
            if ob.kind == "halfspace":
                col = self._halfspace(a[:, si], b[:, si], shape, ob.plane) < 0
            else:
                col = hits[:, self._pair_ids[(si, oi)]]
            if col.any():
                out.append((shape.name, ob.name, col))
        return out

    def tool_hits(self, tcp_rot: np.ndarray, tcp_pos: np.ndarray) -> list[tuple[str, str, float] | None]:
        """Per TCP pose (N, 3, 3) / (N, 3) mm, without inverse kinematics: a collision of
        the shapes the tool carries (on the last joint: the probe body, the water
        column) with the cell's obstacles other than the part that is certain — an
        obstacle surface sample (every :data:`COARSE_MM`) strictly inside a shape, or a
        shape below a half-space —
        as (shape, obstacle, signed distance mm: minus the deepest sample's depth), or
        None (clear, or too close to call: the full check decides). A fast screen
        for poses the robot fit and the fill would otherwise solve to no avail."""
        rot = np.asarray(tcp_rot, dtype=float).reshape(-1, 3, 3)
        pos = np.asarray(tcp_pos, dtype=float).reshape(-1, 3)
        out: list[tuple[str, str, float] | None] = [None] * len(pos)
        last = self._last
        rx, px = self._tcp_in_last
        r6 = rot @ rx.T                                   # the last joint's frame at each pose
        p6 = pos - np.einsum("nij,j->ni", r6, px)
        for si, oi in self.pairs:
            shape, ob = self.shapes[si], self.obstacles[oi]
            if shape.parent_joint != last or ob.name == "part":   # the part itself: the full check's
                continue
            a = np.einsum("nij,j->ni", r6, shape.a) + p6
            b = np.einsum("nij,j->ni", r6, shape.b) + p6
            if ob.kind == "halfspace":
                d = self._halfspace(a, b, shape, ob.plane)
            else:
                lo, hi = self._bounds[oi]
                c = 0.5 * (a + b)
                reach = np.sqrt(0.25 * np.sum((b - a) ** 2, axis=1) + shape.radius ** 2)
                near = np.linalg.norm(np.maximum(0.0, np.maximum(lo - c, c - hi)), axis=1) < reach
                d = np.full(len(a), np.inf)
                if near.any():
                    d[near] = self._inside_depth(a[near], b[near], shape, self._trees[oi])
            for i in np.flatnonzero(d < 0):
                if out[i] is None or d[i] < out[i][2]:
                    out[i] = (shape.name, ob.name, float(d[i]))
        return out

    def _tcp_in_joint(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """The TCP's pose in joint ``j``'s frame (rotation, mm): constant, read at q = 0."""
        q0 = np.zeros(self.robot.nq)
        rs, ps = self.frames(q0[None])
        rt, pt = self.robot.fk(q0)
        return rs[0, j].T @ rt, rs[0, j].T @ (pt - ps[0, j])

    @staticmethod
    def _inside_depth(a: np.ndarray, b: np.ndarray, shape: Capsule, tree: cKDTree) -> np.ndarray:
        """(N,) minus the depth of the deepest obstacle sample found strictly inside the
        shape (ends a, b per pose), or +inf when none is: the samples nearest points
        along the shape's axis (every half radius), tested exactly."""
        L = np.maximum(np.linalg.norm(b - a, axis=1), 1e-9)
        u = (b - a) / L[:, None]
        m = max(2, int(np.ceil(float(L.max()) / (0.5 * shape.radius))) + 1)
        t_ax = np.linspace(0.0, 1.0, m)
        axis = a[:, None, :] + t_ax[None, :, None] * (b - a)[:, None, :]
        k = 4
        d, idx = tree.query(axis.reshape(-1, 3), k=k, distance_upper_bound=shape.radius)
        out = np.full(len(a), np.inf)
        ok = np.isfinite(d).ravel()
        if not ok.any():
            return out
        pose = np.repeat(np.arange(len(a)), m * k)[ok]
        q = tree.data[idx.ravel()[ok]] - a[pose]
        t = np.einsum("ij,ij->i", q, u[pose])
        Lp = L[pose]
        if shape.flat_ends:
            radial = np.linalg.norm(q - t[:, None] * u[pose], axis=1)
            depth = np.minimum(np.minimum(shape.radius - radial, t), Lp - t)
        else:
            tc = np.clip(t, 0.0, Lp)
            depth = shape.radius - np.linalg.norm(q - tc[:, None] * u[pose], axis=1)
        inside = depth > 0
        np.minimum.at(out, pose[inside], -depth[inside])
        return out

    def depth_at(self, shape: str, obstacle: str, q: np.ndarray) -> float:
        """Signed distance (mm, negative = penetration) of one shape to one obstacle at
        joint values ``q`` (coal's on a mesh's collision copy; closed form on a plane)."""
        si = [s.name for s in self.shapes].index(shape)
        oi = [o.name for o in self.obstacles].index(obstacle)
        ob = self.obstacles[oi]
        frames = self.frames(np.asarray(q, dtype=float)[None])
        if ob.kind == "halfspace":
            a, b = _segment_points(frames, self.shapes)
            return float(self._halfspace(a[:, si], b[:, si], self.shapes[si], ob.plane)[0])
        return self._exact(frames, si, oi, 0)[0]

    def clear(self, qs: np.ndarray) -> bool:
        """Whether no pair collides at any of the samples (the collision test alone)."""
        return all(p.first_hit < 0 for p in self.check(qs, distances=False))
