"""The parameters of meshing and repair (:class:`MeshParams`) and the base frame's up.
Units mm."""

from __future__ import annotations

from dataclasses import dataclass

from ..types import DEFAULT_SCAN_WIDTH

UP = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class MeshParams:
    """Meshing parameters. Lengths mm.

    spacing: point spacing to use (None: measured). radius_factors: ball radii in
    spacings (a radius must exceed half the largest gap to bridge it).
    normal_neighbors: k of the PCA normals. denoise: move each point along its normal
    onto the plane of its k neighbours (cuts scanner noise ~sqrt(k) times; without it
    the noise roughness inflates the area by ~2 (noise/spacing)^2). up: the side the
    normals face.
    min_component_fraction: drop mesh components below this fraction of the largest.
    scan_width: the probe's scan width w (mm; take it from the cell). gap_fraction: a
    boundary loop inside the part (not a component's outer loop) less than
    ``gap_fraction x scan_width`` across (its largest extent; w/2 = 16 mm by default)
    is a data gap, not a hole: it is filled (:func:`fill_loop`) and reported; a larger
    one is a real hole and is kept (the decomposition splits around it). fill_gaps:
    False keeps every loop (segmentation's own repair of a given mesh).
    bridge_factor: on a meshed scan, triangles with an edge longer than this many
    spacings span a region without points (ball pivoting bridged it); with the filled
    triangles they make the reported ``filled_gaps`` when they lie inside the part
    (touch no boundary) and the scanner did not measure there: no measured point lies
    within ``gap_empty_factor`` spacings of some point of it, or it covers over
    ``gap_area_factor`` square spacings. Anything smaller (a pinhole ball pivoting
    left between measured points, a few spacings across) is meshing, not missing data:
    it is filled and only counted (``RepairStats.pinholes_filled``).
    """

    spacing: float | None = None
    radius_factors: tuple[float, ...] = (1.5, 2.5, 4.0)
    normal_neighbors: int = 16
    denoise: bool = True
    up: tuple[float, float, float] = UP
    min_component_fraction: float = 0.01
    scan_width: float = DEFAULT_SCAN_WIDTH
    gap_fraction: float = 0.5
    fill_gaps: bool = True
    bridge_factor: float = 2.5
    gap_empty_factor: float = 2.5
    gap_area_factor: float = 100.0

    def max_gap_diameter(self) -> float:
        """Interior loops narrower than this (mm) are filled: ``gap_fraction x scan_width``."""
        return float(self.gap_fraction * self.scan_width) if self.fill_gaps else 0.0
