"""The pattern measures (coverage/pattern.py): crossings and the redundancy bound."""

import numpy as np

from ndi_studio.coverage.pattern import count_crossings, pattern_figures, redundancy_bound_share
from ndi_studio.surface.directions import ScanAxes
from ndi_studio.types import Pass, Plan, ProbeSpec, SegmentPlan

AX = ScanAxes(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), np.ones(3))


def plate(x0, x1, y0, y1, step=1.0):
    xs, ys = np.arange(x0, x1 + 1e-9, step), np.arange(y0, y1 + 1e-9, step)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    v = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    nx, ny = len(xs), len(ys)
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    a = (i * ny + j).ravel()
    return v, np.vstack([np.column_stack([a, a + ny, a + ny + 1]), np.column_stack([a, a + ny + 1, a + 1])])


def test_the_bound_of_a_strip_is_its_forced_overlap():
    w = 32.0
    for width in (75.0, 64.0, 90.0):
        v, t = plate(0.0, 200.0, 0.0, width)
        n = np.ceil(width / w)
        assert abs(redundancy_bound_share(v, t, AX, w) - (n * w - width) / width) < 1e-6
    v, t = plate(0.0, 200.0, 0.0, 20.0)                  # one pass, hanging off: nothing twice
    assert redundancy_bound_share(v, t, AX, w) == 0.0


def test_a_gap_splits_a_slice_into_stretches():
    v, t = plate(0.0, 100.0, 0.0, 70.0)
    c = v[t].mean(axis=1)
    keep = ~((c[:, 1] > 30.0) & (c[:, 1] < 40.0))      # a 10 mm slot the whole length: 30 + 30 wide
    assert redundancy_bound_share(v, t[keep], AX, 32.0) == 0.0
    assert abs(redundancy_bound_share(v, t, AX, 32.0) - (96.0 - 70.0) / 70.0) < 1e-6


def _pass(xy):
    xy = np.asarray(xy, dtype=float)
    pts = np.column_stack([xy, np.zeros(len(xy))])
    return Pass(pts, np.tile([1.0, 0, 0, 0], (len(xy), 1)), np.ones(len(xy), dtype=bool))


def test_crossings_count_proper_crossings_of_inspecting_moves():
    raster = [_pass([[0, y], [50, y], [100, y]]) for y in (0.0, 30.0, 60.0)]
    diagonal = _pass([[10, -10], [95, 70]])
    seg = SegmentPlan(0, raster + [diagonal], {"axes": AX.to_dict()})
    f = pattern_figures(Plan(ProbeSpec(), [seg], {}), {})
    assert f.crossings == 3 and f.crossings_per_segment == {"0": 3}
    # a pass that only touches another's end, or its own next move, does not cross
    a = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 0.0]])
    b = np.array([[10.0, 0.0], [10.0, 10.0], [20.0, 0.0]])
    assert count_crossings(a, b, np.array([0, 0, 1]), np.array([0, 1, 0])) == 0
    # a move not scanning does not count
    skip = _pass([[10, -10], [90, 70]])
    skip.scan[:] = False
    seg = SegmentPlan(0, raster + [skip], {"axes": AX.to_dict()})
    assert pattern_figures(Plan(ProbeSpec(), [seg], {}), {}).crossings == 0
