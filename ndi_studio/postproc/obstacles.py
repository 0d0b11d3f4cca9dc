"""The cell's obstacles, from the scan itself: the part's mesh, the table plane and the
pieces cleaning removed (fixtures, clamps, other parts), kept instead of thrown away.

Plain data: an :class:`Obstacle` is a name, a kind and its geometry in the robot base
frame (wobj0), mm.

* ``mesh``: a triangle mesh (the part, or a removed piece as :func:`columns`);
* ``halfspace``: everything on or below a plane ``n·x + offset <= 0`` (the table; n is
  the plane's upward unit normal, so points above the table have ``n·x + offset > 0``).

``exempt`` names the robot shapes (see :mod:`~ndi_studio.robots.link_shapes`) that
may touch the obstacle: the water column with the part, nothing else.

A removed piece is seen from above only, so it is taken as solid from its scanned top
down to the table: :func:`columns` turns its points into square columns of
``cell_mm`` on a side, each from the table (or the piece's lowest point) up to the
highest point in its cell plus ``pad_mm``. That is how a range scan sees a fixture: its
sides are occluded or dropped as steep, its top is what was measured.

:func:`write_environment` / :func:`read_environment` store the obstacles beside a plan
(``environment.json`` with one PLY per mesh obstacle), so ``ndi-studio post`` checks
the same cell the planning job saw.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import write_text
from ..errors import NdiError

ENV_SCHEMA = "ndi-studio/environment@1"
ENV_FILE = "environment.json"
#: the obstacle kinds of an environment.json
KINDS = ("mesh", "halfspace")
#: how far from the robot base (mm, every coordinate; a plane's distance) an obstacle
#: of environment.json may lie: 10 m, eleven times the reach of the largest robot
#: supported (IRB-1200, 901 mm) and the bound of a scan's extent, so any real cell fits
#: and a file in the wrong units (m read as mm is 1000x off, 1e9 a typo) does not
CELL_BOUND_MM = 10_000.0


@dataclass(frozen=True, eq=False)
class Obstacle:
    """One obstacle of the cell (robot base frame, mm).

    kind: "mesh" (``vertices`` (V, 3), ``triangles`` (T, 3)) or "halfspace" (``plane``
    = (nx, ny, nz, offset), n the unit upward normal; the solid is n·x + offset <= 0);
    exempt: names of robot shapes allowed to touch it (the water column and the part).
    """

    name: str
    kind: str
    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    triangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))
    plane: tuple[float, float, float, float] | None = None
    exempt: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in ("mesh", "halfspace"):
            raise ValueError(f"obstacle {self.name}: kind must be 'mesh' or 'halfspace', got {self.kind!r}")
        if self.kind == "halfspace":
            p = np.asarray(self.plane, dtype=float).reshape(-1)
            if p.shape != (4,) or not np.isfinite(p).all() or abs(np.linalg.norm(p[:3]) - 1.0) > 1e-6:
                raise ValueError(f"obstacle {self.name}: plane must be a unit normal and an offset, got {self.plane}")
            object.__setattr__(self, "plane", tuple(float(v) for v in p))
        else:
            v = np.asarray(self.vertices, dtype=float).reshape(-1, 3)
            t = np.asarray(self.triangles, dtype=np.int64).reshape(-1, 3)
            if len(t) == 0 or t.min() < 0 or t.max() >= len(v) or not np.isfinite(v).all():
                raise ValueError(f"obstacle {self.name}: a mesh needs triangles indexing finite vertices")
            object.__setattr__(self, "vertices", v)
            object.__setattr__(self, "triangles", t)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds (lo, hi) of a mesh obstacle, mm (infinite for a half-space)."""
        if self.kind == "halfspace":
            return np.full(3, -np.inf), np.full(3, np.inf)
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def top(self) -> float:
        """Highest z of a mesh obstacle, mm (for a half-space: its height at x = y = 0)."""
        if self.kind == "halfspace":
            n, off = np.asarray(self.plane[:3]), self.plane[3]
            return float(-off / n[2]) if abs(n[2]) > 1e-9 else np.inf
        return float(self.vertices[:, 2].max())


def table_obstacle(plane, name: str = "table") -> Obstacle:
    """The table as a half-space from cleaning's plane ``[nx, ny, nz, offset]`` (points
    above it have ``n·x + offset > 0``)."""
    p = np.asarray(plane, dtype=float)
    n = p[:3] / np.linalg.norm(p[:3])
    off = p[3] / np.linalg.norm(p[:3])
    if n[2] < 0:
        n, off = -n, -off
    return Obstacle(name, "halfspace", plane=(*n, off))


def part_obstacle(vertices: np.ndarray, triangles: np.ndarray, name: str = "part") -> Obstacle:
    """The part's mesh; the water column (``water``) may touch it: it is the probe's contact."""
    return Obstacle(name, "mesh", np.asarray(vertices, dtype=float), np.asarray(triangles), exempt=("water",))


def columns(points: np.ndarray, cell_mm: float, floor_z: np.ndarray | float | None = None,
            pad_mm: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Square columns under the points of a piece seen from above: one per occupied
    ``cell_mm`` × ``cell_mm`` cell of the plan view, from ``floor_z`` (a number, or a
    function of (x, y) given as a callable; None: the lowest point of the piece) up to
    the cell's highest point + ``pad_mm``. A column spans the cell's points ± ``pad_mm``
    in x and y, within the cell (a wall through a cell is not grown to the cell's far
    side). Returns (vertices (8C, 3), triangles (12C, 3))."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    key = np.floor(p[:, :2] / cell_mm).astype(np.int64)
    cells, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    top = np.full(len(cells), -np.inf)
    np.maximum.at(top, inv, p[:, 2])
    top = top + pad_mm
    lo_xy = np.full((len(cells), 2), np.inf)
    hi_xy = np.full((len(cells), 2), -np.inf)
    np.minimum.at(lo_xy, inv, p[:, :2])
    np.maximum.at(hi_xy, inv, p[:, :2])
    lo_xy = np.maximum(lo_xy - pad_mm, cells * cell_mm)
    hi_xy = np.minimum(hi_xy + pad_mm, (cells + 1) * cell_mm)
    if floor_z is None:
        bottom = np.full(len(cells), p[:, 2].min())
    elif callable(floor_z):
        bottom = np.asarray(floor_z(0.5 * (lo_xy + hi_xy)), dtype=float).reshape(-1)
    else:
        bottom = np.full(len(cells), float(floor_z))
    bottom = np.minimum(bottom, top - 1e-3)
    corners = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]])
    x = np.where(corners[None, :, 0] == 1, hi_xy[:, None, 0], lo_xy[:, None, 0])
    y = np.where(corners[None, :, 1] == 1, hi_xy[:, None, 1], lo_xy[:, None, 1])
    z = np.where(corners[None, :, 2] == 1, top[:, None], bottom[:, None])
    verts = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    box = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                    [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    tris = (box[None, :, :] + 8 * np.arange(len(cells))[:, None, None]).reshape(-1, 3)
    return verts, tris


def _plane_height(n: np.ndarray, off: float):
    """z of the plane n·x + off = 0 above plan-view points (M, 2), mm."""
    return lambda xy: -(off + xy @ n[:2]) / n[2]


def scan_obstacles(part_vertices: np.ndarray, part_triangles: np.ndarray, table_plane, pieces: list[np.ndarray],
                   spacing_mm: float, min_points: int = 5) -> list[Obstacle]:
    """The obstacles of a cleaned scan: the part (a mesh), the table (a half-space, when
    cleaning found one) and every removed piece of at least ``min_points`` points as
    columns (cell: 3 point spacings, at least 4 mm; down to the table), named
    ``fixture_1``… largest first."""
    obstacles = [part_obstacle(part_vertices, part_triangles)]
    floor = None
    if table_plane is not None:
        table = table_obstacle(table_plane)
        obstacles.append(table)
        n, off = np.asarray(table.plane[:3]), table.plane[3]
        if abs(n[2]) > 1e-6:
            floor = _plane_height(n, off)
    cell = max(4.0, 3.0 * float(spacing_mm))
    big = sorted((np.asarray(p, dtype=float) for p in pieces if len(p) >= min_points), key=len, reverse=True)
    for k, pts in enumerate(big, start=1):
        v, t = columns(pts, cell, floor, pad_mm=float(spacing_mm))
        obstacles.append(Obstacle(f"fixture_{k}", "mesh", v, t))
    return obstacles


def moved_obstacles(obstacles: list[Obstacle], T: np.ndarray) -> list[Obstacle]:
    """The cell as it will be once the part is moved by ``T`` (4×4, mm, base frame): the
    part and the fixtures that hold it (every mesh obstacle) move with it, the table (a
    half-space) stays."""
    r, t = np.asarray(T, dtype=float)[:3, :3], np.asarray(T, dtype=float)[:3, 3]
    return [o if o.kind == "halfspace" else
            Obstacle(o.name, o.kind, o.vertices @ r.T + t, o.triangles, o.plane, o.exempt) for o in obstacles]


# ------------------------------------------------------------------------- files
def write_environment(out_dir: str | Path, obstacles: list[Obstacle], part_file: str = "mesh.ply") -> Path:
    """``out_dir/environment.json`` and ``out_dir/obstacles/NAME.ply`` for the mesh
    obstacles other than the part (the part is ``part_file``, written by the job)."""
    from ..meshio import write_triangle_mesh
    import open3d as o3d

    out_dir = Path(out_dir)
    items: list[dict[str, Any]] = []
    for ob in obstacles:
        item: dict[str, Any] = {"name": ob.name, "kind": ob.kind, "exempt": list(ob.exempt)}
        if ob.kind == "halfspace":
            item["plane"] = [round(v, 9) for v in ob.plane]
        elif ob.name == "part":
            item["file"] = part_file
        else:
            rel = f"obstacles/{ob.name}.ply"
            m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(ob.vertices),
                                          o3d.utility.Vector3iVector(ob.triangles.astype(np.int32)))
            write_triangle_mesh(m, out_dir / rel)
            item["file"] = rel
        items.append(item)
    doc = {"schema": ENV_SCHEMA, "units": "mm", "frame": "robot_base", "obstacles": items}
    return write_text(out_dir / ENV_FILE, json.dumps(doc, indent=1) + "\n")


def read_environment(path: str | Path) -> list[Obstacle]:
    """The obstacles of an ``environment.json`` (NdiError naming what is wrong)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise NdiError(f"cannot read the cell's obstacles {path}: {e}",
                       "re-run `ndi-studio plan`, which writes environment.json beside plan.json") from None
    if not isinstance(doc, dict) or doc.get("schema") != ENV_SCHEMA or not isinstance(doc.get("obstacles"), list):
        raise NdiError(f"{path} is not an NDI Studio environment file (schema {ENV_SCHEMA})",
                       "re-run `ndi-studio plan`, which writes it")
    out = []
    for item in doc["obstacles"]:
        try:
            ob = _read_obstacle(path, item)
        except (KeyError, TypeError, ValueError) as e:
            raise NdiError(f"{path}: obstacle {item!r:.80} is malformed ({e})",
                           "re-run `ndi-studio plan`, which writes it") from None
        _check_bound(path, ob)
        out.append(ob)
    return out


def _read_obstacle(path: Path, item: dict[str, Any]) -> Obstacle:
    """One obstacle entry of ``path`` (its mesh file relative to ``path``'s folder);
    NdiError for an unknown kind or a file that is no mesh, KeyError/TypeError/ValueError
    for a malformed entry."""
    from ..meshio import MESH_EXTENSIONS, read_triangle_mesh

    name, kind = str(item["name"]), item["kind"]
    if kind not in KINDS:
        raise NdiError(f"{path}: obstacle {name!r} has kind {kind!r}; the kinds are "
                       + " and ".join(repr(k) for k in KINDS),
                       "describe it as a mesh (\"kind\": \"mesh\", \"file\": a .ply, .stl or .obj) or as a "
                       "half-space (\"kind\": \"halfspace\", \"plane\": [nx, ny, nz, offset])")
    exempt = tuple(str(e) for e in item.get("exempt", ()))
    if kind == "halfspace":
        return Obstacle(name, "halfspace", plane=tuple(item["plane"]), exempt=exempt)
    if not isinstance(item["file"], str):
        raise TypeError(f"'file' must be a path, got {item['file']!r:.40}")
    try:
        m = read_triangle_mesh(path.parent / item["file"])
    except NdiError as e:
        raise NdiError(f"{path}: the file of obstacle {name!r} is not a mesh Open3D reads: {e.message}",
                       f"give a triangle mesh ({', '.join(MESH_EXTENSIONS)}) in mm, robot base frame") from None
    return Obstacle(name, "mesh", np.asarray(m.vertices), np.asarray(m.triangles), exempt=exempt)


def _check_bound(path: Path, ob: Obstacle) -> None:
    """NdiError for an obstacle farther than :data:`CELL_BOUND_MM` from the robot base."""
    if ob.kind == "halfspace":
        far = abs(ob.plane[3])                      # n is a unit vector: the plane's distance from the base
    else:
        far = float(np.abs(ob.vertices).max())
    if far > CELL_BOUND_MM:
        raise NdiError(f"{path}: obstacle {ob.name!r} reaches {far:.6g} mm from the robot base; obstacles must lie "
                       f"within {CELL_BOUND_MM / 1000:g} m of it (mm, robot base frame)",
                       "check the units (mm, not m) and the coordinates; cut an obstacle larger than the cell "
                       "down to the part of it near the robot")
