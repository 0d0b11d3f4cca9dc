"""Bézier curves: eq. 4 basis, eq. 5 fit (cvxpy + Clarabel), order choice, arc-length sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from ndi_studio.edgefit import bezier as bz
from ndi_studio.errors import NdiError

# a wavy 3-D quintic, about 300 mm long
P5 = np.array([[0, 0, 0], [60, 20, 5], [120, -15, 10], [180, 30, 0], [240, -10, -5], [300, 0, 0]], float)


def test_bernstein_is_a_partition_of_unity_with_the_right_exponents():
    t = np.linspace(0, 1, 11)
    B = bz.bernstein(5, t)
    assert np.allclose(B.sum(axis=1), 1.0)
    # C(n,i) (1-t)^(n-i) t^i, not (1-t)^(n-1): check one term by hand
    assert B[3, 2] == pytest.approx(10 * 0.7**3 * 0.3**2)
    assert np.allclose(bz.evaluate(P5, [0.0, 1.0]), P5[[0, -1]])


def test_derivative_matches_finite_differences():
    t = np.linspace(0.05, 0.95, 7)
    h = 1e-6
    fd = (bz.evaluate(P5, t + h) - bz.evaluate(P5, t - h)) / (2 * h)
    assert np.allclose(bz.derivative(P5, t), fd, atol=1e-4)
    fd2 = (bz.derivative(P5, t + h) - bz.derivative(P5, t - h)) / (2 * h)
    assert np.allclose(bz.derivative(P5, t, 2), fd2, atol=1e-2)


def test_noise_free_curve_is_fitted_back_to_its_control_points():
    pts = bz.evaluate(P5, np.linspace(0, 1, 301))
    fit = bz.fit_bezier(pts, 5)
    assert np.abs(fit.ctrl - P5).max() < 1e-6
    assert fit.max_mm < 1e-6
    # and the order chooser picks 5: lower orders cannot fit, higher add nothing
    auto = bz.fit_bezier_auto(pts, (3, 4, 5, 6, 7))
    assert auto.order == 5
    assert np.abs(auto.ctrl - P5).max() < 1e-6
    assert set(auto.tried) == {3, 4, 5, 6, 7}


def test_fit_with_noise_stays_within_noise_of_the_true_curve():
    rng = np.random.default_rng(7)
    pts = bz.evaluate(P5, np.linspace(0, 1, 301))
    noisy = pts + rng.normal(scale=0.05, size=pts.shape)
    noisy[0], noisy[-1] = pts[0], pts[-1]  # the corners are the fixed end points
    fit = bz.fit_bezier_auto(noisy, (3, 4, 5, 6, 7))
    true = bz.evaluate(P5, np.linspace(0, 1, 40001))
    dev = cKDTree(true).query(bz.evaluate(fit.ctrl, np.linspace(0, 1, 4001)))[0]
    assert dev.max() < 0.05
    assert 0.05 < fit.rms_mm < 0.1  # the residual is the noise (≈ 0.05·√2 normal to the curve)
    assert np.allclose(fit.ctrl[[0, -1]], P5[[0, -1]])


def test_arc_length_matches_a_circle_and_newton_inverts_it():
    # quarter circle of radius 100 approximated by a high-order fit: its length is 50π
    th = np.linspace(0, math.pi / 2, 400)
    arc = np.column_stack([100 * np.cos(th), 100 * np.sin(th), np.zeros_like(th)])
    fit = bz.fit_bezier(arc, 7)
    L = bz.arc_length_table(fit.ctrl).total
    assert L == pytest.approx(50 * math.pi, abs=1e-3)
    s = np.array([0.0, 10.0, 77.7, L])
    t = bz.t_at_arc_length(fit.ctrl, s)
    assert np.allclose(bz.arc_length(fit.ctrl, t), s, atol=1e-8)


def test_arc_length_sampling_spacing_on_a_curved_pass():
    d = 10.0
    t = bz.sample_arc_length(P5, d)
    s = bz.arc_length(P5, t)
    steps = np.diff(s)
    assert np.allclose(steps[:-1], d, atol=1e-6)           # arc length exactly d
    assert 0 < steps[-1] <= d + 1e-9 and t[-1] == 1.0       # the last step shorter, ends at t = 1
    chord = np.linalg.norm(np.diff(bz.evaluate(P5, t), axis=0), axis=1)
    assert np.all(np.abs(chord[:-1] - d) < 0.01)             # consecutive points d apart (0.01 mm)


def test_sampling_between_inner_parameters_and_no_slivers():
    L = bz.arc_length_table(P5).total
    d = L / 7.0 - 0.01   # leaves a 0.07 mm remainder: folded into two equal steps
    t = bz.sample_arc_length(P5, d, 0.0, 1.0)
    steps = np.diff(bz.arc_length(P5, t))
    assert steps.min() > 0.5 * d and steps.max() <= d + 1e-9
    t2 = bz.sample_arc_length(P5, 5.0, 0.2, 0.6)
    assert t2[0] == 0.2 and t2[-1] == 0.6
    with pytest.raises(NdiError):
        bz.sample_arc_length(P5, 0.0)


def test_weighted_fit_with_free_ends_ignores_zero_weight_points():
    u = np.linspace(0, 1, 50)
    data = bz.evaluate(P5, u)
    bad = data.copy()
    bad[:5] += 30.0  # outliers near one end, weighted out
    w = np.ones(50)
    w[:5] = 0
    ctrl = bz.fit_fixed_parameters(bad[None], u, 5, w, fix_ends=False)[0]
    assert np.abs(ctrl - P5).max() < 1e-5
    both = bz.fit_fixed_parameters(np.stack([data, data + 1.0]), u, 5)
    assert np.abs(both[1] - (P5 + 1.0)).max() < 1e-5


def test_fit_rejects_bad_input():
    with pytest.raises(NdiError):
        bz.fit_bezier(np.zeros((1, 3)), 3)
    with pytest.raises(NdiError):
        bz.fit_bezier(np.array([[0, 0, 0], [np.nan, 1, 1], [2, 2, 2]], float), 3)
    with pytest.raises(NdiError):
        bz.fit_bezier(np.zeros((10, 3)), 3)  # zero length
