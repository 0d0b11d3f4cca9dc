"""The failure classes of the plan-quality issue on small flat and domed parts, planned
and refined (the fill included) and judged on the same surface: a strip's rounded ends,
a scalloped edge on a dome and a C-shaped cell round a hole are covered."""

from __future__ import annotations

import numpy as np
import pytest

from ndi_studio.coverage import judge
from ndi_studio.edgefit.planner import plan_segments
from ndi_studio.refine.chain import RefineParams, refine_plan
from ndi_studio.types import ProbeSpec
from tests.helpers.refine_kit import grid_mesh

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow

PROBE = ProbeSpec()


def _stadium(x, y):
    """220 × 50 mm strip with semicircular ends."""
    xc = np.clip(x, 25.0, 195.0)
    return np.hypot(x - xc, y) <= 25.0


def _c_shape(x, y):
    """A ring 20 → 52 mm round a 40 mm hole, open over 90° on +x."""
    return (np.hypot(x, y) >= 20.0) & (np.hypot(x, y) <= 52.0) & (np.abs(np.degrees(np.arctan2(y, x))) >= 45.0)


def _scalloped(x, y):
    """200 × 120 mm with its top edge scalloped (3 mm deep, 40 mm period)."""
    return (y >= -60.0) & (y <= 60.0 - 3.0 * np.abs(np.sin(np.pi * x / 40.0)))


CASES = {
    # name: (keep, box, height, region of interest (x, y) -> bool, floor there: coverage)
    "rounded strip ends": (_stadium, (0, 220, -26, 26), None, lambda x, y: (x < 25.0) | (x > 195.0), 0.98),
    "C-shaped cell round a hole": (_c_shape, (-53, 53, -53, 53), None, lambda x, y: np.hypot(x, y) < 30.0, 0.98),
    "scalloped edge on a dome": (_scalloped, (0, 200, -61, 61), lambda x, y: -0.0015 * ((x - 100.0) ** 2 + y ** 2),
                                 lambda x, y: y > 45.0, 0.98),
}


@pytest.mark.parametrize("name", list(CASES))
def test_the_failure_classes_are_covered(name):
    keep, (x0, x1, y0, y1), z, where, floor = CASES[name]
    mesh = grid_mesh(x0, x1, y0, y1, h=1.0, keep=keep, **({} if z is None else {"z": z}))
    refined, _ = refine_plan(plan_segments([mesh], PROBE), [mesh], PROBE, RefineParams())
    r = judge(mesh, refined)
    assert r.coverage >= 0.985 and r.edge_coverage >= 0.985, (r.coverage, r.edge_coverage)
    c = r.tri_centroid
    sel = where(c[:, 0], c[:, 1])
    got = float(r.tri_area[sel & r.tri_inspected].sum() / r.tri_area[sel].sum())
    assert got >= floor, got
