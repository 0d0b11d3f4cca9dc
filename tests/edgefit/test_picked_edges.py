"""Primary edges picked in the view: two outline points read as the pair of edges the
passes run between (:func:`ndi_studio.edgefit.primary_edges.choice_from_picked_edges`),
on generated quadrilaterals of many sizes, aspects and turns, and on a curved panel."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ndi_studio.edgefit.bezier import evaluate
from ndi_studio.edgefit.planner import EdgeFitParams, plan_segment
from ndi_studio.edgefit.primary_edges import choice_from_picked_edges
from ndi_studio.errors import NdiError
from ndi_studio.surface.topology import mesh_arrays
from ndi_studio.types import ProbeSpec
from tests.helpers.planner_meshes import panel, rounded_rectangle


def _turn(xy: np.ndarray, deg: float) -> np.ndarray:
    a = math.radians(deg)
    return xy @ np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])


def _part(seed: int):
    """A rounded rectangle w × h (not square), turned by a random angle, with a gentle
    random curvature; its side midpoints (mm) in the order −y, +x, +y, −x before the turn."""
    rng = np.random.default_rng(seed)
    w, h = rng.uniform(80, 300), rng.uniform(60, 250)
    if abs(w - h) < 20:
        h = w * 0.6
    ang = rng.uniform(-80, 80)
    k = rng.uniform(-1.5e-3, 1.5e-3)
    outline = _turn(rounded_rectangle(w, h, rng.uniform(3, 15)), ang)
    mesh = panel(outline, lambda x, y: k * (x ** 2 + 0.5 * y ** 2), h=2.0)
    mids = _turn(np.array([[0, -h / 2], [w / 2, 0], [0, h / 2], [-w / 2, 0]]), ang)
    z = k * (mids[:, 0] ** 2 + 0.5 * mids[:, 1] ** 2)
    return mesh, np.column_stack([mids, z]), w, h, ang


@pytest.mark.parametrize("seed", range(12))
def test_opposite_edges_give_the_direction_along_them(seed):
    mesh, mids, w, h, ang = _part(seed)
    V, T = mesh_arrays(mesh)
    long_x = w > h        # the sides along the part's x (before the turn) are its long ones
    along_x = choice_from_picked_edges(V, T, mids[[0, 2]])          # the ±y sides run along x
    along_y = choice_from_picked_edges(V, T, mids[[1, 3]])          # the ±x sides run along y
    assert {along_x.choice, along_y.choice} == {"v1", "v2"}
    assert along_x.choice == ("v1" if long_x else "v2")              # PCA v1 lies along the long sides
    assert along_x.gap_mm == pytest.approx(h, rel=0.05) and along_y.gap_mm == pytest.approx(w, rel=0.05)
    for picked, side in ((along_x, 0), (along_y, 1)):
        d = _turn(np.eye(2)[side][None], ang)[0]
        assert np.abs(picked.tangents[:, :2] @ d).min() > math.cos(math.radians(10))


@pytest.mark.parametrize("seed", range(4))
def test_neighbouring_or_one_edge_or_far_picks_are_refused(seed):
    mesh, mids, w, h, ang = _part(seed)
    V, T = mesh_arrays(mesh)
    with pytest.raises(NdiError, match="neighbours"):
        choice_from_picked_edges(V, T, mids[[0, 1]])
    one = mids[0] + 0.25 * (mids[1] - mids[3])                      # a quarter along the same side
    with pytest.raises(NdiError, match="same edge"):
        choice_from_picked_edges(V, T, np.stack([mids[0], one]))
    centre = mids.mean(axis=0)
    with pytest.raises(NdiError, match="from the segment's outline"):
        choice_from_picked_edges(V, T, np.stack([mids[0], centre]))


def test_the_planner_runs_between_the_picked_edges():
    """Picked across the short sides, the plan's E1 and E2 are those sides."""
    mesh, mids, w, h, ang = _part(3)
    V, T = mesh_arrays(mesh)
    for pair in ([0, 2], [1, 3]):
        picked = choice_from_picked_edges(V, T, mids[pair])
        seg = plan_segment(mesh, ProbeSpec(), EdgeFitParams(direction=picked.choice))
        curves = [evaluate(np.asarray(seg.diagnostics["edges"][k]["control_points"]), np.linspace(0, 1, 400))
                  for k in ("E1", "E2")]
        for p in mids[pair]:                      # each picked side's middle lies on E1 or E2
            d = min(np.linalg.norm(c - p, axis=1).min() for c in curves)
            assert d < 3.0, (pair, p, d)
