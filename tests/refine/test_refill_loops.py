"""The loops the refill tries around an obstacle (refine/refill.clearance_loops)."""

import numpy as np

from ndi_studio.refine.refill import clearance_loops
from ndi_studio.surface.directions import ScanAxes


def _axes():
    return ScanAxes(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]),
                    np.ones(3), False)


def _offset(xy, half=10.0):
    """Distance of plan-view points from the square |x|, |y| ≤ half."""
    d = np.maximum(np.abs(xy) - half, 0.0)
    return np.hypot(d[:, 0], d[:, 1])


def test_loops_keep_their_offset_all_round():
    box = np.array([[x, y, z] for x in (-10, 10) for y in (-10, 10) for z in (0, 100)], dtype=float)
    inner, outer = clearance_loops(box, _axes(), 28.0, 5.0)
    assert np.allclose(_offset(inner), 28.0, atol=0.2) and np.allclose(_offset(outer), 36.0, atol=0.2)
    step = np.linalg.norm(np.diff(np.vstack([inner, inner[:1]]), axis=0), axis=1)
    assert step.max() <= 5.0 + 1e-6


def test_a_loop_closer_than_its_ends_may_be_leaves_on_a_spiral():
    box = np.array([[x, y, z] for x in (-10, 10) for y in (-10, 10) for z in (0, 100)], dtype=float)
    inner, outer = clearance_loops(box, _axes(), 28.0, 5.0, end_mm=34.0)
    off = _offset(inner)
    assert abs(off[0] - 34.0) < 0.3                      # the ends, where approach and retract sit
    assert (np.abs(off - 28.0) < 0.3).mean() > 0.6      # most of the ring at its own offset
    assert np.all(off >= 28.0 - 0.3) and np.all(off <= 34.0 + 0.3)
    assert np.allclose(_offset(outer), 36.0, atol=0.2)  # already outside: a plain ring
