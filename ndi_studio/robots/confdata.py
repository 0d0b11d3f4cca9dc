"""ABB confdata [cf1, cf4, cf6, cfx] from joint solutions of a six-axis ABB arm (the
registry's confdata rule ``abb_serial_6``: the IRB-120, the IRB 1200).

cf1, cf4, cf6 = floor(angle / 90°) of axes 1, 4 and 6 (quadrant 0 is 0..90°, -1 is
-90..0°). cfx follows ABB's table for serial arms:

====  ============================  ===============================  ============
cfx   wrist centre vs axis 1        wrist centre vs lower arm        axis 5
====  ============================  ===============================  ============
0     in front of                   in front of                      positive
1     in front of                   in front of                      negative
2     in front of                   behind                           positive
3     in front of                   behind                           negative
4..7  behind                        (as 0..3)                        (as 0..3)
====  ============================  ===============================  ============

"In front of axis 1" means the wrist centre lies on the side the arm faces (positive
along link 1's x axis); "in front of the lower arm" means it lies forward of the line
through joints 2 and 3 (positive along link 2's x axis). Joint values in radians.
"""

from __future__ import annotations

import numpy as np

from .analytic import ArmGeometry


def quadrant(angle_rad: np.ndarray) -> np.ndarray:
    """floor(angle / 90°) as int."""
    return np.floor(np.degrees(np.asarray(angle_rad, dtype=float)) / 90.0 + 1e-12).astype(int)


def cfx_bits(q: np.ndarray, g: ArmGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(behind axis 1, behind lower arm, axis 5 negative) as bool arrays for (N, 6) q."""
    q = np.asarray(q, dtype=float).reshape(-1, 6)
    q2, q3, q5 = q[:, 1], q[:, 2], q[:, 4]
    a = q3 - g.beta
    # wrist centre in the arm plane, forward coordinate (see analytic.py)
    forward = g.a2 * np.sin(q2) + g.l3 * np.cos(q2 + a)
    behind_axis1 = forward < 0
    behind_lower = np.cos(a) < 0
    negative5 = q5 < 0
    return behind_axis1, behind_lower, negative5


def confdata(q: np.ndarray, g: ArmGeometry) -> np.ndarray:
    """(N, 4) int confdata for (N, 6) joint values (rad)."""
    q = np.asarray(q, dtype=float).reshape(-1, 6)
    b1, bl, n5 = cfx_bits(q, g)
    cfx = 4 * b1.astype(int) + 2 * bl.astype(int) + n5.astype(int)
    return np.stack([quadrant(q[:, 0]), quadrant(q[:, 3]), quadrant(q[:, 5]), cfx], axis=1)
