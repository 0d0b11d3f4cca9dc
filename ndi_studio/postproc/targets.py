"""Robot targets of a plan: TCP poses rounded as RAPID writes them, plus the samples
between them that the safety checks walk through.

Per pass, in execution order: the **approach** target (first pose lifted by the
clearance along its surface normal), the pass points, the **retract** target (last
pose lifted likewise). Indices follow the plan: pass point i has index i, the approach
target -1, the retract target N. The TCP pose is the plan pose turned 180° about its x
axis (tool z into the part); the TCP is the on-surface point.

Rounding is that of the robtargets (mm to 3 decimals, quaternions to 6 decimals,
renormalised after rounding, w ≥ 0), and the rounded pose is what the robot is solved
for, so FK of the joint solution reproduces the written robtarget.

A linear move inspects when both its ends are pass points with ``scan`` true; it runs
at the scan speed, every other move at the transit speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import matrix_to_quat, quat_to_matrix
from ..types import Pass
from ..robots.robot_model import plan_to_tool_rotation

APPROACH, POINT, RETRACT = 0, 1, 2
KIND_NAMES = {APPROACH: "approach", POINT: "point", RETRACT: "retract"}


def round_mm(p: np.ndarray) -> np.ndarray:
    """Positions rounded to 0.001 mm (no negative zero)."""
    return np.round(np.asarray(p, dtype=float), 3) + 0.0


def round_quat(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (w first) rounded to 6 decimals and renormalised: the largest
    component is recomputed from the others, so the written value is unit to ~1e-6;
    sign chosen with w ≥ 0 (then the first non-zero component positive)."""
    q = np.asarray(q, dtype=float).reshape(-1, 4)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    # canonical sign: first component with |value| > 1e-12 positive
    lead = np.argmax(np.abs(q) > 1e-12, axis=1)
    sgn = np.sign(q[np.arange(len(q)), lead])
    q = q * np.where(sgn == 0, 1.0, sgn)[:, None]
    r = np.round(q, 6)
    k = np.argmax(np.abs(r), axis=1)
    rows = np.arange(len(r))
    rest = np.sum(r ** 2, axis=1) - r[rows, k] ** 2
    r[rows, k] = np.sign(r[rows, k]) * np.round(np.sqrt(np.clip(1.0 - rest, 0.0, None)), 6)
    return r + 0.0


@dataclass
class PassTargets:
    """The robot targets of one pass (M = N + 2 rows, execution order).

    segment: segment id; pass_index: pass number within the segment; kind: (M,)
    APPROACH/POINT/RETRACT; index: (M,) plan index (-1 approach, N retract); pos: (M, 3)
    rounded mm; quat: (M, 4) rounded w-first; rot: (M, 3, 3) rotation of ``quat``;
    acquire: (M,) True where the probe acquires on the move ending here;
    inspect: (M-1,) True where the move from row i to row i+1 inspects.
    """

    segment: int
    pass_index: int
    kind: np.ndarray
    index: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    rot: np.ndarray
    acquire: np.ndarray
    inspect: np.ndarray

    def __len__(self) -> int:
        return len(self.pos)


def pass_targets(segment: int, pass_index: int, p: Pass, clearance: float) -> PassTargets:
    """Targets of plan pass ``p`` with approach and retract ``clearance`` mm off the part."""
    n = len(p)
    r_plan = quat_to_matrix(p.quats)
    normal = r_plan[:, :, 2]
    pos = np.vstack([p.points[:1] + clearance * normal[:1], p.points, p.points[-1:] + clearance * normal[-1:]])
    r_tool = plan_to_tool_rotation(r_plan)
    r_tool = np.concatenate([r_tool[:1], r_tool, r_tool[-1:]])
    quat = round_quat(matrix_to_quat(r_tool))
    kind = np.full(n + 2, POINT)
    kind[0], kind[-1] = APPROACH, RETRACT
    index = np.concatenate([[-1], np.arange(n), [n]])
    inspect = np.zeros(n + 1, dtype=bool)
    if n > 1:
        inspect[1:n] = p.scan[:-1] & p.scan[1:]
    acquire = np.concatenate([[False], inspect])
    return PassTargets(segment=int(segment), pass_index=int(pass_index), kind=kind, index=index,
                       pos=round_mm(pos), quat=quat, rot=quat_to_matrix(quat), acquire=acquire, inspect=inspect)


def slerp_pairs(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Row-wise slerp between unit quaternions q0[i] and q1[i] at t[i] (all (K, …))."""
    q0 = np.asarray(q0, dtype=float)
    q1 = np.array(q1, dtype=float)
    d = np.sum(q0 * q1, axis=1)
    q1[d < 0] *= -1
    d = np.abs(d)
    th = np.arccos(np.clip(d, -1.0, 1.0))
    small = th < 1e-6
    s = np.sin(np.where(small, 1.0, th))
    w0 = np.where(small, 1 - t, np.sin((1 - t) * th) / s)
    w1 = np.where(small, t, np.sin(t * th) / s)
    out = w0[:, None] * q0 + w1[:, None] * q1
    return out / np.linalg.norm(out, axis=1, keepdims=True)


@dataclass
class PassSamples:
    """Targets plus intermediate samples of the linear moves between them.

    rot, pos: (S, 3, 3), (S, 3) mm; target: (S,) row of PassTargets the sample belongs
    to (intermediate samples belong to the move's end); is_target: (S,) bool;
    dt: (S-1,) planned time of each step, s.
    """

    rot: np.ndarray
    pos: np.ndarray
    target: np.ndarray
    is_target: np.ndarray
    dt: np.ndarray


def pass_samples(t: PassTargets, scan_speed: float, transit_speed: float, step_mm: float = 5.0,
                 step_deg: float = 5.0, ori_speed_deg: float = 500.0) -> PassSamples:
    """Sample every linear move of the pass at most ``step_mm`` / ``step_deg`` apart.

    The step time is the longer of distance / TCP speed and angle / reorientation speed
    (the TCP speed is the scan speed on inspecting moves, else the transit speed).
    """
    m = len(t)
    dp = np.diff(t.pos, axis=0)
    dist = np.linalg.norm(dp, axis=1)
    qa, qb = t.quat[:-1], t.quat[1:]
    ang = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(qa * qb, axis=1)), 0.0, 1.0)))
    nsub = np.maximum(1, np.maximum(np.ceil(dist / step_mm), np.ceil(ang / step_deg))).astype(int)
    speed = np.where(t.inspect, scan_speed, transit_speed)
    move_time = np.maximum(dist / speed, ang / ori_speed_deg)
    # sample rows: target 0, then for each move j the nsub[j] samples ending at target j+1
    move_of = np.repeat(np.arange(m - 1), nsub)
    start = np.concatenate([[0], np.cumsum(nsub)[:-1]])
    frac = (np.arange(len(move_of)) - start[move_of] + 1) / nsub[move_of]
    pos = t.pos[move_of] + frac[:, None] * dp[move_of]
    quat = slerp_pairs(qa[move_of], qb[move_of], frac)
    is_end = np.isclose(frac, 1.0)
    pos[is_end] = t.pos[move_of[is_end] + 1]
    quat_rot = quat_to_matrix(quat)
    quat_rot[is_end] = t.rot[move_of[is_end] + 1]
    rot = np.concatenate([t.rot[:1], quat_rot])
    pos = np.concatenate([t.pos[:1], pos])
    target = np.concatenate([[0], move_of + 1])
    is_target = np.concatenate([[True], is_end])
    dt = (move_time / nsub)[move_of]
    return PassSamples(rot=rot, pos=pos, target=target, is_target=is_target, dt=dt)
