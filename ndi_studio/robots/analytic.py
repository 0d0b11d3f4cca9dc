"""Closed-form inverse kinematics of an ABB-style arm with a spherical wrist (the
IRB-120, the IRB 1200 and their kind).

Geometry (read from the Pinocchio model, not hard-coded): axis 1 vertical (z), axes 2
and 3 horizontal (y), joint 2 ``d1`` above the base (joint 1's frame may sit anywhere
on axis 1 between them), joint 3 ``a2`` above joint 2, the
forearm reaching the wrist centre at (``a4`` forward, ``c4`` up) from joint 3, wrist
axes x, y, x, flange ``d6`` beyond the wrist centre. The forearm is treated as one link
of length L3 = hypot(a4, c4) at the fixed angle β = atan2(c4, a4).

All eight configurations come out at once, vectorised over N poses. Branch index
``b = 4·shoulder + 2·elbow + wrist`` equals ABB's ``cfx``: shoulder 0 = wrist centre
in front of axis 1, elbow 0 = wrist centre in front of the lower arm, wrist 0 = axis 5
positive. Units: mm and radians; rotations are (N, 3, 3) with axes as columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .robot_model import RobotModel

_SHORT = ("JointModelRZ", "JointModelRY", "JointModelRY", "JointModelRX", "JointModelRY", "JointModelRX")


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles to (-π, π]."""
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


@dataclass(frozen=True)
class ArmGeometry:
    """Lengths of the arm, mm; see the module docstring."""

    d1: float
    a2: float
    c4: float
    a4: float
    d6: float

    @property
    def l3(self) -> float:
        return float(np.hypot(self.a4, self.c4))

    @property
    def beta(self) -> float:
        return float(np.arctan2(self.c4, self.a4))

    @property
    def reach_max(self) -> float:
        """Largest distance from joint 2 to the wrist centre, mm."""
        return self.a2 + self.l3

    @property
    def reach_min(self) -> float:
        return abs(self.a2 - self.l3)


@dataclass
class Branches:
    """All configurations for N poses.

    q: (8, N, 6) rad (NaN where out of reach); reach: (N,) distance joint 2 → wrist
    centre, mm; radial: (N,) distance of the wrist centre from axis 1, mm.
    """

    q: np.ndarray
    reach: np.ndarray
    radial: np.ndarray


def geometry_of(robot: RobotModel) -> ArmGeometry | None:
    """The arm geometry if ``robot`` has the ABB six-axis structure (z y y x y x, joint
    1 and 2 on axis 1, tool0 = link 6 turned 90° about y), else None (use the
    numerical solver)."""
    m = robot.model
    if m.njoints != 7 or tuple(m.joints[j].shortname() for j in range(1, 7)) != _SHORT:
        return None
    t = [np.array(m.jointPlacements[j].translation) * 1000.0 for j in range(1, 7)]
    rots = [np.array(m.jointPlacements[j].rotation) for j in range(1, 7)]
    if any(not np.allclose(r, np.eye(3), atol=1e-12) for r in rots):
        return None
    pattern_ok = (np.allclose(t[0][:2], 0) and np.allclose(t[1][:2], 0) and np.allclose(t[2][:2], 0)
                  and np.allclose(t[3][:2], 0) and np.allclose(t[4][1:], 0) and np.allclose(t[5][1:], 0))
    if not pattern_ok:
        return None
    tip = m.frames[m.getFrameId(robot.tip_frame)]
    ry90 = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    if tip.parentJoint != 6 or not np.allclose(tip.placement.rotation, ry90, atol=1e-9) \
            or not np.allclose(tip.placement.translation, 0, atol=1e-12):
        return None
    return ArmGeometry(d1=float(t[0][2] + t[1][2]), a2=float(t[2][2]), c4=float(t[3][2]), a4=float(t[4][0]), d6=float(t[5][0]))


class SphericalWristIK:
    """All-configuration IK of ``robot`` for its TCP frame (see the module docstring)."""

    def __init__(self, robot: RobotModel, geometry: ArmGeometry):
        self.robot = robot
        self.g = geometry
        self._r_tool = robot.tool.rotation()
        self._p_tool = np.asarray(robot.tool.xyz, dtype=float)

    def wrist_centres(self, r_tcp: np.ndarray, p_tcp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Wrist centres (N, 3) mm and link-6 rotations (N, 3, 3) for TCP poses."""
        r0 = r_tcp @ self._r_tool.T                       # tool0 orientation
        p0 = p_tcp - r0 @ self._p_tool                    # tool0 origin
        wc = p0 - self.g.d6 * r0[..., :, 2]               # back along tool0 z (= flange x)
        # tool0 = link6 · Ry(90°)  →  R6 = R_tool0 · Ry(90°)ᵀ: x6 = z0, y6 = y0, z6 = -x0
        r6 = np.stack([r0[..., :, 2], r0[..., :, 1], -r0[..., :, 0]], axis=-1)
        return wc, r6

    def solve(self, r_tcp: np.ndarray, p_tcp: np.ndarray) -> Branches:
        r_tcp = np.asarray(r_tcp, dtype=float).reshape(-1, 3, 3)
        p_tcp = np.asarray(p_tcp, dtype=float).reshape(-1, 3)
        g = self.g
        n = len(p_tcp)
        wc, r6 = self.wrist_centres(r_tcp, p_tcp)
        rho = np.hypot(wc[:, 0], wc[:, 1])
        theta = np.arctan2(wc[:, 1], wc[:, 0])
        h = wc[:, 2] - g.d1
        l3, beta = g.l3, g.beta
        q = np.full((8, n, 6), np.nan)
        reach = np.hypot(rho, h)
        s = (reach ** 2 - g.a2 ** 2 - l3 ** 2) / (2 * g.a2 * l3)
        ok = np.abs(s) <= 1.0
        asin_s = np.arcsin(np.clip(s, -1.0, 1.0))
        for shoulder in (0, 1):
            q1 = theta if shoulder == 0 else _wrap(theta + np.pi)
            u = rho if shoulder == 0 else -rho
            c1, s1 = np.cos(q1), np.sin(q1)
            for elbow in (0, 1):
                q3 = beta - asin_s if elbow == 0 else _wrap(beta - np.pi + asin_s)
                a = q3 - beta
                k1 = g.a2 - l3 * np.sin(a)
                k2 = l3 * np.cos(a)
                q2 = _wrap(np.arctan2(u, h) - np.arctan2(k2, k1))
                phi = q2 + q3
                cp, sp = np.cos(phi), np.sin(phi)
                # R03 = Rz(q1) Ry(phi); M = R03ᵀ R6 = Rx(q4) Ry(q5) Rx(q6)
                r03 = np.zeros((n, 3, 3))
                r03[:, 0, 0] = c1 * cp
                r03[:, 0, 1] = -s1
                r03[:, 0, 2] = c1 * sp
                r03[:, 1, 0] = s1 * cp
                r03[:, 1, 1] = c1
                r03[:, 1, 2] = s1 * sp
                r03[:, 2, 0] = -sp
                r03[:, 2, 2] = cp
                m = np.einsum("nji,njk->nik", r03, r6)
                c5 = np.clip(m[:, 0, 0], -1.0, 1.0)
                for wrist in (0, 1):
                    b = 4 * shoulder + 2 * elbow + wrist
                    sign = 1.0 if wrist == 0 else -1.0
                    q5 = sign * np.arccos(c5)
                    q4 = np.arctan2(sign * m[:, 1, 0], -sign * m[:, 2, 0])
                    q6 = np.arctan2(sign * m[:, 0, 1], sign * m[:, 0, 2])
                    qb = np.stack([q1, q2, q3, q4, q5, q6], axis=1)
                    qb[~ok] = np.nan
                    q[b] = qb
        return Branches(q=q, reach=reach, radial=rho)
