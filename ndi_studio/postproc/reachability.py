"""Reachability: can the robot inspect the part where it lies?

The share of the part's area whose inspection pose has a valid joint solution at the
scanned placement, checked with the post-processor's own models: the probe's TCP on the
surface point, its z along the surface normal (the plan's pose convention,
:func:`~.robot_model.plan_to_tool_rotation` to the tool frame), turned about the normal
in ``turns`` steps (the travel direction is free) and, where that fails, tilted as the
robot fit tilts a pass (``RobotFitParams.tilts_deg``, inside the water column's
tolerance); every arm configuration of the closed
-form IK (:class:`~.analytic.SphericalWristIK`), and the same checks as every robot
target (:func:`~.checks.check_samples`: joint limits, the wrist-singularity and reach
margins). A point is reachable when any turn in any configuration passes.

The surface is sampled by its triangles (at most ``max_samples``, a deterministic
stride over them), each weighted by its area. Units mm, mm², robot base frame.
Beyond the paper; what a technician reads before anything is planned: whether the
part can be done where it lies, and why not where it cannot.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..config import CellConfig
from ..robots.analytic import SphericalWristIK, geometry_of
from ..robots.checks import FLAG_NAMES, CheckLimits, check_samples
from ..robots.robot_model import plan_to_tool_rotation, robot_for_cell


@dataclass
class Reachability:
    """share: reachable fraction of the sampled area; area_mm2 / unreachable_mm2: the
    part's area and the unreachable part of it (the share applied to the whole);
    samples: triangles checked; reasons: per unreachable sample its closest miss's
    problems, counted (the configuration and turn that failed fewest checks);
    points: (S, 3) mm, the samples' centroids, and ok (S,) which are reachable (for a
    picture; not in :meth:`to_dict`)."""

    share: float
    area_mm2: float
    unreachable_mm2: float
    samples: int
    turns: int
    reasons: dict[str, int] = field(default_factory=dict)
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    ok: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)

    @property
    def unreachable_points(self) -> np.ndarray:
        return self.points[~self.ok]

    def triangle_ok(self, vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
        """(T,) bool: each triangle of a surface takes its nearest sample's verdict."""
        from scipy.spatial import cKDTree

        if not len(self.points):
            return np.zeros(len(triangles), dtype=bool)
        cen = np.asarray(vertices, dtype=float)[np.asarray(triangles, dtype=np.int64)].mean(axis=1)
        return self.ok[cKDTree(self.points).query(cen, workers=-1)[1]]

    def to_dict(self) -> dict[str, Any]:
        return {"share": round(self.share, 6), "area_mm2": round(self.area_mm2, 3),
                "unreachable_mm2": round(self.unreachable_mm2, 3), "samples": self.samples, "turns": self.turns,
                "reasons": dict(sorted(self.reasons.items(), key=lambda kv: (-kv[1], kv[0]))),
                "method": "closed-form IK, every configuration, the probe turned about the normal and "
                          "tilted as the robot fit tilts; joint limits, wrist and reach margins as for every "
                          "robot target"}


#: the number of problems in a flag mask (checks.py's flags are bits below 256)
_POPCOUNT = np.array([bin(k).count("1") for k in range(256)], dtype=np.int64)


def _frames(normals: np.ndarray, turns: int) -> np.ndarray:
    """(turns, N, 3, 3) plan-convention rotations: z the normal, x turned about it."""
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    ref = np.where(np.abs(n[:, [0]]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    x0 = np.cross(ref, n)
    x0 /= np.linalg.norm(x0, axis=1, keepdims=True)
    y0 = np.cross(n, x0)
    out = []
    for k in range(turns):
        a = 2.0 * np.pi * k / turns
        x = np.cos(a) * x0 + np.sin(a) * y0
        out.append(np.stack([x, np.cross(n, x), n], axis=-1))
    return np.stack(out)


def _tilts(tilts_deg) -> list[np.ndarray]:
    """Rotations applied in the pose frame: none, then each tilt about the pose's x and
    y axes, both ways (the robot fit's tilts, inside the water column's tolerance)."""
    out = [np.eye(3)]
    for t in tilts_deg:
        for sign in (1.0, -1.0):
            a = np.radians(sign * t)
            c, s_ = np.cos(a), np.sin(a)
            out.append(np.array([[1.0, 0.0, 0.0], [0.0, c, -s_], [0.0, s_, c]]))
            out.append(np.array([[c, 0.0, s_], [0.0, 1.0, 0.0], [-s_, 0.0, c]]))
    return out


def reachability(vertices: np.ndarray, triangles: np.ndarray, cell: CellConfig, robot=None,
                 limits: CheckLimits | None = None, max_samples: int = 4000, turns: int = 8,
                 tilts_deg: tuple[float, ...] | None = None) -> Reachability | None:
    """The reachability of the surface ``vertices`` (V, 3) mm / ``triangles`` (T, 3)
    (normals towards the probe, as the meshed part's are) for the cell's robot (module
    docstring); None for a robot without a closed-form IK (not measured)."""
    from .robot_fit import RobotFitParams

    tilts_deg = RobotFitParams().tilts_deg if tilts_deg is None else tuple(tilts_deg)
    robot = robot if robot is not None else robot_for_cell(cell)
    geom = geometry_of(robot)
    if geom is None:
        return None
    limits = limits if limits is not None else CheckLimits(wrist_margin_deg=cell.robot.wrist_singularity_deg,
                                                           reach_margin_mm=cell.robot.reach_margin)
    limits = dataclasses.replace(limits, max_step_deg=1e9)      # independent points: no jumps between them
    V, T = np.asarray(vertices, dtype=float), np.asarray(triangles, dtype=np.int64)
    p = V[T]
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    keep = np.flatnonzero(area > 0)
    sel = keep[:: max(1, int(np.ceil(len(keep) / max_samples)))]
    if not len(sel):
        return Reachability(0.0, 0.0, 0.0, 0, turns)
    pos, w = p[sel].mean(axis=1), area[sel]
    ik = SphericalWristIK(robot, geom)
    frames = _frames(cross[sel], turns)                             # (turns, N, 3, 3)
    best = np.full(len(sel), np.iinfo(np.int64).max)              # per sample: the miss with fewest problems
    best_flags = np.zeros(len(sel), dtype=np.int64)
    todo = np.arange(len(sel))
    for tilt in _tilts(tilts_deg):                                  # untilted first; tilts where that fails
        if not len(todo):
            break
        rot = plan_to_tool_rotation((frames[:, todo] @ tilt).reshape(-1, 3, 3))
        br = ik.solve(rot, np.tile(pos[todo], (turns, 1)))
        for b in range(br.q.shape[0]):
            fl = check_samples(robot, br.q[b], None, limits, geom, br.reach, br.radial).flags.reshape(turns, -1)
            bits = _POPCOUNT[np.clip(fl, 0, 255)]
            k = np.argmin(bits, axis=0)
            cols = np.arange(len(todo))
            f, nb = fl[k, cols], bits[k, cols]
            better = nb < best[todo]
            best[todo] = np.where(better, nb, best[todo])
            best_flags[todo] = np.where(better, f, best_flags[todo])
        todo = todo[best[todo] > 0]
    ok = best == 0
    total = float(area.sum())
    share = float(w[ok].sum() / w.sum())
    reasons: dict[str, int] = {}
    for f in best_flags[~ok]:
        for bit, name in FLAG_NAMES.items():
            if int(f) & bit:
                reasons[name] = reasons.get(name, 0) + 1
    return Reachability(share, total, total * (1.0 - share), int(len(sel)), turns, reasons, pos, ok)
