"""Scan direction (edgefit/scan_direction.py): PCA v1, or v2 where it needs a quarter
fewer passes or more."""

from __future__ import annotations

import numpy as np
import pytest

from ndi_studio.surface.directions import scan_axes, turned
from ndi_studio.edgefit.planner import EdgeFitParams, plan_segment
from ndi_studio.edgefit.scan_direction import choose_direction
from ndi_studio.errors import NdiError
from ndi_studio.types import ProbeSpec
from tests.helpers.planner_meshes import panel, rectangle


def _arrays(m):
    return np.asarray(m.vertices), np.asarray(m.triangles)


def test_turned_frame_is_right_handed_and_signed_along_x():
    v, t = _arrays(panel(rectangle(200, 100)))
    a = scan_axes(v, t)
    b = turned(a)
    assert np.allclose(b.v1, [0, 1, 0], atol=1e-9) or np.allclose(b.v1, [0, -1, 0], atol=1e-9)
    assert b.v1 @ [0, 1, 0] > 0                               # v1 ⟂ x: signed along +y
    assert np.allclose(np.cross(b.v3, b.v1), b.v2) and np.linalg.det(b.matrix) == pytest.approx(1.0)
    assert np.allclose(b.v3, a.v3)


def test_a_rectangle_keeps_the_pca_direction():
    v, t = _arrays(panel(rectangle(200, 100)))
    c = choose_direction(v, t, scan_axes(v, t), 32.0)
    assert (c.passes_v1, c.passes_v2, c.turned) == (4, 7, False)
    assert np.allclose(c.axes.v1, [1, 0, 0], atol=1e-9)


@pytest.fixture(scope="module")
def crescent():
    """A cell like the one above a hole: 62 mm along x, its lower edge an arc (centre
    (31, −15), through (0, 0) and (62, 0)), its upper edge y = 68: 68 mm tall at its
    sides, 48.6 mm in the middle. PCA v1 is x (the spread along x is larger), but
    across x the widest station needs 3 passes; across y, 62 mm needs 2."""
    r = float(np.hypot(31.0, 15.0))
    a0, a1 = np.arctan2(15.0, -31.0), np.arctan2(15.0, 31.0)
    t = np.linspace(a0, a1, 64)
    arc = np.column_stack([31.0 + r * np.cos(t), -15.0 + r * np.sin(t)])
    return panel(np.vstack([arc, [[62.0, 68.0], [0.0, 68.0]]]))


def test_a_cell_above_a_hole_is_scanned_across_in_two_passes_not_three(crescent):
    v, t = _arrays(crescent)
    a = scan_axes(v, t)
    c = choose_direction(v, t, a, 32.0)
    assert c.passes_v1 == 3 and c.passes_v2 == 2 and c.turned
    assert abs(c.axes.v1 @ [0, 1, 0]) > 0.99                  # passes along y, from the edge to the hole
    # a saving of a third does not turn the frame when half is asked for; "pca" never turns
    assert not choose_direction(v, t, a, 32.0, min_saving=0.5).turned
    assert not choose_direction(v, t, a, 32.0, mode="pca").turned
    seg = plan_segment(crescent, ProbeSpec(), EdgeFitParams())
    assert seg.diagnostics["direction"]["turned"] and seg.diagnostics["n_passes"] == 2
    for p in seg.passes:
        d = p.points[-1] - p.points[0]
        assert abs(d[1]) > 0.9 * np.linalg.norm(d)            # every pass runs along y
    paper = plan_segment(crescent, ProbeSpec(), EdgeFitParams(direction="pca"))
    assert paper.diagnostics["n_passes"] == 3 and not paper.diagnostics["direction"]["turned"]


def test_unknown_direction_mode_is_a_user_error():
    with pytest.raises(NdiError, match="direction must be one of"):
        EdgeFitParams(direction="diagonal").check(ProbeSpec())


def test_the_diagnostics_read_back_typed():
    """The planner's diagnostics are an EdgeFitDiagnostics: written in plan.json's key
    order, read back from a plan (the window draws corners and Bézier edges from it)."""
    from ndi_studio.edgefit.diagnostics import EdgeFitDiagnostics

    seg = plan_segment(panel(rectangle(200, 100)), ProbeSpec())
    d = EdgeFitDiagnostics.from_dict(seg.diagnostics)
    assert d is not None and d.to_dict() == seg.diagnostics
    assert list(d.to_dict())[:6] == ["method", "axes", "direction", "boundary", "corners", "edges"]
    assert d.corners.array.shape == (4, 3) and d.n_passes == 4
    ctrl = d.bezier_control_points()
    assert np.allclose(ctrl["E1"][[0, -1], 1], ctrl["E1"][0, 1], atol=1.0)      # E1 runs along x
    assert EdgeFitDiagnostics.from_dict({"method": "raster"}) is None
    assert EdgeFitDiagnostics.from_dict({"method": "edgefit", "axes": {}}) is None
