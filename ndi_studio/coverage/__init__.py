"""The coverage model of shared/coverage-model.md — the project's one yardstick.

Steps, one module each: :mod:`.surface` (per-triangle precomputation of the mesh,
boundary edges, edge band), :mod:`.sweep` (sweep positions along a pass),
:mod:`.footprint` (water-column test and inspected box), :mod:`.judge` (figures).
Units: mm, mm², degrees at the surface, seconds; frame: the plan's (robot base).

Typical use::

    from ndi_studio.coverage import judge
    result = judge(mesh, plan, cell.speeds)
    print(result.to_dict())
"""

from .footprint import HoldResult, ModelConstants, column_holds, footprint_grid, inspected_by
from .judge import (CoverageResult, PassCoverage, as_surface, between_pass_transit, judge, judge_pass, pass_inspected,
                    point_holds, summarize)
from .surface import SurfaceModel, point_segment_distance
from .sweep import Sweep, inspecting_moves, move_lengths, slerp_pairs, sweep_positions

__all__ = [
    "CoverageResult", "HoldResult", "ModelConstants", "PassCoverage", "SurfaceModel", "Sweep",
    "as_surface", "between_pass_transit", "column_holds", "footprint_grid", "inspected_by",
    "inspecting_moves", "judge", "judge_pass", "move_lengths", "pass_inspected", "point_holds",
    "point_segment_distance", "slerp_pairs", "summarize", "sweep_positions",
]
