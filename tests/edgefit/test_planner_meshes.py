"""Synthetic segment meshes for the planner tests (and checks of the helpers).

``panel(outline, height, h)`` triangulates a planar outline (closed polygon in the
base x-y plane, mm) at ~h mm with scipy's Delaunay and lifts it by ``height(x, y)``:
a flat plate, a cylindrical panel, an ellipse, a U shape… with known answers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.helpers.planner_meshes import panel, rectangle, rounded_rectangle


def test_rounded_rectangle_has_the_right_area():
    from matplotlib.path import Path as P
    poly = rounded_rectangle(100, 60, 10, per_corner=64)
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert area == pytest.approx(100 * 60 - (4 - math.pi) * 100, rel=1e-3)
    assert P(poly).contains_point((0, 0))


def test_panel_helper_makes_a_clean_open_surface():
    m = panel(rectangle(40, 20), h=1.0)
    assert m.is_edge_manifold() and m.is_vertex_manifold()
    tri = np.asarray(m.triangles)
    v = np.asarray(m.vertices)
    area = 0.5 * np.linalg.norm(np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]]), axis=1).sum()
    assert abs(area - 800.0) < 1e-6
