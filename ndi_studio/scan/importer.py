"""Import: read a scan (point cloud or mesh), fix its units, bring it into the base frame.

Paper, Sec. III-A: the part is imaged by a laser / structured-light scanner ("an
as-manufactured, as-fixtured point cloud") and transformed into the robot base frame
with the hand-eye calibration.

Inputs
- point clouds: PLY (no faces), PCD, XYZ / PTS (ASCII ``x y z [nx ny nz]``; a leading
  line holding only the point count, as PTS files have, is skipped; ``#`` comments
  allowed; rows of 4, 5 or 7+ numbers keep the first three as x y z);
- meshes: PLY (with faces), STL, OBJ. A mesh skips meshing later but is still cleaned
  and segmented.

Units: ``units="mm"`` or ``"m"``; with ``None`` the unit is guessed from the extent (a
scan at most :data:`METRES_IF_EXTENT_BELOW` units across is taken as metres: a part a
few "mm" across would not be scanned for a robot cell) and the guess is recorded.

Frame: scans come in the camera frame; ``hand_eye`` gives ``T_base_camera`` (a 4 x 4
array in mm, a path to ``hand_eye.json``, or ``None`` to read
``calibration/hand_eye.json`` in the working folder if it exists, else identity with a
one-time :class:`CalibrationWarning`). After import everything is **mm, robot base
frame**.

Errors: a missing, empty or unreadable file, an unsupported extension, NaN / infinite
coordinates, a point cloud of fewer than :data:`MIN_POINTS` points, a mesh with no
faces: each raises :class:`~ndi_studio.errors.NdiError` saying what was wrong. Nothing
here keeps state between calls, so a bad file never affects the next one.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import open3d as o3d

from ..errors import NdiError, quoted
from .handeye_frame import DEFAULT_PATH, apply_transform, hand_eye_verdict, read_hand_eye, validate_transform

log = logging.getLogger(__name__)

POINT_EXTENSIONS = (".ply", ".pcd", ".xyz", ".pts")
MESH_EXTENSIONS = (".ply", ".stl", ".obj")
SUPPORTED = tuple(sorted(set(POINT_EXTENSIONS + MESH_EXTENSIONS)))
#: a point cloud needs at least this many points to be meshed meaningfully
MIN_POINTS = 300
#: with no --units, a scan at most this many units across is taken to be in metres
METRES_IF_EXTENT_BELOW = 10.0
_SCALE = {"mm": 1.0, "m": 1000.0}
#: a scan wider than this (mm, after units) is refused: no inspection cell is that
#: large, the units are wrong (a file in mm read with --units m)
MAX_EXTENT_MM = 50_000.0
#: a scan smaller than this across (mm, after units) is no part: most likely metres read as mm
MIN_EXTENT_MM = 5.0


class CalibrationWarning(UserWarning):
    """No hand-eye calibration was found; the scan was taken as already in the base frame."""


@dataclass
class Scan:
    """A scan after import: mm, robot base frame.

    points: (N, 3) float (mesh vertices for a mesh); normals: (N, 3) or None;
    triangles: (T, 3) int for a mesh, None for a point cloud. ``units_read`` is the
    unit of the file ("mm" / "m"), ``units_assumed`` True if it was guessed.
    ``T_base_camera`` (mm) is the transform applied; ``frame_source`` says where it came
    from. ``notes`` are the human-readable assumptions made.
    """

    source: str
    points: np.ndarray
    normals: np.ndarray | None = None
    triangles: np.ndarray | None = None
    units_read: str = "mm"
    units_assumed: bool = False
    T_base_camera: np.ndarray = field(default_factory=lambda: np.eye(4))
    frame_source: str = "given"
    notes: list[str] = field(default_factory=list)

    @property
    def is_mesh(self) -> bool:
        return self.triangles is not None

    @property
    def n_points(self) -> int:
        return int(len(self.points))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.points.min(axis=0), self.points.max(axis=0)

    def to_point_cloud(self) -> o3d.geometry.PointCloud:
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(self.points))
        if self.normals is not None:
            pc.normals = o3d.utility.Vector3dVector(self.normals)
        return pc

    def to_mesh(self) -> o3d.geometry.TriangleMesh:
        if self.triangles is None:
            raise NdiError(f"{self.source} is a point cloud, not a mesh", "mesh it first (`ndi-studio mesh`)")
        return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(self.points),
                                         o3d.utility.Vector3iVector(self.triangles.astype(np.int32)))

    def to_dict(self) -> dict[str, Any]:
        lo, hi = self.bounds()
        return {
            "source": self.source,
            "kind": "mesh" if self.is_mesh else "point_cloud",
            "points": self.n_points,
            "triangles": 0 if self.triangles is None else int(len(self.triangles)),
            "has_normals": self.normals is not None,
            "units_read": self.units_read,
            "units_assumed": self.units_assumed,
            "frame_source": self.frame_source,
            "T_base_camera": [[float(x) for x in row] for row in self.T_base_camera],
            "bounds_mm": [[float(x) for x in lo], [float(x) for x in hi]],
            "notes": list(self.notes),
        }


# --------------------------------------------------------------------------------------
# readers (native units, native frame)


_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
              "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}


def _plural(name: str) -> str:
    return {"vertex": "vertices", "face": "faces"}.get(name, name + "s")


def ply_layout(path: Path) -> tuple[str, int, list[tuple[str, int, int, int]]]:
    """The header of a PLY file: (format, header bytes, [(element, count, fixed row
    bytes, list properties)]). For a list property the row size counts its length
    byte(s) and three items (a triangle), the least a face row of a mesh holds."""
    with open(path, "rb") as fh:
        head = fh.read(65536)
    if not head.startswith(b"ply"):
        raise NdiError(f"{path} is not a PLY file (no 'ply' magic line)", "check the file or its extension")
    end = head.find(b"end_header")
    if end < 0:
        raise NdiError(f"{path}: PLY header has no end_header line (truncated or corrupt file)",
                       "re-export or copy the file again")
    nl = head.find(b"\n", end)
    header_bytes = (nl + 1) if nl >= 0 else len(head)
    fmt, elems = "", []
    for line in head[:end].decode("ascii", errors="replace").splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0] == "format":
            fmt = parts[1]
        elif len(parts) == 3 and parts[0] == "element":
            try:
                n = int(parts[2])
            except ValueError:
                raise NdiError(f"{path}: bad PLY header line {line!r}", "re-export the file") from None
            if n < 0:
                raise NdiError(f"{path}: PLY header declares {n} {parts[1]}s", "re-export the file")
            elems.append([parts[1], n, 0, 0])
        elif parts and parts[0] == "property" and elems:
            if len(parts) >= 5 and parts[1] == "list":
                elems[-1][2] += _PLY_SIZES.get(parts[2], 1) + 3 * _PLY_SIZES.get(parts[3], 4)
                elems[-1][3] += 1
            elif len(parts) >= 3:
                elems[-1][2] += _PLY_SIZES.get(parts[1], 4)
    return fmt, header_bytes, [tuple(e) for e in elems]


def ply_header(path: Path) -> dict[str, int]:
    """Element counts of a PLY header ({"vertex": N, "face": M, ...}), after checking
    that the file holds as much data as its header declares (a copy cut off part-way
    must not be planned as part of the part)."""
    fmt, header_bytes, elems = ply_layout(path)
    counts = {name: n for name, n, _, _ in elems}
    size = path.stat().st_size
    declared = ", ".join(f"{n:,} {name if n == 1 else _plural(name)}" for name, n, _, _ in elems)
    if fmt.startswith("binary"):
        need = header_bytes + sum(n * row for _, n, row, _ in elems)
        if size < need:
            raise NdiError(f"{path} is truncated: its header declares {declared} ({need:,} bytes), "
                           f"the file holds {size:,} bytes ({100.0 * size / max(need, 1):.0f} %)",
                           "copy or export the scan again; a cut-off file would be planned as part of the part")
    elif fmt == "ascii":
        with open(path, "rb") as fh:
            fh.seek(header_bytes)
            rows = sum(1 for ln in fh if ln.strip())
        need_rows = sum(n for _, n, _, _ in elems)
        if rows < need_rows:
            raise NdiError(f"{path} is truncated: its header declares {declared} ({need_rows:,} rows), "
                           f"the file holds {rows:,}",
                           "copy or export the scan again; a cut-off file would be planned as part of the part")
        _check_ascii_rows(path, header_bytes)
    return counts


def _check_ascii_rows(path: Path, header_bytes: int, rows: int = 50) -> None:
    """NdiError when the first data rows of an ASCII PLY are not numbers (the reader
    would read them as NaN or as coinciding points and name the wrong cause)."""
    with open(path, "rb") as fh:
        fh.seek(header_bytes)
        for k, raw in enumerate(fh):
            if k >= rows:
                break
            line = raw.decode("utf-8", errors="replace").strip()
            if not line:
                continue
            for tok in line.split():
                try:
                    float(tok)
                except ValueError:
                    raise NdiError(f"{path} is an ASCII PLY whose data cannot be read: row {k + 1} after the header "
                                   f"is {quoted(line)}, not numbers",
                                   "re-export the scan (ASCII or binary PLY, one vertex per row)") from None


def _read_ascii_points(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError:
        raise NdiError(f"{path} is not an ASCII point file (binary content)",
                       "XYZ / PTS files hold one point per line: x y z [nx ny nz]") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith(("#", "//"))]
    if lines and len(lines[0].split()) == 1:  # PTS point-count line
        lines = lines[1:]
    if not lines:
        raise NdiError(f"{path} holds no points", "give a file with one point per line: x y z [nx ny nz]")
    ncol = len(lines[0].replace(",", " ").split())
    if ncol < 3:
        raise NdiError(f"{path}: the first point line has {ncol} number(s); need at least x y z")
    try:
        data = np.loadtxt([ln.replace(",", " ") for ln in lines], dtype=float, ndmin=2)
    except ValueError as e:
        raise NdiError(f"{path}: cannot parse the point lines ({e})",
                       "every line must hold the same count of numbers: x y z [nx ny nz]") from None
    pts = data[:, :3]
    normals = data[:, 3:6] if data.shape[1] == 6 else None
    return pts, normals


def _obj_has_vertices_only(path: Path) -> bool:
    has_v = has_f = False
    with open(path, "r", encoding="utf-8", errors="replace") as fh:
        for line in fh:
            has_v |= line.startswith("v ")
            has_f |= line.startswith("f ")
            if has_f:
                return False
    return has_v


def _read_native(path: Path) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(points, normals or None, triangles or None) in the file's units and frame."""
    ext = path.suffix.lower()
    is_mesh = ext in (".stl", ".obj") or (ext == ".ply" and ply_header(path).get("face", 0) > 0)
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        if is_mesh:
            mesh = o3d.io.read_triangle_mesh(str(path), enable_post_processing=False)
            if len(mesh.vertices) and len(mesh.triangles):
                mesh.remove_duplicated_vertices()  # STL stores a triangle soup
            pts = np.asarray(mesh.vertices, dtype=float).copy()
            tri = np.asarray(mesh.triangles, dtype=np.int64).copy()
            if len(pts) == 0 and ext == ".obj" and _obj_has_vertices_only(path):
                raise NdiError(f"{path} is a mesh file with no faces (vertices only)",
                               "give a triangle mesh, or the scan's point cloud (PLY/PCD/XYZ)")
            if len(pts) == 0:
                raise NdiError(f"{path}: no vertices could be read (unreadable or corrupt {ext} file)",
                               "re-export the mesh")
            if len(tri) == 0:
                raise NdiError(f"{path} is a mesh file with no faces",
                               "give a triangle mesh, or the scan's point cloud (PLY/PCD/XYZ)")
            return pts, None, tri
        if ext in (".xyz", ".pts"):
            pts, normals = _read_ascii_points(path)
            return pts, normals, None
        pc = o3d.io.read_point_cloud(str(path), remove_nan_points=False, remove_infinite_points=False)
        pts = np.asarray(pc.points, dtype=float).copy()
        if len(pts) == 0:
            raise NdiError(f"{path}: no points could be read (unreadable, corrupt or empty {ext} file)",
                           "re-export the scan")
        normals = np.asarray(pc.normals, dtype=float).copy() if pc.has_normals() else None
        return pts, normals, None


# --------------------------------------------------------------------------------------
# units and frame


def guess_units(points: np.ndarray) -> tuple[str, str]:
    """("mm" | "m", why) from the extent of ``points``."""
    extent = float(np.ptp(points, axis=0).max()) if len(points) else 0.0
    if extent <= METRES_IF_EXTENT_BELOW:
        return "m", (f"units assumed metres: the scan is {extent:.4g} units across, which would be "
                     f"{extent:.4g} mm in mm (pass --units mm if that is really so)")
    return "mm", (f"units assumed mm: the scan is {extent:.4g} units across "
                  f"({extent / 1000.0:.4g} m; pass --units m if it is in metres)")


def resolve_hand_eye(hand_eye: Any) -> tuple[np.ndarray, str]:
    """(T_base_camera in mm, where it came from) for the ``hand_eye`` argument."""
    if hand_eye is None:
        if DEFAULT_PATH.is_file():
            return read_hand_eye(DEFAULT_PATH), str(DEFAULT_PATH)
        warnings.warn(f"no hand-eye calibration ({DEFAULT_PATH} not found): scans are taken as already "
                      "in the robot base frame (identity transform)", CalibrationWarning, stacklevel=3)
        return np.eye(4), "identity (no calibration file)"
    if isinstance(hand_eye, (str, Path)):
        return read_hand_eye(hand_eye), str(hand_eye)
    return validate_transform(hand_eye, "hand_eye argument"), "given"


def scan_from_arrays(points, triangles=None, normals=None, *, units: str | None = "mm",
                     hand_eye: Any = np.eye(4), source: str = "<memory>") -> Scan:
    """Build a :class:`Scan` from arrays (same checks, unit and frame handling as files)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    tri = None if triangles is None else np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    nrm = None if normals is None else np.asarray(normals, dtype=float).reshape(-1, 3)
    if nrm is not None and len(nrm) != len(pts):
        nrm = None
    notes: list[str] = []
    bad = ~np.isfinite(pts).all(axis=1)
    if bad.any():
        raise NdiError(f"{source}: {int(bad.sum())} of {len(pts)} points have NaN or infinite coordinates",
                       "remove invalid points (scanner drop-outs) before import, or re-export the scan")
    if tri is not None and len(tri) and tri.min() >= 0 and tri.max() < len(pts):
        p = pts[tri]
        area2 = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
        if not (area2 > 1e-12 * max(float(np.ptp(pts, axis=0).max()), 1e-300) ** 2).any():
            raise NdiError(f"{source}: every triangle of the mesh is degenerate (zero area)", "check the mesh export")
    if tri is None:
        if len(pts) < MIN_POINTS:
            raise NdiError(f"{source}: only {len(pts)} points; at least {MIN_POINTS} are needed to mesh a surface",
                           "check that the export is complete (not a preview or a crop)")
    else:
        if len(tri) == 0:
            raise NdiError(f"{source}: the mesh has no faces", "give a triangle mesh or a point cloud")
        if tri.min() < 0 or tri.max() >= len(pts):
            raise NdiError(f"{source}: face indices out of range (corrupt mesh)", "re-export the mesh")
    if units is None:
        units, why = guess_units(pts)
        notes.append(why)
        log.info("%s: %s", source, why)
        assumed = True
    else:
        if units not in _SCALE:
            raise NdiError(f"unknown units {units!r}", "use mm or m")
        assumed = False
    pts = pts * _SCALE[units]
    T, frame_source = resolve_hand_eye(hand_eye)
    # (no calibration: resolve_hand_eye's CalibrationWarning says so, once)
    if not frame_source.startswith("identity") and frame_source != "given":
        verdict = hand_eye_verdict(frame_source)
        if verdict:
            notes.append(verdict)
            log.info("%s", verdict)
    pts, nrm = apply_transform(T, pts, nrm)
    extent = float(np.ptp(pts, axis=0).max())
    if 0.0 < extent < MIN_EXTENT_MM:
        alt = " (the file may be in metres: --units m)" if units == "mm" else ""
        raise NdiError(f"{source}: the scan is {extent:.3g} mm across in {units}: too small for a part to inspect{alt}",
                       "check --units and the hand-eye calibration")
    if extent > MAX_EXTENT_MM:
        alt = " (the file may be in mm: --units mm)" if units == "m" else ""
        raise NdiError(f"{source}: the scan is {extent / 1000:.0f} m across in {units}; no inspection cell is that "
                       f"large{alt}", "check --units and the hand-eye calibration")
    if extent > 10000.0:
        notes.append(f"the scan is {extent / 1000:.1f} m across: check --units")
    if extent <= 0.0:
        raise NdiError(f"{source}: all points coincide", "the scan holds no surface")
    return Scan(source, pts, nrm, tri, units, assumed, T, frame_source, notes)


def load_scan(path: str | Path, units: str | None = None, hand_eye: Any = None) -> Scan:
    """Read a point cloud or mesh; return it in mm in the robot base frame.

    ``units``: "mm", "m" or None (guess from the extent, recorded in ``Scan.notes``).
    ``hand_eye``: T_base_camera as a 4 x 4 array (mm), a path to ``hand_eye.json``, or
    None for ``calibration/hand_eye.json`` if present, else identity (warned once).
    """
    path = Path(path)
    if not path.exists():
        raise NdiError(f"{path} does not exist", "check the file name")
    if path.is_dir():
        raise NdiError(f"{path} is a folder, not a scan file")
    ext = path.suffix.lower()
    if ext not in SUPPORTED:
        raise NdiError(f"{path}: unsupported scan format {path.suffix or '(no extension)'!r}",
                       f"point clouds: {', '.join(POINT_EXTENSIONS)}; meshes: {', '.join(MESH_EXTENSIONS)}")
    if path.stat().st_size == 0:
        raise NdiError(f"{path} is empty (0 bytes)", "the export or copy did not finish; export the scan again")
    pts, normals, tri = _read_native(path)
    scan = scan_from_arrays(pts, tri, normals, units=units, hand_eye=hand_eye, source=str(path))
    log.info("%s: %s of %d points%s, units %s%s, frame: %s", path, "mesh" if scan.is_mesh else "cloud",
             scan.n_points, f" / {len(tri)} faces" if tri is not None else "", scan.units_read,
             " (assumed)" if scan.units_assumed else "", scan.frame_source)
    return scan
