"""What each refinement step did to one segment, as small typed reports.

Each step of :func:`~.chain.refine_plan` fills its own part of a
:class:`SegmentRefinement`; :meth:`SegmentRefinement.to_dict` writes the plan.json
``diagnostics.refinement`` object of ``shared/coverage-model.md`` (the keys in the order
the steps run, a step that did not run left out). Areas mm², coverage fractions 0–1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from .fill import FillReport
from .potential_field import FieldReport


@dataclass
class FieldStepReport:
    """The potential field on one segment: its own report, the edge passes it held
    (indices in run order) and the moves the judge reverted (pass indices)."""

    field: FieldReport
    held_passes: list[int]
    reverted_by_judge: list[int]

    def to_dict(self) -> dict[str, Any]:
        return dict(self.field.to_dict(), held_passes=list(self.held_passes),
                    reverted_by_judge=list(self.reverted_by_judge))


@dataclass
class RedundancyReport:
    """Redundant-point elimination on one segment.

    order: the decomposition order of the passes (indices); marked_points: points the
    scan map marked redundant before the judge restored lost area; skip_points: points
    that do not scan after it; pruned_after_fill_points: points the prune of planned
    against supplementary passes took off (None: the prune did not run).
    """

    order: list[int]
    marked_points: int
    skip_points: int
    pruned_after_fill_points: int | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"order": [int(i) for i in self.order], "marked_points": int(self.marked_points),
                             "skip_points": int(self.skip_points)}
        if self.pruned_after_fill_points is not None:
            d["pruned_after_fill_points"] = int(self.pruned_after_fill_points)
        return d


@dataclass
class SegmentRefinement:
    """The refinement of one segment; None: that part did not run.

    steps: which of refine / redundancy / fill were asked for; scan_map_*: the scan
    map's summary before the field, after it and after the redundancy step;
    coverage_before_fill / coverage: the segment's own inspected area fraction before
    the fill and at the end; uncovered_area_mm2: what stays uncovered.
    """

    steps: dict[str, bool]
    scan_map_input: dict[str, Any] | None = None
    field: FieldStepReport | None = None
    scan_map_refined: dict[str, Any] | None = None
    redundancy: RedundancyReport | None = None
    scan_map_final: dict[str, Any] | None = None
    coverage_before_fill: float | None = None
    fill: FillReport | None = None
    coverage: float | None = None
    uncovered_area_mm2: float | None = None
    KEYS: ClassVar[tuple[str, ...]] = ("steps", "scan_map_input", "field", "scan_map_refined", "redundancy",
                                       "scan_map_final", "coverage_before_fill", "fill", "coverage",
                                       "uncovered_area_mm2")

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key in self.KEYS:
            v = getattr(self, key)
            if v is not None:
                out[key] = v.to_dict() if hasattr(v, "to_dict") else (dict(v) if isinstance(v, dict) else v)
        return out

    @property
    def skip_points(self) -> int:
        return self.redundancy.skip_points if self.redundancy else 0

    @property
    def moved_points(self) -> int:
        return self.field.field.moved_points if self.field else 0

    @property
    def supplementary_passes(self) -> int:
        return self.fill.supplementary_passes if self.fill else 0
