"""Safety checks on joint solutions along a pass: limits, singularities, reach, speed.

Every robot target (and every intermediate sample of a linear move, see
``post.py``) gets a bit mask of problems; anything non-zero blocks the RAPID output.
Units: joint values in radians inside, degrees and mm in messages; ``dt`` in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .analytic import ArmGeometry
from .robot_model import RobotModel

UNREACHABLE = 1   # no inverse kinematics solution
LIMIT = 2         # outside a joint limit
WRIST = 4         # |axis 5| inside the wrist-singularity margin
REACH = 8         # wrist centre too close to the workspace boundary
SHOULDER = 16     # wrist centre too close to axis 1
JUMP = 32         # joint change between consecutive samples too large (configuration change)
SPEED = 64        # an axis would exceed its maximum speed at the planned TCP speed
FK = 128          # forward kinematics does not reproduce the target

FLAG_NAMES = {UNREACHABLE: "unreachable", LIMIT: "joint limit", WRIST: "wrist singularity",
              REACH: "workspace boundary", SHOULDER: "shoulder singularity", JUMP: "configuration jump",
              SPEED: "axis speed", FK: "FK check"}


@dataclass(frozen=True)
class CheckLimits:
    """What counts as safe.

    wrist_margin_deg: |axis 5| must stay above this (ABB wrist singularity at 0).
    reach_margin_mm: the wrist centre stays this far inside the reach shell and away
    from axis 1. max_step_deg: largest change of any axis between consecutive samples.
    speed_factor: allowed fraction of each axis' maximum speed.
    fk_pos_mm / fk_rot_deg: forward-kinematics tolerance of every target.
    joint_margin_deg: every axis stays this far inside its limits (0: the limits).
    """

    wrist_margin_deg: float = 5.0
    reach_margin_mm: float = 10.0
    max_step_deg: float = 20.0
    speed_factor: float = 1.0
    fk_pos_mm: float = 0.01
    fk_rot_deg: float = 0.01
    joint_margin_deg: float = 0.0


@dataclass
class SampleChecks:
    """Per-sample results. flags: (N,) int bit mask; margin: (N,) smallest distance to
    a joint limit or to the wrist-singularity margin, degrees (negative = violated);
    speed_ratio: (N,) required / allowed axis speed on the step into the sample;
    speed_joint: (N,) axis with the worst ratio; step_deg: (N,) largest axis change
    into the sample."""

    flags: np.ndarray
    margin: np.ndarray
    speed_ratio: np.ndarray
    speed_joint: np.ndarray
    step_deg: np.ndarray


def wrist_angle_deg(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Distance of the wrist joint from its singularity (0 or ±180°), degrees."""
    s = np.abs(np.sin(np.asarray(q)[..., robot.wrist_joint]))
    return np.degrees(np.arcsin(np.clip(s, 0.0, 1.0)))


def check_samples(robot: RobotModel, q: np.ndarray, dt: np.ndarray | None, limits: CheckLimits,
                  geometry: ArmGeometry | None = None, reach: np.ndarray | None = None,
                  radial: np.ndarray | None = None) -> SampleChecks:
    """Check (N, nq) joint values along a sequence; ``dt`` (N-1,) planned step times."""
    q = np.asarray(q, dtype=float)
    n = len(q)
    flags = np.zeros(n, dtype=np.int64)
    finite = np.isfinite(q).all(axis=1)
    flags[~finite] |= UNREACHABLE
    qd = np.degrees(np.where(finite[:, None], q, 0.0))
    lo, hi = np.degrees(robot.lower), np.degrees(robot.upper)
    lim_margin = np.minimum(qd - lo, hi - qd).min(axis=1)
    flags[finite & (lim_margin < limits.joint_margin_deg - 1e-7)] |= LIMIT
    wrist = wrist_angle_deg(robot, np.where(finite[:, None], q, 0.0))
    w_margin = wrist - limits.wrist_margin_deg
    flags[finite & (w_margin <= 0)] |= WRIST
    margin = np.where(finite, np.minimum(lim_margin, w_margin), -np.inf)
    if geometry is not None and reach is not None:
        m = limits.reach_margin_mm
        bad = (reach > geometry.reach_max - m) | (reach < geometry.reach_min + m)
        flags[finite & bad] |= REACH
    if radial is not None:
        flags[radial < limits.reach_margin_mm] |= SHOULDER
    speed_ratio = np.zeros(n)
    speed_joint = np.zeros(n, dtype=np.int64)
    step = np.zeros(n)
    if n > 1:
        dq = np.abs(np.diff(qd, axis=0))
        both = finite[1:] & finite[:-1]
        step[1:] = np.where(both, dq.max(axis=1), 0.0)
        flags[1:][both & (step[1:] > limits.max_step_deg)] |= JUMP
        if dt is not None:
            dt = np.maximum(np.asarray(dt, dtype=float), 1e-9)
            vmax = np.degrees(robot.velocity) * limits.speed_factor
            ratio = dq / dt[:, None] / vmax[None, :]
            speed_ratio[1:] = np.where(both, ratio.max(axis=1), 0.0)
            speed_joint[1:] = ratio.argmax(axis=1)
            flags[1:][both & (speed_ratio[1:] > 1.0)] |= SPEED
    return SampleChecks(flags, margin, speed_ratio, speed_joint, step)


def describe(robot: RobotModel, q: np.ndarray, flags: int, checks: SampleChecks, i: int,
             limits: CheckLimits, dt: np.ndarray | None = None, geometry: ArmGeometry | None = None,
             reach: float | None = None, radial: float | None = None,
             fk_err: tuple[float, float] | None = None) -> str:
    """A readable reason for sample ``i`` (joint values ``q`` of that sample)."""
    parts: list[str] = []
    qd = np.degrees(q) if np.isfinite(q).all() else None
    if flags & UNREACHABLE:
        if geometry is not None and reach is not None and reach > geometry.reach_max:
            parts.append(f"out of reach: wrist centre {reach:.1f} mm from joint 2 (arm reaches {geometry.reach_max:.1f})")
        elif geometry is not None and reach is not None and reach < geometry.reach_min:
            parts.append(f"too close to the robot: wrist centre {reach:.1f} mm from joint 2 (min {geometry.reach_min:.1f})")
        else:
            parts.append("no inverse kinematics solution")
    if flags & LIMIT and qd is not None:
        lo, hi = np.degrees(robot.lower), np.degrees(robot.upper)
        for j in np.nonzero((qd < lo - 1e-7) | (qd > hi + 1e-7))[0]:
            parts.append(f"axis {j + 1} at {qd[j]:.2f} deg outside [{lo[j]:.0f}, {hi[j]:.0f}]")
    if flags & WRIST and qd is not None:
        parts.append(f"axis {robot.wrist_joint + 1} at {qd[robot.wrist_joint]:.2f} deg, within "
                     f"{limits.wrist_margin_deg:g} deg of the wrist singularity")
    if flags & REACH and reach is not None and geometry is not None:
        parts.append(f"near the workspace boundary: wrist centre {reach:.1f} mm from joint 2 "
                     f"(keep {limits.reach_margin_mm:g} mm inside {geometry.reach_min:.1f}..{geometry.reach_max:.1f})")
    if flags & SHOULDER and radial is not None:
        parts.append(f"wrist centre {radial:.1f} mm from axis 1 (shoulder singularity, margin "
                     f"{limits.reach_margin_mm:g} mm)")
    if flags & JUMP:
        parts.append(f"joints change by {checks.step_deg[i]:.1f} deg from the previous sample "
                     f"(max {limits.max_step_deg:g}): configuration change")
    if flags & SPEED:
        j = int(checks.speed_joint[i])
        vmax = np.degrees(robot.velocity[j]) * limits.speed_factor
        parts.append(f"axis {j + 1} would need {checks.speed_ratio[i] * vmax:.0f} deg/s (max {vmax:.0f})"
                     " at the planned TCP speed")
    if flags & FK and fk_err is not None:
        parts.append(f"FK check failed: {fk_err[0]:.4f} mm, {fk_err[1]:.4f} deg "
                     f"(tolerance {limits.fk_pos_mm:g} mm, {limits.fk_rot_deg:g} deg)")
    return "; ".join(parts) if parts else "ok"
