"""The scan -> mesh -> segments chain (paper Sec. III-A) and its one set of parameters.

:func:`chain_params` is the one composition ``ndi-studio plan``, ``mesh``,
``segment``, the window and the benchmarks use, so every caller meshes a scan the
same way (thinned to :data:`MESH_SPACING`, data gaps under w/2 filled, cells and
slivers sized from the probe). :func:`mesh_scan` cleans and meshes an imported scan;
:func:`scan_to_mesh` and :func:`scan_to_segments` are the same from a file.
Units mm, robot base frame.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any

import open3d as o3d

from ..geometry import jsonable
from ..scan.clean import clean_scan
from ..scan.clean_params import CleanParams
from ..scan.importer import Scan, load_scan
from ..scan.mesh_params import MeshParams
from ..scan.meshing import MeshReport, mesh_points, mesh_quality
from ..scan.repair import repair_mesh
from ..segment.decomposition import Segment, SegmentParams, SegmentReport, decompose
from ..types import DEFAULT_BREADTH, DEFAULT_MESH_SPACING, DEFAULT_SCAN_WIDTH

log = logging.getLogger(__name__)




@dataclass
class PipelineResult:
    """Everything the scan-to-segments chain made and measured (mm, base frame)."""

    mesh: o3d.geometry.TriangleMesh
    segments: list[Segment]
    scan: dict[str, Any]
    clean: Any
    mesh_report: Any
    segment_report: SegmentReport | None = None
    seconds: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return jsonable({
            "scan": self.scan,
            "clean": self.clean.to_dict(),
            "mesh": self.mesh_report.to_dict(),
            "segmentation": None if self.segment_report is None else self.segment_report.to_dict(),
            "segments": [s.to_dict() for s in self.segments],
            "seconds": self.seconds,
        })


#: the point spacing (mm) a denser scan is thinned to before meshing, by ``plan`` and
#: ``mesh`` alike: 0.5 mm keeps the rounded corners and thin edges the edge passes follow
MESH_SPACING = DEFAULT_MESH_SPACING


def chain_params(scan_width: float = DEFAULT_SCAN_WIDTH, breadth: float = DEFAULT_BREADTH, *,
                 mesh_spacing: float | None = MESH_SPACING, notch_cuts: bool = True, station_step: float = 1.0, min_cell_area: float | None = None,
                 remove_table: bool = True, max_slope_deg: float | None = 80.0):
    """(CleanParams, MeshParams, SegmentParams) of the scan -> mesh -> segments chain.

    The one composition ``ndi-studio plan``, ``mesh`` and ``segment`` all use, so the
    standalone commands give the segments the plan job gets: the scan thinned to
    ``mesh_spacing`` (None keeps every point), data gaps under ``scan_width / 2``
    filled, cells and slivers sized from the probe's width and breadth (mm).
    """
    clean = CleanParams(target_spacing=mesh_spacing, remove_table=remove_table, max_slope_deg=max_slope_deg,
                        report_cluster_mm2=float(scan_width) * float(breadth))
    mesh = MeshParams(scan_width=float(scan_width))
    seg = SegmentParams(station_step=station_step, scan_width=float(scan_width), breadth=float(breadth),
                        min_cell_area=min_cell_area, notch_cuts=notch_cuts)
    return clean, mesh, seg


def scan_to_mesh(source, *, units: str | None = None, hand_eye: Any = None, roi=None,
                 clean=None, mesh=None) -> PipelineResult:
    """Import (path or :class:`~ndi_studio.scan.importer.Scan`), clean, mesh
    (:func:`mesh_scan`). Returns a :class:`PipelineResult` without segments."""
    t = time.perf_counter()
    scan = source if isinstance(source, Scan) else load_scan(source, units=units, hand_eye=hand_eye)
    return mesh_scan(scan, roi, clean, mesh, import_s=time.perf_counter() - t)


def mesh_scan(scan: Scan, roi=None, clean: CleanParams | None = None, mesh: MeshParams | None = None,
              import_s: float = 0.0) -> PipelineResult:
    """Clean an imported scan and mesh it: a point cloud by ball pivoting, a mesh input
    cleaned and repaired. Returns a :class:`PipelineResult` without segments."""
    clean = clean if clean is not None else CleanParams()
    mesh = mesh if mesh is not None else MeshParams()
    sec: dict[str, float] = {"import": import_s}
    t = time.perf_counter()
    part, crep = clean_scan(scan, clean, roi)
    sec["clean"] = time.perf_counter() - t
    t = time.perf_counter()
    if scan.is_mesh:
        fixed, st = repair_mesh(part, mesh, spacing=mesh.spacing)
        mrep = mesh_quality(fixed, MeshReport(points_in=len(part.vertices), repair=st))
        mrep.points_used = mrep.vertices - st.hole_vertices_added
        mrep.spacing = crep.spacing
    else:
        fixed, mrep = mesh_points(part, mesh)
    sec["mesh"] = time.perf_counter() - t
    log.info(mrep.summary())
    return PipelineResult(fixed, [], scan.to_dict(), crep, mrep, None, sec)


def scan_to_segments(source, *, units: str | None = None, hand_eye: Any = None, roi=None,
                     clean=None, mesh=None, segment: SegmentParams | None = None) -> PipelineResult:
    """Import, clean, mesh and segment a scan: the convenience the ``plan`` step calls.

    ``source``: a scan file (PLY / PCD / XYZ / PTS cloud, PLY / STL / OBJ mesh) or a
    :class:`~ndi_studio.scan.importer.Scan`. Raises NdiError on bad input.
    """
    res = scan_to_mesh(source, units=units, hand_eye=hand_eye, roi=roi, clean=clean, mesh=mesh)
    t = time.perf_counter()
    res.segments, res.segment_report = decompose(res.mesh, segment if segment is not None else SegmentParams())
    res.seconds["segment"] = time.perf_counter() - t
    return res
