"""The parameters of cleaning (:class:`CleanParams`) and its report (:class:`CleanReport`). Units mm, mm²; counts are points (vertices for a mesh)."""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np


@dataclass(frozen=True)
class CleanParams:
    """Cleaning parameters (lengths mm, angles degrees); see the module docstring."""

    outlier_neighbors: int = 16
    outlier_std_ratio: float = 3.0
    outlier_spacing_factor: float = 2.0
    target_spacing: float | None = None
    remove_table: bool = True
    table_tolerance: float = 2.5
    table_max_tilt_deg: float = 30.0
    table_min_fraction: float = 0.05
    table_max_below_fraction: float = 0.05
    table_clear_height: float | None = None
    table_max_rise_fraction: float = 0.2
    table_max_climb_area: float = 50.0
    ransac_iterations: int = 400
    max_slope_deg: float | None = 80.0
    slope_neighbors: int = 12
    cluster_gap: float | None = None
    cluster_gap_factor: float = 2.5
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    seed: int = 0
    remnant_fraction: float = 0.5
    second_part_fraction: float = 0.25
    #: removed clusters (not the table, not a fixture under the part) at least this
    #: large (mm², about a probe footprint w × b) are listed in ``dropped_clusters``
    report_cluster_mm2: float = 320.0
    #: a cloud whose median neighbourhood surface variation exceeds this is refused as
    #: not a surface (None: no test); see :func:`_check_sheet`
    max_surface_variation: float | None = 0.1
    #: keep the cluster with a point nearest this place (mm, base frame) instead of
    #: the largest one: how ``--keep-all`` plans each listed piece as its own part
    part_at: tuple[float, float, float] | None = None
    #: the listed pieces (``dropped_clusters``) are planned as parts of their own, so
    #: the remnant guard weighs only the smaller removed clusters
    separate_parts: bool = False


@dataclass
class CleanReport:
    """What cleaning removed and what it kept. Counts are points (vertices for a mesh)."""

    kind: str = "point_cloud"
    input_points: int = 0
    input_triangles: int = 0
    spacing: float = 0.0
    roi: list[float] | None = None
    removed_by_roi: int = 0
    removed_outliers: int = 0
    voxel_size: float | None = None
    removed_by_voxel: int = 0
    table_plane: list[float] | None = None
    table_tilt_deg: float | None = None
    table_support: dict[str, Any] | None = None
    rejected_planes: list[dict[str, Any]] = field(default_factory=list)
    removed_table: int = 0
    removed_below_table: int = 0
    removed_steep: int = 0
    clusters: int = 0
    selection: str = ""
    removed_clusters: int = 0
    removed_cluster_points: int = 0
    largest_removed_cluster: dict[str, Any] | None = None
    removed_support_clusters: int = 0
    removed_support_points: int = 0
    removed_other_points: int = 0
    removed_other_size: float = 0.0
    second_cluster: dict[str, Any] | None = None
    #: every removed cluster of at least ``report_cluster_mm2`` that is neither the
    #: table nor a fixture under the part: {points, area_mm2 (estimated for a point
    #: cloud: points × spacing²), centre, at (a point of the piece: ``part_at`` selects
    #: it), bounds}, largest first (at most 20)
    dropped_clusters: list[dict[str, Any]] = field(default_factory=list)
    kept_points: int = 0
    kept_triangles: int = 0
    kept_area: float | None = None
    kept_bounds: list[list[float]] = field(default_factory=list)
    remnant: bool = False
    remnant_reasons: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    #: the points (N, 3) mm of each removed piece that is not the table (fixtures,
    #: clamps, other parts; at least 5 points, at most the 50 largest), kept as the cell's
    #: obstacles (:mod:`ndi_studio.postproc.obstacles`); not written to the report
    removed_pieces: list[Any] = field(default_factory=list, repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: copy.deepcopy(getattr(self, f.name)) for f in fields(self) if f.name != "removed_pieces"}

    def keep_pieces(self, pieces: list[Any], min_points: int = 5, max_pieces: int = 50) -> None:
        """Keep the removed pieces (arrays of points) as obstacles: the largest first."""
        big = sorted((p for p in pieces if len(p) >= min_points), key=len, reverse=True)
        self.removed_pieces = [np.asarray(p, dtype=float).copy() for p in big[:max_pieces]]

    def summary(self) -> str:
        unit = "vertices" if self.kind == "mesh" else "points"
        parts = [f"clean ({self.kind}): {self.input_points} {unit} in"]
        if self.roi is not None:
            parts.append(f"ROI removed {self.removed_by_roi}")
        if self.removed_outliers:
            parts.append(f"outliers {self.removed_outliers}")
        if self.voxel_size:
            parts.append(f"voxel {self.voxel_size:g} mm merged {self.removed_by_voxel}")
        if self.table_plane is not None:
            parts.append(f"table plane (tilt {self.table_tilt_deg:.1f}°) {self.removed_table} + "
                         f"{self.removed_below_table} below it")
        else:
            parts.append("no table plane found")
        if self.removed_steep:
            parts.append(f"steep faces {self.removed_steep}")
        parts.append(f"{self.clusters} cluster(s), kept {self.selection}; removed {self.removed_clusters} "
                     f"other cluster(s) ({self.removed_cluster_points} {unit})")
        lo, hi = self.kept_bounds if self.kept_bounds else ([0, 0, 0], [0, 0, 0])
        size = " x ".join(f"{h - l:.0f}" for l, h in zip(lo, hi))
        area = f", area {self.kept_area:.0f} mm²" if self.kept_area else ""
        parts.append(f"part: {self.kept_points} {unit}, {size} mm{area}")
        text = "; ".join(parts)
        if self.remnant:
            text += "\n" + "\n".join(f"WARNING: {r}" for r in self.remnant_reasons)
        return text
