"""The collision check of a verified program in the cell: the model from the cell file
and the obstacles, the check with its avoidance, and what ``post_report.json`` says.

The robot's shapes are :func:`~ndi_studio.robots.link_shapes.robot_shapes` with the
probe body of ``[tool] body_radius``. The links and the probe body are grown by
``[collision] margin`` (mm; their sizes are estimates), the water column by
``water_margin`` (its box is the configured footprint); capsules grow in every
direction, the cylinders sideways (their ends stay at the flange, the probe face and
the TCP). Motions are sampled so no point of a link moves more than the margin, and no
point of the water column more than twice its margin, between samples. See :mod:`~ndi_studio.postproc.transits` for the motions
and the lifts, :mod:`~ndi_studio.postproc.collision` for the distances.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..config import CellConfig
from .collision import COARSE_MM, CollisionModel, densify_map
from ..robots.link_shapes import robot_shapes
from .obstacles import Obstacle
from ..robots.robot_model import RobotModel
from .transits import ProgramCheck, ProgramChecker


def growth(cell: CellConfig, shape_name: str) -> float:
    """How much a robot shape is grown, mm: the water column by ``water_margin``, the
    links and the probe body by ``margin``."""
    c = cell.collision
    return c.water_margin if shape_name == "water" else c.margin


def collision_model(cell: CellConfig, robot: RobotModel, obstacles: list[Obstacle]) -> CollisionModel:
    """Robot shapes of the cell (grown, :func:`growth`) and the obstacles in one model."""
    shapes = robot_shapes(robot, cell.tool.body_radius, 0.0, probe=cell.probe)
    shapes = [s.inflated(growth(cell, s.name)) if growth(cell, s.name) > 0 else s for s in shapes]
    return CollisionModel(robot, shapes, obstacles)


def check_program(cell: CellConfig, solver, solved, q_home: np.ndarray, obstacles: list[Obstacle],
                  model: CollisionModel | None = None) -> tuple[ProgramCheck, float]:
    """Check (and lift where needed) every motion of the solved program; returns the
    check and its seconds. ``model``: the collision model of these obstacles when one
    is at hand (the robot fit's), else it is built."""
    t = time.perf_counter()
    if model is None:
        model = collision_model(cell, solver.robot, obstacles)
    c = cell.collision
    checker = ProgramChecker(model, solver, _steps(cell, model), c.via_step, c.via_max_height, cell.motion.clearance)
    return checker.check(solved, q_home), time.perf_counter() - t


def _steps(cell: CellConfig, model: CollisionModel) -> list[float]:
    """Sample spacing per shape, mm: a shape grown by g moves at most 2 g between samples
    (links: the margin itself)."""
    c = cell.collision
    return [min(c.margin, 2.0 * growth(cell, s.name)) if s.name == "water" else c.margin for s in model.shapes]


#: which obstacle names a blocked move when several are hit there: a fixture first
def _rank(name: str) -> int:
    return 0 if name.startswith("fixture") else 1 if name == "table" else 2


class PassCollider:
    """The collision check of one solved pass's linear moves (approach, scan and retract
    moves), as the program check samples them, told per target row: which rows' moves
    hit what, and how deep. The planner's robot fit asks it while it shapes passes, so
    the program check confirms rather than discovers."""

    def __init__(self, cell: CellConfig, robot: RobotModel, obstacles: list[Obstacle]):
        self.model = collision_model(cell, robot, obstacles)
        self.step = np.maximum(np.asarray(_steps(cell, self.model), dtype=float), 1.0)
        #: clearance (mm, of the grown shapes) the approach and the retract pose keep from every
        #: obstacle but the part (a fixture, the table), so the transits to and from them can be
        #: lifted clear
        self.end_clearance = float(cell.collision.margin)

    def pose_hits(self, p) -> dict[int, tuple[str, str, float]]:
        """{target row: (shape, obstacle, signed distance mm)} of the pass points whose
        probe body or water column certainly meets an obstacle (no inverse kinematics:
        :meth:`~ndi_studio.postproc.collision.CollisionModel.tool_hits`); point i is
        row i + 1."""
        from ..robots.robot_model import plan_to_tool_rotation

        hits = self.model.tool_hits(plan_to_tool_rotation(p.rotations()), p.points)
        return {i + 1: h for i, h in enumerate(hits) if h is not None}

    def hits(self, sp) -> dict[int, tuple[str, str, float]]:
        """{target row: (shape, obstacle, signed distance mm at the first colliding
        sample of the move into that row)} for a solved pass (``q_path`` and
        ``sample_target``); {} when clear or not solved everywhere."""
        q = np.asarray(sp.q_path, dtype=float)
        if len(q) == 0 or not np.isfinite(q).all() or sp.sample_target is None:
            return {}
        dense, origin = densify_map(self.model.frames, self.model.shapes, q, self.step)
        rows = np.asarray(sp.sample_target)[origin]
        found: dict[int, tuple[int, str, str, int]] = {}
        for shape, ob, col in self.model.sample_hits(dense):
            for r in np.unique(rows[col]):
                k = int(np.flatnonzero(col & (rows == r))[0])
                cur = found.get(int(r))
                if cur is None or _rank(ob) < cur[0]:
                    found[int(r)] = (_rank(ob), shape, ob, k)
        out = {r: (shape, ob, float(self.model.depth_at(shape, ob, dense[k])))
               for r, (_, shape, ob, k) in sorted(found.items())}
        # the two ends, where the transits start and end, keep a clearance
        for row, qe in ((0, q[0]), (int(np.asarray(sp.sample_target)[-1]), q[-1])):
            if row in out:
                continue
            # the estimate (within COARSE_MM) first; coal's distance only where it is close
            near = [c for c in self.model.check(qe[None], exact=False)
                    if c.obstacle != "part" and c.distance < self.end_clearance + COARSE_MM]
            near = [(c.shape, c.obstacle, c.distance if not c.candidates else
                     self.model.exact_at(c.shape, c.obstacle, qe)[0]) for c in near]
            near = [n for n in near if n[2] < self.end_clearance]
            if near:
                out[row] = min(near, key=lambda n: (_rank(n[1]), n[2]))
        return dict(sorted(out.items()))


def collision_report(check: ProgramCheck | None, obstacles: list[Obstacle] | None, cell: CellConfig) -> dict[str, Any]:
    """``post_report.json: collision``: what was checked, the smallest clearance of each
    link to each obstacle over the program (mm, of the grown shapes; negative =
    penetration), the lifted transits and any collision left."""
    if check is None:
        return {"checked": False, "reason": "no obstacles given (no environment.json beside the plan)"}
    per_link: dict[str, dict[str, float]] = {}
    for (shape, ob), d in check.clearance.items():
        per_link.setdefault(shape, {})[ob] = round(float(d), 2)
    worst = {s: min(v.items(), key=lambda kv: kv[1]) for s, v in per_link.items()}
    return {
        "checked": True,
        "margin_mm": cell.collision.margin,
        "water_margin_mm": cell.collision.water_margin,
        "obstacles": [{"name": o.name, "kind": o.kind, "exempt": list(o.exempt)} for o in obstacles or []],
        "n_motions": check.n_motions,
        "n_samples": check.n_samples,
        "lifted_transits": list(check.lifted),
        "n_vias": sum(len(v) for v in check.entry.values()) + len(check.exit),
        "collisions": [c.to_dict() for c in check.collisions],
        "min_clearance_mm": per_link,
        "closest_obstacle_per_link": {s: {"obstacle": kv[0], "clearance_mm": kv[1]} for s, kv in worst.items()},
    }
