"""The robot check of a plan as the post-processor runs it, without writing anything:
every robot target in program order with its joint values, confdata and verdict
(:func:`preview_program`), and the robot's shapes placed at a target's joint values
(:func:`robot_for_view`, :func:`capsules_at`) for whoever draws them (the window's
robot view).

Units: mm, the robot base frame (wobj0); joint values radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..config import CellConfig
from ..postproc.cell_check import check_program
from ..robots.link_shapes import Capsule, shapes_for_cell, world_capsules
from ..postproc.post import Offence, Verifier, check_inputs
from ..robots.robot_model import RobotModel, robot_for_cell
from ..postproc.targets import APPROACH, RETRACT
from ..types import Plan

__all__ = ["ProgramPreview", "Verifier", "capsules_at", "preview_program", "robot_for_view"]


@dataclass
class ProgramPreview:
    """The program's robot targets in program order (N rows, every pass: approach,
    its points, retract), as :class:`~ndi_studio.postproc.post.Verifier` solved them.

    position: (N, 3) TCP target, mm, base frame (rounded as RAPID writes it);
    q: (N, 6) joint values, rad (NaN where unsolved); confdata: (N, 4) int
    [cf1, cf4, cf6, cfx] (zeros where q is NaN); ok: (N,) True where the target and
    the move to it pass every blocking check; reason: (N,) why a target fails ("" when
    ok); note: (N,) non-blocking findings (axis speed: the controller slows down
    there), "" when none; label: (N,) e.g. "seg 3 pass 2 target 5 (scan)";
    segment, pass_index, index: (N,) the plan's segment id, pass number and point index
    (-1 approach, n retract).
    """

    position: np.ndarray
    q: np.ndarray
    confdata: np.ndarray
    ok: np.ndarray
    reason: list[str]
    label: list[str]
    segment: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    pass_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    note: list[str] = field(default_factory=list)
    #: the motions that would hit the part, the table or a fixture even lifted (one line each)
    collisions: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.position)

    @property
    def n_failed(self) -> int:
        """Number of targets that fail the checks."""
        return int(np.count_nonzero(~self.ok))

    def failed(self) -> np.ndarray:
        """Row numbers of the failing targets, in program order."""
        return np.nonzero(~self.ok)[0]

    def to_dict(self) -> dict:
        """Plain data (a saved session's ``results/robot_preview.json``): positions mm,
        joints rad rounded to 1e-9 (null where unsolved), the rest as they are."""
        q = np.round(np.asarray(self.q, dtype=float), 9)
        return {"position": np.round(self.position, 6).tolist(),
                "q": [[None if not np.isfinite(v) else float(v) for v in row] for row in q],
                "confdata": np.asarray(self.confdata, dtype=int).tolist(), "ok": [bool(v) for v in self.ok],
                "reason": list(self.reason), "label": list(self.label),
                "segment": np.asarray(self.segment, dtype=int).tolist(),
                "pass_index": np.asarray(self.pass_index, dtype=int).tolist(),
                "index": np.asarray(self.index, dtype=int).tolist(), "note": list(self.note),
                "collisions": list(self.collisions)}

    @classmethod
    def from_dict(cls, d: dict) -> "ProgramPreview":
        """The preview :meth:`to_dict` wrote; ValueError / KeyError / TypeError when it
        is not one (rows of different lengths, wrong shapes)."""
        q = np.array([[np.nan if v is None else float(v) for v in row] for row in d["q"]], dtype=float)
        pv = cls(position=np.asarray(d["position"], dtype=float).reshape(-1, 3), q=q.reshape(-1, 6),
                 confdata=np.asarray(d["confdata"], dtype=int).reshape(-1, 4),
                 ok=np.asarray(d["ok"], dtype=bool), reason=[str(x) for x in d["reason"]],
                 label=[str(x) for x in d["label"]], segment=np.asarray(d["segment"], dtype=int),
                 pass_index=np.asarray(d["pass_index"], dtype=int), index=np.asarray(d["index"], dtype=int),
                 note=[str(x) for x in d["note"]], collisions=[str(x) for x in d["collisions"]])
        n = len(pv.position)
        if any(len(x) != n for x in (pv.q, pv.confdata, pv.ok, pv.reason, pv.label, pv.segment, pv.pass_index,
                                     pv.index, pv.note)):
            raise ValueError("the preview's rows differ in length")
        return pv


def _by_target(offences: Sequence[Offence]) -> dict[tuple[int, int, int], str]:
    """(segment, pass, index) → the offences' text ("problems: reason", joined by "; ")."""
    out: dict[tuple[int, int, int], list[str]] = {}
    for o in offences:
        out.setdefault((o.segment, o.pass_index, o.index), []).append(f"{', '.join(o.problems)}: {o.reason}")
    return {k: "; ".join(v) for k, v in out.items()}


def _label(segment: int, pass_index: int, index: int, kind: int, scan: np.ndarray) -> str:
    if kind == APPROACH:
        what = "approach"
    elif kind == RETRACT:
        what = "retract"
    else:
        what = "scan" if bool(scan[index]) else "skip"
    return f"seg {segment} pass {pass_index} target {index} ({what})"


def preview_program(plan: Plan, cell: CellConfig, verifier: Verifier | None = None,
                    obstacles=None) -> ProgramPreview:
    """Check ``plan`` on the cell's robot exactly as ``ndi-studio post`` does (the same
    input checks, NdiError on a plan the post-processor refuses outright, e.g. another
    standoff; then :meth:`Verifier.verify`) and lay out every robot target. Writes
    nothing. ``verifier``: a :class:`Verifier` of ``cell`` to reuse (building one loads
    the robot model); ``obstacles``: the cell's, to check every motion for collision
    as the post-processor does (when every target passes)."""
    check_inputs(plan, cell)
    verifier = verifier or Verifier(cell)
    ver = verifier.verify(plan)
    collisions: list[str] = []
    if ver.ok and obstacles is not None:
        check, _ = check_program(cell, verifier.solver, ver.solved, verifier.q_home, obstacles)
        collisions = [c.line() for c in check.collisions]
    blocking, speed = _by_target(ver.offences), _by_target(ver.speed_flags)
    passes = [p for seg in plan.segments for p in seg.passes]
    if len(passes) != len(ver.solved):
        raise RuntimeError(f"the verifier solved {len(ver.solved)} passes of {len(passes)}")
    pos, qs, conf, ok, reason, note, label, sid, pid, idx = [], [], [], [], [], [], [], [], [], []
    for p, sp in zip(passes, ver.solved):
        t = sp.targets
        finite = np.isfinite(sp.q).all(axis=1)
        pos.append(t.pos)
        qs.append(sp.q)
        conf.append(np.where(finite[:, None], sp.conf, 0))
        for row in range(len(t)):
            key = (t.segment, t.pass_index, int(t.index[row]))
            why = blocking.get(key, "" if finite[row] else "unsolved: no joint solution")
            ok.append(not why)
            reason.append(why)
            note.append(speed.get(key, ""))
            label.append(_label(t.segment, t.pass_index, int(t.index[row]), int(t.kind[row]), p.scan))
            sid.append(t.segment)
            pid.append(t.pass_index)
            idx.append(int(t.index[row]))
    return ProgramPreview(
        position=np.concatenate(pos) if pos else np.zeros((0, 3)),
        q=np.concatenate(qs) if qs else np.zeros((0, 6)),
        confdata=np.concatenate(conf).astype(int) if conf else np.zeros((0, 4), dtype=int),
        ok=np.array(ok, dtype=bool), reason=reason, label=label, segment=np.array(sid, dtype=int),
        pass_index=np.array(pid, dtype=int), index=np.array(idx, dtype=int), note=note, collisions=collisions)




def robot_for_view(cell: CellConfig) -> tuple[RobotModel, list[Capsule]]:
    """The cell's robot (its ``[robot] model``, with the probe tool) and its shapes:
    the arm's capsules, the probe body and the water column."""
    robot = robot_for_cell(cell)
    return robot, shapes_for_cell(cell, robot)


def capsules_at(robot: RobotModel, shapes: Sequence[Capsule], q: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The shapes placed at joint values ``q`` (rad): (segment starts (K, 3), ends
    (K, 3), radii (K,)), mm, base frame."""
    _, a, b, r = world_capsules(robot, shapes, q)
    return a, b, r
