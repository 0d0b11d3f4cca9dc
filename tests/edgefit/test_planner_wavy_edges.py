"""Curved edges are followed: an edge with several inflections gets a Bézier order that
tracks it within the stated tolerance, a noisy straight or gently curved edge does not
(the extra order would only chase noise), and the edge passes of a wavy strip stay at
their offset from the true edge."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ndi_studio.edgefit import bezier as bz
from ndi_studio.edgefit.planner import EdgeFitParams
from ndi_studio.job.planners import plan_with
from ndi_studio.samples import parts as P
from ndi_studio.types import ProbeSpec

TOL = EdgeFitParams().fit.tolerance_mm


def _edge(periods: float, amp: float, noise: float, seed: int, n: int = 700) -> np.ndarray:
    rng = np.random.default_rng(seed)
    u = np.linspace(-150.0, 150.0, n)
    phase = rng.uniform(0, 2 * math.pi)
    y = amp * np.sin(2 * math.pi * periods * (u + 150.0) / 300.0 + phase)
    pts = np.column_stack([u, y, np.zeros(n)])
    pts[:, :2] += rng.normal(0.0, noise, (n, 2))
    return pts


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_edge_with_several_inflections_is_fitted_within_the_tolerance(seed):
    rng = np.random.default_rng(100 + seed)
    periods = rng.uniform(3.0, 3.5)      # a period of about 3 w, 6-7 inflections over the edge
    amp = rng.uniform(6.0, 9.6)          # up to 0.3 w
    pts = _edge(periods, amp, 0.1, seed)
    base = bz.fit_bezier_auto(pts, (3, 4, 5, 6, 7), forward=np.array([1.0, 0, 0]), min_forward=0.0)
    assert base.max_mm > TOL  # order 7 cannot follow it
    fit = bz.fit_bezier_auto(pts, (3, 4, 5, 6, 7), forward=np.array([1.0, 0, 0]), min_forward=0.0,
                             tolerance_mm=TOL, max_order=16)
    assert fit.within_tolerance and fit.max_mm <= TOL and fit.order > 7
    assert bz.runs_forward(fit.ctrl, np.array([1.0, 0, 0]))


@pytest.mark.parametrize("seed", [3, 4])
def test_noise_alone_does_not_raise_the_order(seed):
    # a gently curved edge (half a period) with noise whose peaks pass the tolerance
    pts = _edge(0.5, 20.0, 0.45, seed)
    a = bz.fit_bezier_auto(pts, (3, 4, 5, 6, 7), forward=np.array([1.0, 0, 0]), min_forward=0.0)
    b = bz.fit_bezier_auto(pts, (3, 4, 5, 6, 7), forward=np.array([1.0, 0, 0]), min_forward=0.0,
                           tolerance_mm=TOL, max_order=16)
    assert a.max_mm > TOL  # the noise peaks are beyond it
    assert b.order == a.order and np.allclose(b.ctrl, a.ctrl)
    assert b.within_tolerance is False


def _wavy_strip(length=240.0, width=64.0, amp=8.0, period=96.0):
    def yb(u):
        return -width / 2 + amp * np.sin(2 * math.pi * u / period)

    def yt(u):
        return width / 2 + amp * np.sin(2 * math.pi * u / period + 1.0)

    h = length / 2
    loop = [P.Piece(lambda t: np.column_stack([-h + length * t, yb(-h + length * t)])),
            P.line((h, float(yb(h))), (h, float(yt(h)))),
            P.Piece(lambda t: np.column_stack([h - length * t, yt(h - length * t)])),
            P.line((-h, float(yt(-h))), (-h, float(yb(-h))))]
    surf = P.ParamSurface(lambda uv: np.column_stack([380.0 - uv[:, 1], uv[:, 0], np.full(len(uv), 30.0)]))
    u = np.linspace(-h, h, 20001)
    return P.build_part("wavy", "wavy strip", [loop], surf, float(np.trapezoid(yt(u) - yb(u), u)))


def _edge_pass_distances(part, **params):
    probe = ProbeSpec()
    plan = plan_with("edgefit", [part.mesh], probe, None, **params)
    seg = plan.segments[0]
    mid = [p.points[np.abs(p.points[:, 1]) < 80.0] for p in seg.passes]
    d = [part.boundary_distance(m) for m in mid if len(m)]
    return seg, sorted(d, key=lambda x: float(np.median(x)))[:2]


def test_the_edge_passes_of_a_wavy_strip_follow_its_edges():
    part = _wavy_strip(length=300.0)  # 3.1 periods of 96 mm (3 w)
    probe = ProbeSpec()
    seg, edge_like = _edge_pass_distances(part)
    for e in ("E1", "E2"):
        assert seg.diagnostics["edges"][e]["within_tolerance"], seg.diagnostics["edges"][e]["orders_tried"]
    # the edge passes (the two passes nearest the edges): along the middle of the strip
    # they keep about w/2 from the true edge, following its 8 mm wave (a pass that did not
    # follow it would vary by 16 mm)
    for dist in edge_like:
        assert np.ptp(dist) < 6.5, (dist.min(), dist.max())
        assert abs(float(np.median(dist)) - probe.scan_width / 2) < 2.5
    # with the orders of a corner-to-corner curve alone (at most 7) they do not
    _, stiff = _edge_pass_distances(part, max_bezier_order=7, edge_tolerance_mm=100.0)
    assert max(np.ptp(d) for d in stiff) > 8.5
