"""Reading and writing triangle meshes (PLY, STL, OBJ) with clear errors.

Meshes are Open3D ``TriangleMesh`` objects; coordinates in mm unless stated.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import open3d as o3d

from .atomic import native_stderr_silenced, write_with
from .errors import NdiError

MESH_EXTENSIONS = (".ply", ".stl", ".obj")


def read_triangle_mesh(path: str | Path) -> o3d.geometry.TriangleMesh:
    """Read a triangle mesh; raise NdiError if missing, unreadable, faceless or non-finite."""
    path = Path(path)
    if not path.exists():
        raise NdiError(f"{path} does not exist", "check the file name")
    if path.suffix.lower() not in MESH_EXTENSIONS:
        what = f"unsupported mesh format {path.suffix!r}" if path.suffix else "no mesh file extension"
        raise NdiError(f"{path}: {what}", f"use one of {', '.join(MESH_EXTENSIONS)}")
    if path.stat().st_size == 0:
        raise NdiError(f"{path} is empty", "give a mesh file with vertices and triangles")
    if path.suffix.lower() == ".ply":
        from .scan.importer import ply_header

        ply_header(path)  # a truncated copy is refused, not read in part
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        mesh = o3d.io.read_triangle_mesh(str(path))  # Open3D's own warnings go to stdout
    if len(mesh.triangles) == 0:
        raise NdiError(f"{path} has no triangles (unreadable, or a point cloud)",
                       "give a triangle mesh, or mesh a scan first with `ndi-studio mesh`")
    v = np.asarray(mesh.vertices)
    if not np.isfinite(v).all():
        raise NdiError(f"{path} has NaN or infinite vertex coordinates", "clean the file or re-export it")
    return mesh


def write_triangle_mesh(mesh: o3d.geometry.TriangleMesh, path: str | Path) -> Path:
    """Write a mesh atomically (binary PLY/STL/OBJ chosen by extension)."""
    nv, nt = len(mesh.vertices), len(mesh.triangles)

    def check(tmp: Path) -> str | None:
        if tmp.suffix.lower() == ".ply":
            from .scan.importer import ply_header

            try:
                counts = ply_header(tmp)
            except NdiError as e:
                return e.message
            if counts.get("vertex") != nv or counts.get("face", 0) != nt:
                return f"it holds {counts} instead of {nv} vertices and {nt} faces"
            return None
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            back = o3d.io.read_triangle_mesh(str(tmp))
        return None if len(back.triangles) == nt else f"{len(back.triangles)} of {nt} triangles read back"

    def write(tmp: Path) -> bool:
        with native_stderr_silenced():
            return o3d.io.write_triangle_mesh(str(tmp), mesh, write_ascii=False)

    return write_with(path, write, check)
