"""The collision check of a verified program in the cell: the model from the cell file
and the obstacles, the check with its avoidance, and what ``post_report.json`` says.

The robot's shapes are :func:`~ndi_studio.postproc.link_shapes.irb120_shapes` with the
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
from .collision import CollisionModel
from .link_shapes import irb120_shapes
from .obstacles import Obstacle
from .robot_model import RobotModel
from .transits import ProgramCheck, ProgramChecker


def growth(cell: CellConfig, shape_name: str) -> float:
    """How much a robot shape is grown, mm: the water column by ``water_margin``, the
    links and the probe body by ``margin``."""
    c = cell.collision
    return c.water_margin if shape_name == "water" else c.margin


def collision_model(cell: CellConfig, robot: RobotModel, obstacles: list[Obstacle]) -> CollisionModel:
    """Robot shapes of the cell (grown, :func:`growth`) and the obstacles in one model."""
    shapes = irb120_shapes(robot, cell.tool.body_radius, 0.0, probe=cell.probe)
    shapes = [s.inflated(growth(cell, s.name)) if growth(cell, s.name) > 0 else s for s in shapes]
    return CollisionModel(robot, shapes, obstacles)


def check_program(cell: CellConfig, solver, solved, q_home: np.ndarray, obstacles: list[Obstacle]
                  ) -> tuple[ProgramCheck, float]:
    """Check (and lift where needed) every motion of the solved program; returns the
    check and its seconds."""
    t = time.perf_counter()
    model = collision_model(cell, solver.robot, obstacles)
    c = cell.collision
    # sampled so a shape grown by g moves at most 2 g between samples (links: the margin itself)
    steps = [min(c.margin, 2.0 * growth(cell, s.name)) if s.name == "water" else c.margin for s in model.shapes]
    checker = ProgramChecker(model, solver, steps, c.via_step, c.via_max_height, cell.motion.clearance)
    return checker.check(solved, q_home), time.perf_counter() - t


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
