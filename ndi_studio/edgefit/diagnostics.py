"""What the edge-fit planner decided for one segment, typed.

:class:`EdgeFitDiagnostics` is the planner's part of a segment's plan.json
``diagnostics`` (keys of ``shared/coverage-model.md``): :meth:`~EdgeFitDiagnostics.to_dict`
writes them in the file's order, :meth:`~EdgeFitDiagnostics.from_dict` reads them back
from a plan (the window draws the corners, edges and Bézier control points from it).
Later steps add their own keys beside these (``run_way``, ``refinement``, ``uncovered``,
the robot's); they are kept by :class:`~ndi_studio.types.SegmentPlan` as they are.
Lengths mm, angles degrees, points in the base frame.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np


@dataclass
class CornerDiagnostics:
    """The four corners: where they came from (``detected``, ``operator``, ``extreme``…),
    their positions on the outer loop, the input mesh's vertex ids, base-frame points,
    turning angles, and the loop positions of the v1 extremes of a fallback split."""

    source: str
    loop_positions: list[int]
    vertex_ids: list[int]
    points: list[list[float]]
    turn_deg: list[float]
    extreme_positions: list[int]

    @property
    def array(self) -> np.ndarray:
        """(4, 3) corner points, mm."""
        return np.asarray(self.points, dtype=float).reshape(-1, 3)


@dataclass
class EdgeFitDiagnostics:
    """One segment's planner figures (see the module docstring). ``edges`` holds ``E1``
    and ``E2`` (each the Bézier fit: order, control points, residuals, vertex range) and
    ``loop_edges``; ``boundary`` and ``mesh`` the sizes of the outer loop and the mesh."""

    method: str
    axes: dict[str, Any]
    direction: dict[str, Any]
    boundary: dict[str, Any]
    corners: CornerDiagnostics
    edges: dict[str, Any]
    n_passes: int
    curvilinear_width_mm: float
    projected_width_mm: float
    max_projected_width_mm: float
    width_station_v1_mm: float
    spacing_mm: float
    shift_mm: dict[str, float]
    shifted_fit_max_mm: list[float]
    edge_guide_mm: list[float]
    spacing_mode: str
    end_turns: Any
    pieces: int
    dropped_passes: list[int]
    split_passes: list[int]
    end_shrinks: int
    headlands: list[dict[str, Any]]
    fallback: bool
    warnings: list[str]
    mesh: dict[str, int]
    #: pass pieces ended where they met a neighbouring pass (:mod:`.meetings`)
    met_pieces: int = 0

    def to_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["corners"] = {f.name: getattr(self.corners, f.name) for f in fields(self.corners)}
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "EdgeFitDiagnostics | None":
        """The planner's figures in a segment's diagnostics; None when the segment was not
        planned by the edge-fit method (a baseline's, or a plan from another tool)."""
        if d.get("method") != "edgefit":
            return None
        try:
            kw = {f.name: d[f.name] for f in fields(cls)}
            kw["corners"] = CornerDiagnostics(**{f.name: d["corners"][f.name] for f in fields(CornerDiagnostics)})
        except (KeyError, TypeError):
            return None
        return cls(**kw)

    def bezier_control_points(self) -> dict[str, np.ndarray]:
        """``{"E1": (n+1, 3), "E2": (m+1, 3)}`` control points of the two edge fits, mm."""
        return {k: np.asarray(self.edges[k]["control_points"], dtype=float) for k in ("E1", "E2")}
