"""The pass count chosen by inspection time at equal coverage: a plate a little wider
than two probe widths over a short stretch is inspected with two passes and a short
fill, not three passes along its whole length."""

from __future__ import annotations

import numpy as np
import pytest

from ndi_studio.edgefit.pass_count import fewer_pass_count, pass_count
from ndi_studio.edgefit.planner import plan_segments
from ndi_studio.refine.chain import RefineParams, union_surface, refine_plan
from ndi_studio.refine.pass_choice import SegmentFigures, better, choose_pass_counts, segment_figures
from ndi_studio.config import default_cell
from ndi_studio.types import ProbeSpec
from tests.helpers.refine_kit import grid_mesh

PROBE = ProbeSpec()


def test_one_pass_fewer_is_tried_only_just_above_a_whole_number_of_widths():
    w = PROBE.scan_width
    assert pass_count(2.1 * w, w) == 3 and fewer_pass_count(2.1 * w, w) == 2
    assert fewer_pass_count(2.6 * w, w) is None           # half a width or more short: no
    assert fewer_pass_count(0.9 * w, w) is None           # one pass: nothing fewer
    assert fewer_pass_count(2.0 * w, w) is None           # exactly two widths: two passes already


def test_fewer_passes_must_be_clearly_faster_at_equal_coverage():
    full = SegmentFigures(0.995, 0.990, 40.0)
    assert better(SegmentFigures(0.995, 0.990, 30.0), full)
    assert not better(SegmentFigures(0.995, 0.990, 39.0), full)          # 2.5 %: not clearly faster
    assert better(SegmentFigures(0.994, 0.988, 30.0), full)              # equal within the judge's step
    assert not better(SegmentFigures(0.990, 0.990, 30.0), full)          # covers less
    assert not better(SegmentFigures(0.995, 0.984, 30.0), full)          # misses edge


@pytest.fixture(scope="module")
def bulged_plate():
    """160 × 60 mm, 66 mm wide over 20 mm in the middle (widest 2.06 w)."""
    def keep(x, y):
        half = np.where(np.abs(x - 80.0) < 10.0, 33.0, 30.0)
        return np.abs(y) <= half
    return grid_mesh(0.0, 160.0, -33.0, 33.0, h=1.0, keep=keep)


def test_a_plate_wider_than_two_passes_over_a_short_stretch_gets_two(bulged_plate):
    mesh = bulged_plate
    full_raw = plan_segments([mesh], PROBE)
    n = full_raw.segments[0].diagnostics["n_passes"]
    assert n == 3
    fewer_raw = plan_segments([mesh], PROBE, pass_counts={0: 2})
    assert fewer_raw.segments[0].diagnostics["n_passes"] == 2
    prm = RefineParams()
    refine = lambda p: refine_plan(p, [mesh], PROBE, prm)          # noqa: E731
    full, _ = refine(full_raw)
    model, owner = union_surface([mesh])
    speeds = default_cell().speeds
    kept, _, choices = choose_pass_counts(full_raw, full, fewer_raw, refine, model, {0: owner == 0}, speeds, {0: 3})
    c = choices[0]
    assert (c.widest_needs, c.tried, c.chosen) == (3, 2, 2)
    f2, f3 = c.figures[2], c.figures[3]
    assert f2.time_s < 0.9 * f3.time_s and f2.coverage >= 0.99 and f2.edge_coverage >= 0.98
    got = segment_figures(model, owner == 0, kept.segments[0], PROBE, speeds)
    assert got.time_s == pytest.approx(f2.time_s) and got.coverage == pytest.approx(f2.coverage)
