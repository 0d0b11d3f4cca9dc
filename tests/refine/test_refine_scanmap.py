"""Scan map (paper Sec. IV) and the judge's per-move atlas, on small flat and curved
surfaces with hand-made passes whose footprints are known in advance."""

from __future__ import annotations

import numpy as np
import pytest

from ndi_studio.coverage import SurfaceModel, judge_pass
from ndi_studio.surface.poses import SurfaceQuery
from ndi_studio.refine.pass_atlas import PassAtlas, pass_counts
from ndi_studio.refine.scan_map import BLUE, GREEN, RED, ScanMap
from ndi_studio.types import Pass, ProbeSpec
from tests.helpers.refine_kit import grid_mesh, line_pass

PROBE = ProbeSpec()
Z = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def plate():
    mesh = grid_mesh(0.0, 160.0, -50.0, 50.0, h=1.0)
    model = SurfaceModel.from_mesh(mesh)
    return model, SurfaceQuery(model.vertices, model.triangles, Z)


def test_counts_follow_the_footprint_box(plate):
    model, query = plate
    smap = ScanMap(query, PROBE, model)
    a = line_pass(30.0, 130.0, -8.0)          # footprint |y + 8| ≤ 16, x in [25, 135]
    b = line_pass(30.0, 130.0, 12.0)          # overlaps a for y in [-4, 8]
    smap.set_passes([a, b])
    v = smap.vertices

    def box(y):  # the footprint box of a pass along x at y, bounds included
        return (np.abs(v[:, 1] - y) <= 16.0 + 1e-6) & (v[:, 0] >= 25.0 - 1e-6) & (v[:, 0] <= 135.0 + 1e-6)

    in_a, in_b = box(-8.0), box(12.0)
    assert np.array_equal(smap.counts, in_a.astype(int) + in_b.astype(int))
    colors = smap.colors()
    assert np.allclose(colors[in_a & in_b], BLUE) and np.allclose(colors[~in_a & ~in_b], RED)
    assert np.allclose(colors[in_a & ~in_b], GREEN)
    # red area: the plate minus the union of the boxes (110 × 52 mm), within a vertex ring
    assert smap.red_area() == pytest.approx(160 * 100 - 110 * 52, abs=0.03 * 160 * 100)


def test_skip_points_and_isolated_points_mark_nothing(plate):
    model, query = plate
    smap = ScanMap(query, PROBE, model)
    p = line_pass(30.0, 130.0, 0.0)
    smap.set_passes([p])
    full = smap.red_area()
    scan = p.scan.copy()
    scan[4] = False                      # kills the moves 3→4 and 4→5: ~10 mm of the strip
    smap.set_scan(0, scan)
    assert smap.red_area() == pytest.approx(full + 10 * 32, rel=0.1)
    alt = np.zeros(len(p), dtype=bool)
    alt[::2] = True                      # no two neighbours scan: nothing is inspected
    smap.set_scan(0, alt)
    assert smap.red_area() == pytest.approx(float(smap.areas.sum()))


def test_update_recomputes_only_what_moved(plate):
    model, query = plate
    a, b = line_pass(20.0, 140.0, -20.0), line_pass(20.0, 140.0, 14.0)
    smap = ScanMap(query, PROBE, model)
    smap.set_passes([a, b])
    moved = b.copy()
    moved.points[5, 1] -= 2.5            # one point slides 2.5 mm across
    before = smap.points_evaluated
    smap.update_pass(1, moved)
    assert smap.points_evaluated - before == 3          # the point and its two neighbours
    fresh = ScanMap(query, PROBE, model)
    fresh.set_passes([a, moved])
    assert np.array_equal(fresh.counts, smap.counts)


def test_atlas_equals_the_judge_for_any_skip_pattern():
    zf = lambda x, y: 0.002 * (y ** 2) + 0.0005 * x * y      # noqa: E731 — a gently curved sheet
    mesh = grid_mesh(0.0, 120.0, -40.0, 40.0, h=1.5, z=zf)
    model = SurfaceModel.from_mesh(mesh)
    rng = np.random.default_rng(7)
    p0 = line_pass(10.0, 110.0, 5.0, zfun=zf, d=7.0)
    # tilt the poses a little so the sweep's slerp is exercised
    q = p0.quats + rng.normal(0, 0.01, p0.quats.shape)
    p0 = Pass(p0.points, q / np.linalg.norm(q, axis=1, keepdims=True), p0.scan)
    atlas = PassAtlas(model, p0, PROBE)
    for _ in range(6):
        scan = rng.random(len(p0)) > 0.35
        want = judge_pass(model, Pass(p0.points, p0.quats, scan), PROBE).inspected
        assert np.array_equal(atlas.inspected(scan), want)
        assert atlas.scan_length(scan) == pytest.approx(
            float(np.linalg.norm(np.diff(p0.points, axis=0), axis=1)[scan[:-1] & scan[1:]].sum()))
    counts = pass_counts([atlas, atlas], [p0.scan, p0.scan], model.n_triangles)
    assert counts.max() == 2
    # dense points (moves shorter than the sweep step): the lazy atlas, same answers
    dense = line_pass(10.0, 110.0, -5.0, zfun=zf, d=0.7)
    lazy = PassAtlas(model, dense, PROBE)
    assert lazy.lazy
    for _ in range(3):
        scan = rng.random(len(dense)) > 0.2
        want = judge_pass(model, Pass(dense.points, dense.quats, scan), PROBE).inspected
        assert np.array_equal(lazy.inspected(scan), want)
    j = int(np.flatnonzero(PassAtlas.inspecting(scan))[0])
    only = np.zeros(len(dense), dtype=bool)
    only[j:j + 2] = True
    assert np.array_equal(np.flatnonzero(lazy.inspected(only)), lazy.move_tris[j])
