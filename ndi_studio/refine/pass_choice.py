"""The pass count of each segment, chosen by inspection time at equal coverage (beyond
the paper: efficiency as a planning objective, not only a figure).

The edge-fit planner gives a segment n = ⌈widest station / w⌉ passes (paper Sec.
III-E). Where the widest station is only a little wider than n − 1 passes cover
(:func:`~ndi_studio.edgefit.pass_count.fewer_pass_count`), the extra pass is needed
over that stretch alone, and the rest of the segment pays n·w − W of overlap the shape
does not force. Such a segment is also planned with n − 1 passes; both plans go
through the same refinement (potential field, redundancy elimination, coverage fill,
which closes the slivers where the part is wider), and each segment is judged on its
own measured triangles of the segments' union surface (the judge of
shared/coverage-model.md):
coverage, edge coverage, and the inspection time of its passes (scan and transit at
the cell's speeds plus a start per pass, s).

A segment keeps n − 1 passes when that is faster by more than :data:`MIN_SAVING_S`
and :data:`MIN_SAVING` of its time, with coverage and edge coverage no more than
:data:`COVERAGE_TOL` and :data:`EDGE_TOL` below n's. Where only some segments take
n − 1, the mixed plan is refined once more (the fill sees its neighbours as they
run). Each choice is reported (:class:`PassCountChoice`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from ..coverage import SurfaceModel
from ..coverage.judge import judge_pass, summarize
from ..types import Plan, SegmentPlan

#: n − 1 passes must save at least this much of the segment's inspection time, s …
MIN_SAVING_S = 0.5
#: … and this share of it
MIN_SAVING = 0.03
#: n − 1 passes may cover this much less of the segment (fraction of its area) … The
#: judge sweeps in 1 mm steps: where a pass ends moves its footprint by up to half a
#: step, w / 2 mm² per pass end (0.1–0.2 % of a 100 × 100 mm part); two plans within
#: this cover the same.
COVERAGE_TOL = 0.002
#: … and this much less of its edge band (narrower: the same steps weigh more there)
EDGE_TOL = 0.003


@dataclass
class SegmentFigures:
    """One segment's plan on its own triangles: coverage and edge coverage (0–1; edge
    None without an edge band), inspection time of its passes, s."""

    coverage: float
    edge_coverage: float | None
    time_s: float

    def to_dict(self) -> dict[str, Any]:
        return {"coverage": round(self.coverage, 6),
                "edge_coverage": None if self.edge_coverage is None else round(self.edge_coverage, 6),
                "time_s": round(self.time_s, 3)}


@dataclass
class PassCountChoice:
    """The choice for one segment: the count its widest station needs, the count tried
    instead, the figures of both and the one kept."""

    segment: int
    widest_needs: int
    tried: int
    chosen: int
    figures: dict[int, SegmentFigures]

    def to_dict(self) -> dict[str, Any]:
        return {"segment": int(self.segment), "widest_needs": int(self.widest_needs), "tried": int(self.tried),
                "chosen": int(self.chosen), "figures": {str(k): v.to_dict() for k, v in sorted(self.figures.items())}}


def segment_figures(model: SurfaceModel, own: np.ndarray, seg: SegmentPlan, probe, speeds) -> SegmentFigures:
    """The judge on ``model`` of ``seg``'s passes alone, restricted to ``own`` ((T,) bool,
    the segment's triangles) where the scan measured the surface (a filled data gap may
    be a hole: no plan can show it inspected)."""
    own = own & model.support
    plan = Plan(probe, [seg])
    res = summarize(model, plan, [judge_pass(model, p, probe) for p in plan.passes()], speeds)
    a = model.areas
    insp = res.tri_inspected
    cov = float(a[own & insp].sum() / a[own].sum()) if a[own].sum() > 0 else 0.0
    band = res.edge_band & own
    edge = float(a[band & insp].sum() / a[band].sum()) if a[band].sum() > 0 else None
    return SegmentFigures(cov, edge, float(res.inspection_time_s))


def better(fewer: SegmentFigures, full: SegmentFigures) -> bool:
    """Whether n − 1 passes (``fewer``) beat n (``full``): clearly faster at equal
    coverage (module docstring)."""
    saving = full.time_s - fewer.time_s
    if saving <= max(MIN_SAVING_S, MIN_SAVING * full.time_s):
        return False
    if fewer.coverage < full.coverage - COVERAGE_TOL:
        return False
    if full.edge_coverage is not None and (fewer.edge_coverage or 0.0) < full.edge_coverage - EDGE_TOL:
        return False
    return True


def choose_pass_counts(full_raw: Plan, full: Plan, fewer_raw: Plan, refine: Callable[[Plan], tuple[Plan, Any]],
                       model: SurfaceModel, owner: Mapping[int, np.ndarray], speeds,
                       widest: Mapping[int, int], fewer: tuple[Plan, Any] | None = None
                       ) -> tuple[Plan, Any | None, list[PassCountChoice]]:
    """Per segment the faster of n and n − 1 passes at equal coverage.

    full_raw / full: the planner's plan and its refinement; fewer_raw: the same plan with
    the segments in ``widest`` (id → n) planned with n − 1 passes; refine: plan → (refined
    plan, report), the job's refinement; model / owner: the union surface and each
    segment id's triangles (T,) bool; speeds: the cell's; fewer: ``refine(fewer_raw)``
    if already made (by a worker process, while ``full`` was refined). Returns the plan
    to keep, its refinement report (None: ``full``'s stands) and the choices."""
    alt, alt_report = refine(fewer_raw) if fewer is None else fewer
    by_id = {int(s.id): s for s in full.segments}
    alt_by_id = {int(s.id): s for s in alt.segments}
    choices, take = [], set()
    for sid in sorted(widest):
        if sid not in by_id or sid not in alt_by_id:
            continue
        f_full = segment_figures(model, owner[sid], by_id[sid], full.probe, speeds)
        f_fewer = segment_figures(model, owner[sid], alt_by_id[sid], full.probe, speeds)
        n = int(widest[sid])
        ok = better(f_fewer, f_full)
        if ok:
            take.add(sid)
        choices.append(PassCountChoice(sid, n, n - 1, n - 1 if ok else n, {n: f_full, n - 1: f_fewer}))
    if not take:
        return full, None, choices
    if take == {c.segment for c in choices} and set(widest) == take:
        return alt, alt_report, choices
    raw_fewer = {int(s.id): s for s in fewer_raw.segments}
    mixed = Plan(full_raw.probe, [raw_fewer[int(s.id)] if int(s.id) in take else s for s in full_raw.segments],
                 dict(full_raw.extras))
    kept, kept_report = refine(mixed)
    return kept, kept_report, choices
