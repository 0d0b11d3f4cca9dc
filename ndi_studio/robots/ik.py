"""Inverse kinematics: damped least squares on Pinocchio's frame Jacobian, and whole
passes solved in one configuration.

:func:`dls` is the numerical solver (any serial arm Pinocchio loads). A pass is solved
by :class:`PassSolver`:

* robots with the ABB six-axis structure (the IRB-120, the IRB 1200; see
  ``analytic.py``) get all eight configurations of every sample in closed form; each configuration (and each turn of
  axis 6) is a candidate, made continuous along the pass;
* other robots: the first sample is solved by DLS from several seeds, and each
  distinct solution is carried along the pass, every sample seeded from the previous
  one, so the pass stays in that configuration.

The candidate kept is the one with the fewest problem samples, then the largest margin
to the joint limits and the wrist singularity (margins above a cap count as equal),
then the fewest turns of axis 6, then the one closest to a reference posture (the
previous pass, or home). Every target is then verified by Pinocchio's
forward kinematics and polished by DLS where it misses the tolerance.

Units: mm and radians; rotations (…, 3, 3) with the frame's axes as columns.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .analytic import ArmGeometry, SphericalWristIK, geometry_of
from .checks import FK, UNREACHABLE, CheckLimits, SampleChecks, check_samples
from .robot_model import RobotModel

_TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class DlsOptions:
    """Damped least squares. damping: λ² added to J Jᵀ (m and rad units);
    tol_*: convergence; max_step_rad: largest joint update per iteration."""

    max_iter: int = 100
    damping: float = 1e-8
    tol_pos_mm: float = 1e-7
    tol_rot_rad: float = 1e-9
    max_step_rad: float = 0.5


def rotation_angle(ra: np.ndarray, rb: np.ndarray) -> np.ndarray:
    """Angle between rotations (…, 3, 3), radians (accurate for small angles)."""
    m = np.einsum("...ji,...jk->...ik", ra, rb)
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    v = np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], axis=-1)
    return np.arctan2(np.linalg.norm(v, axis=-1) / 2.0, (tr - 1.0) / 2.0)


def pose_errors(robot: RobotModel, qs: np.ndarray, rs: np.ndarray, ps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """FK of (N, nq) joint values against target poses: (position error mm, angle deg)."""
    qs = np.asarray(qs, dtype=float).reshape(-1, robot.nq)
    pos = np.full(len(qs), np.inf)
    rot = np.full(len(qs), np.inf)
    ok = np.isfinite(qs).all(axis=1)
    if ok.any():
        r_fk, p_fk = robot.fk_batch(qs[ok])
        pos[ok] = np.linalg.norm(p_fk - np.asarray(ps).reshape(-1, 3)[ok], axis=1)
        rot[ok] = np.degrees(rotation_angle(r_fk, np.asarray(rs).reshape(-1, 3, 3)[ok]))
    return pos, rot


def dls(robot: RobotModel, r: np.ndarray, p: np.ndarray, q0: np.ndarray,
        opts: DlsOptions = DlsOptions()) -> tuple[np.ndarray, bool]:
    """Solve TCP pose (r, p mm) from seed ``q0`` by damped least squares.

    Returns (q, converged). The error is log6 of the target seen from the current TCP
    frame; the Jacobian is the frame Jacobian in the local frame times Jlog6.
    """
    model, data, fid = robot.model, robot.data, robot.tcp_frame
    target = pin.SE3(np.asarray(r, dtype=float), np.asarray(p, dtype=float) / 1000.0)
    q = np.array(q0, dtype=float)
    tol_p = opts.tol_pos_mm / 1000.0
    eye = np.eye(6)
    for _ in range(opts.max_iter):
        pin.forwardKinematics(model, data, q)
        current = pin.updateFramePlacement(model, data, fid)
        d_m = current.actInv(target)
        err = pin.log6(d_m).vector
        if np.linalg.norm(err[:3]) < tol_p and np.linalg.norm(err[3:]) < opts.tol_rot_rad:
            return q, True
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
        jac = pin.Jlog6(d_m.inverse()) @ jac
        v = jac.T @ np.linalg.solve(jac @ jac.T + opts.damping * eye, err)
        n = np.abs(v).max()
        if n > opts.max_step_rad:
            v *= opts.max_step_rad / n
        q = pin.integrate(model, q, v)
    pin.forwardKinematics(model, data, q)
    current = pin.updateFramePlacement(model, data, fid)
    err = pin.log6(current.actInv(target)).vector
    return q, bool(np.linalg.norm(err[:3]) < tol_p * 10 and np.linalg.norm(err[3:]) < opts.tol_rot_rad * 10)


def default_seeds(robot: RobotModel, n: int = 24, seed: int = 0) -> np.ndarray:
    """Deterministic seeds: the zero posture (clipped into the limits) and ``n`` random
    postures inside the limits (wide joints restricted to ±π)."""
    rng = np.random.default_rng(seed)
    lo = np.maximum(robot.lower, -np.pi)
    hi = np.minimum(robot.upper, np.pi)
    zero = np.clip(np.zeros(robot.nq), lo, hi)
    return np.vstack([zero, rng.uniform(lo, hi, size=(n, robot.nq))])


def solve_ik(robot: RobotModel, r: np.ndarray, p: np.ndarray, seeds: np.ndarray | None = None,
             opts: DlsOptions = DlsOptions()) -> np.ndarray | None:
    """One solution inside the joint limits for TCP pose (r, p mm), or None.

    Seeds are tried in order; the first converged solution within limits wins.
    """
    for s in (default_seeds(robot) if seeds is None else np.asarray(seeds, dtype=float)):
        q, ok = dls(robot, r, p, s, opts)
        if not ok:
            continue
        q = robot.wrap_into_limits(q)
        if robot.within_limits(q):
            return q
    return None


@dataclass
class PassSolution:
    """Joint values for every sample of a pass.

    q: (N, nq) rad (NaN where unsolved); checks: per-sample problem flags;
    branch: ABB cfx of the configuration chosen (ABB six-axis structure) or the index of the
    candidate (other robots); reach, radial: wrist-centre distances from joint 2 and
    from axis 1 (mm, ABB six-axis structure only); fk_pos_mm, fk_rot_deg: FK errors of the
    verified samples (NaN elsewhere).
    """

    q: np.ndarray
    checks: SampleChecks
    branch: int
    reach: np.ndarray | None = None
    radial: np.ndarray | None = None
    fk_pos_mm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fk_rot_deg: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def flags(self) -> np.ndarray:
        return self.checks.flags

    @property
    def ok(self) -> bool:
        return not bool(self.checks.flags.any())


def _unwrap_finite(q: np.ndarray, joints: tuple[int, ...]) -> np.ndarray:
    """Unwrap the given columns along the sequence, over the finite rows only."""
    q = q.copy()
    fin = np.isfinite(q).all(axis=1)
    if fin.sum() > 1:
        for j in joints:
            q[fin, j] = np.unwrap(q[fin, j])
    return q


class PassSolver:
    """Solves passes for one robot (see the module docstring).

    limits: safety checks; margin_cap_deg: margins above this count as equal, so the
    posture closest to the reference decides; dls: numerical solver options; seeds:
    first-sample seeds for robots without a closed form.
    """

    def __init__(self, robot: RobotModel, limits: CheckLimits = CheckLimits(), margin_cap_deg: float = 20.0,
                 dls_options: DlsOptions = DlsOptions(), seeds: np.ndarray | None = None):
        self.robot = robot
        self.limits = limits
        self.margin_cap_deg = margin_cap_deg
        self.dls_options = dls_options
        self.geometry: ArmGeometry | None = geometry_of(robot)
        self.analytic = SphericalWristIK(robot, self.geometry) if self.geometry is not None else None
        self.seeds = default_seeds(robot) if seeds is None else np.asarray(seeds, dtype=float)

    # ---------------------------------------------------------------- candidates
    def _analytic_candidates(self, r, p):
        branches = self.analytic.solve(r, p)
        lo, hi = self.robot.lower, self.robot.upper
        out = []
        for b in range(8):
            qb = _unwrap_finite(branches.q[b], (0, 3, 5))
            fin = np.isfinite(qb).all(axis=1)
            if fin.any():
                for j in (0, 3):  # one turn only fits these: shift towards zero
                    qb[:, j] += _TWO_PI * np.round(-np.nanmean(qb[fin, j]) / _TWO_PI)
                j6 = qb[fin, 5]
                ks = [k for k in range(-3, 4)
                      if j6.min() + k * _TWO_PI >= lo[5] - 1e-9 and j6.max() + k * _TWO_PI <= hi[5] + 1e-9]
                if not ks:
                    ks = [int(np.round(-np.mean(j6) / _TWO_PI))]
                ks.sort(key=lambda k: (abs(np.mean(j6) + k * _TWO_PI), k))  # fewest turns first
            else:
                ks = [0]
            for rank, k in enumerate(ks):
                c = qb.copy()
                c[:, 5] += k * _TWO_PI
                out.append((b, rank, c))
        return out, branches.reach, branches.radial

    def _chain(self, r, p, q_start):
        """DLS along the samples, each seeded from the previous solution."""
        n = len(p)
        q = np.full((n, self.robot.nq), np.nan)
        seed = q_start
        for i in range(n):
            qi, ok = dls(self.robot, r[i], p[i], seed, self.dls_options)
            if ok:
                q[i] = qi
                seed = qi
        return q

    def _numeric_candidates(self, r, p):
        firsts: list[np.ndarray] = []
        for s in self.seeds:
            q, ok = dls(self.robot, r[0], p[0], s, self.dls_options)
            if not ok:
                continue
            q = self.robot.wrap_into_limits(q)
            if not any(np.allclose(q, f, atol=1e-4) for f in firsts):
                firsts.append(q)
        if not firsts:
            firsts = [self.seeds[0]]
        return [(i, 0, self._chain(r, p, f)) for i, f in enumerate(firsts)]

    # ---------------------------------------------------------------- solving
    def solve(self, r: np.ndarray, p: np.ndarray, dt: np.ndarray | None = None,
              verify: np.ndarray | None = None, q_ref: np.ndarray | None = None) -> PassSolution:
        """Solve N TCP poses (r (N,3,3), p (N,3) mm) in one configuration.

        dt: (N-1,) planned time of each step, s (for the axis-speed check); verify: (N,)
        bool, the samples that are robot targets (FK-checked; default all); q_ref: the
        posture to stay close to.
        """
        r = np.asarray(r, dtype=float).reshape(-1, 3, 3)
        p = np.asarray(p, dtype=float).reshape(-1, 3)
        n = len(p)
        verify = np.ones(n, dtype=bool) if verify is None else np.asarray(verify, dtype=bool)
        reach = radial = None
        if self.analytic is not None:
            cands, reach, radial = self._analytic_candidates(r, p)
        else:
            cands = self._numeric_candidates(r, p)
        q_ref = np.zeros(self.robot.nq) if q_ref is None else np.asarray(q_ref, dtype=float)
        best = None
        for b, rank, c in cands:
            chk = check_samples(self.robot, c, dt, self.limits, self.geometry, reach, radial)
            n_bad = int(np.count_nonzero(chk.flags))
            fin = np.isfinite(chk.margin)
            margin = float(chk.margin[fin].min()) if fin.any() else -np.inf
            dist = float(np.abs(c[0] - q_ref).sum()) if np.isfinite(c[0]).all() else np.inf
            key = (n_bad, -min(margin, self.margin_cap_deg), rank, round(dist, 9), b)
            if best is None or key < best[0]:
                best = (key, b, c, chk)
        _, branch, q, chk = best
        q = q.copy()
        fk_pos = np.full(n, np.nan)
        fk_rot = np.full(n, np.nan)
        idx = np.nonzero(verify & np.isfinite(q).all(axis=1))[0]
        if len(idx):
            pos, rot = pose_errors(self.robot, q[idx], r[idx], p[idx])
            miss = (pos > self.limits.fk_pos_mm) | (rot > self.limits.fk_rot_deg)
            for k in np.nonzero(miss)[0]:  # polish by DLS, keep the configuration
                i = idx[k]
                qi, ok = dls(self.robot, r[i], p[i], q[i], self.dls_options)
                if ok and np.abs(qi - q[i]).max() < 1e-3:
                    q[i] = qi
                    pos[k], rot[k] = (v[0] for v in pose_errors(self.robot, qi, r[i], p[i]))
            fk_pos[idx], fk_rot[idx] = pos, rot
            bad = (pos > self.limits.fk_pos_mm) | (rot > self.limits.fk_rot_deg)
            chk.flags[idx[bad]] |= FK
        chk.flags[verify & ~np.isfinite(q).all(axis=1)] |= UNREACHABLE
        return PassSolution(q=q, checks=chk, branch=int(branch), reach=reach, radial=radial,
                            fk_pos_mm=fk_pos, fk_rot_deg=fk_rot)


def solve_pass(robot: RobotModel, r: np.ndarray, p: np.ndarray, dt: np.ndarray | None = None,
               limits: CheckLimits = CheckLimits(), q_ref: np.ndarray | None = None,
               seeds: np.ndarray | None = None) -> PassSolution:
    """Convenience: :meth:`PassSolver.solve` with a fresh solver."""
    return PassSolver(robot, limits, seeds=seeds).solve(r, p, dt=dt, q_ref=q_ref)
