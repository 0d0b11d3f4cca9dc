"""Every motion of a program checked for collision, and the transits that collide
lifted over what they hit.

The program (RAPID as :mod:`~ndi_studio.postproc.rapid` writes it) is, in order:
``MoveAbsJ`` home → per pass a ``MoveJ`` to its approach target, the pass's linear
moves (approach, scan and skip-ahead moves, retract) → ``MoveAbsJ`` home. Joint moves
are sampled in joint space (the controller interpolates the axes), linear moves at the
post-processor's Cartesian samples with their joint solutions; both are then densified
(:func:`~ndi_studio.postproc.collision.densify`) so no shape point moves more than the
margin between samples.

**Avoidance.** A transit (a joint move between passes, or from or to home) that
collides is replaced by joint moves through via targets at a via height, directly
above where it starts and above where it ends (``V1``/``V2`` before a pass's approach;
from home only ``V2``; before the final move home only ``X1``), keeping the
orientations of the two ends; each leg is checked like any joint move. Heights are tried lowest first: each end's height and the
top of the tallest obstacle plus the cell's clearance, each raised in steps of
``[collision] via_step`` up to ``via_max_height``; the first height whose joint moves
are clear and whose vias pass the robot checks is taken. A linear move of a pass that collides
cannot be moved without changing the inspection: the program is then refused.

Units: mm, radians (joint samples), degrees only in reports. Frames: robot base frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .collision import CollisionModel, PairClearance, densify
from ..robots.confdata import confdata
from .targets import round_mm, round_quat
from ..geometry import matrix_to_quat, quat_to_matrix


@dataclass
class ViaTarget:
    """A transit via: ``tag`` V1/V2 (before a pass's approach) or X1/X2 (before home);
    ``index`` its trajectory.csv index (-3, -2 before the approach; N+1, N+2 after the
    last retract); pos mm (rounded), quat w-first (rounded), q rad, conf (4,)."""

    tag: str
    index: int
    pos: np.ndarray
    quat: np.ndarray
    q: np.ndarray
    conf: np.ndarray


@dataclass
class Collision:
    """A motion that hits: which, the robot shape and obstacle, the signed distance
    (mm, negative = penetration), the obstacle's closest point (mm) and the TCP there;
    ``segment``/``pass_index``: the pass the motion belongs to (a transit: the pass it
    leads to, or leaves for home), ``where``: the motion in words."""

    motion: str
    shape: str
    obstacle: str
    distance_mm: float
    point: tuple[float, float, float] | None
    tcp: tuple[float, float, float]
    segment: int | None = None
    pass_index: int | None = None
    where: str = ""

    def to_dict(self) -> dict[str, Any]:
        r = lambda v: None if v is None else [round(float(x), 3) for x in v]  # noqa: E731
        return {"motion": self.motion, "link": self.shape, "obstacle": self.obstacle,
                "distance_mm": round(self.distance_mm, 3), "closest_point": r(self.point), "tcp": r(self.tcp)}

    def line(self) -> str:
        at = "" if self.point is None else " at ({:.1f}, {:.1f}, {:.1f}) mm".format(*self.point)
        return (f"{self.motion}: {self.shape} hits {self.obstacle} ({-self.distance_mm:.1f} mm deep){at}, "
                "TCP at ({:.1f}, {:.1f}, {:.1f})".format(*self.tcp))


@dataclass
class ProgramCheck:
    """What the check found: vias per pass (entry) and before home (exit), collisions
    left (none: the program may be written), the smallest clearance per (shape,
    obstacle) over the whole program, sample count, transits lifted."""

    entry: dict[int, list[ViaTarget]] = field(default_factory=dict)
    exit: list[ViaTarget] = field(default_factory=list)
    collisions: list[Collision] = field(default_factory=list)
    clearance: dict[tuple[str, str], float] = field(default_factory=dict)
    n_samples: int = 0
    n_motions: int = 0
    lifted: list[str] = field(default_factory=list)


def _joint_line(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    return np.vstack([qa, qb])


class ProgramChecker:
    """Checks and repairs one program's motions (see the module docstring).

    model: the collision model; solver: the post-processor's PassSolver (vias are
    solved and checked like targets); margin_mm: sample spacing bound (mm, one or one
    per shape of the model); via_step_mm,
    via_max_mm: the lifts tried; clearance_mm: the cell's approach height.
    """

    def __init__(self, model: CollisionModel, solver, margin_mm, via_step_mm: float, via_max_mm: float,
                 clearance_mm: float):
        self.model, self.solver = model, solver
        self.step = np.maximum(np.asarray(margin_mm, dtype=float), 1.0)
        self.via_step, self.via_max, self.clearance = float(via_step_mm), float(via_max_mm), float(clearance_mm)
        self._candidates: dict[tuple[str, str], list] = {}
        tops = [ob.top() for ob in model.obstacles if ob.kind == "mesh"]
        self.top = max(tops) if tops else -np.inf

    # ----------------------------------------------------------------- sampling
    def _samples(self, qs: np.ndarray) -> np.ndarray:
        return densify(self.model.frames, self.model.shapes, qs, self.step)

    def _first_hit(self, label: str, qs: np.ndarray, results: list[PairClearance]) -> Collision | None:
        hits = [p for p in results if p.first_hit >= 0]
        if not hits:
            return None
        worst = min(hits, key=lambda p: p.distance)
        _, p_tcp = self.solver.robot.fk(qs[worst.sample])
        return Collision(label, worst.shape, worst.obstacle, worst.distance, worst.point, tuple(p_tcp))

    def _measure(self, label: str, qs: np.ndarray, check: ProgramCheck, keep_if_hit: bool = True
                 ) -> Collision | None:
        """Check one motion; its worst collision, if any. Its clearances are kept (exact
        for half-spaces and hits; for meshes an estimate and its nearest samples,
        measured once at the end by :meth:`_settle`) unless it hits and not
        ``keep_if_hit`` (a direct transit about to be lifted is not run)."""
        dense = self._samples(qs)
        results = self.model.check(dense, exact=False)
        hit = self._first_hit(label, dense, results)
        if hit is not None and not keep_if_hit:
            return hit
        check.n_samples += len(dense)
        check.n_motions += 1
        for p in results:
            key = (p.shape, p.obstacle)
            if p.candidates:
                self._candidates.setdefault(key, []).extend(p.candidates)
            else:
                check.clearance[key] = min(check.clearance.get(key, np.inf), p.distance)
        return hit

    def _settle(self, check: ProgramCheck) -> None:
        """The mesh clearances: coal's distance at the program's nearest estimates."""
        for key, cands in self._candidates.items():
            best = sorted(cands, key=lambda c: c[0])[:3]
            d = min(self.model.exact_at(key[0], key[1], q)[0] for _, q in best)
            check.clearance[key] = min(check.clearance.get(key, np.inf), d)
        self._candidates = {}

    # -------------------------------------------------------------------- vias
    def _via(self, tag: str, index: int, pos: np.ndarray, quat: np.ndarray, q_ref: np.ndarray) -> ViaTarget | None:
        p = round_mm(pos)
        qt = round_quat(quat)[0]
        sol = self.solver.solve(quat_to_matrix(qt[None])[0][None], p[None], q_ref=q_ref)
        if not sol.ok or not np.isfinite(sol.q).all():
            return None
        q = sol.q[0]
        conf = confdata(q[None], self.solver.geometry)[0] if self.solver.geometry is not None else np.zeros(4, int)
        return ViaTarget(tag, index, p, qt, q, conf)

    def _lift(self, label: str, qa, pose_a, qb, pose_b, tags, indices, check: ProgramCheck,
              from_home: bool, to_home: bool) -> list[ViaTarget] | None:
        """The vias of the first clear lift of a colliding transit, or None."""
        (ra, pa), (rb, pb) = pose_a, pose_b
        ends = [pa[2], pb[2]] + ([self.top + self.clearance] if np.isfinite(self.top) else [])
        steps = self.via_step * np.arange(0, int(self.via_max // self.via_step) + 1)
        low, high = min(pa[2], pb[2]), max(ends) + self.via_max
        heights = sorted({round(float(z0 + h), 1) for z0 in ends for h in steps})
        for z in (h for h in heights if low + 1.0 < h <= high):
            vias: list[ViaTarget] = []
            if not from_home:
                v = self._via(tags[0], indices[0], np.array([pa[0], pa[1], z]), matrix_to_quat(ra[None])[0], qa)
                if v is None:
                    continue
                vias.append(v)
            if not to_home:
                v = self._via(tags[1], indices[1], np.array([pb[0], pb[1], z]), matrix_to_quat(rb[None])[0], qb)
                if v is None:
                    continue
                vias.append(v)
            chain = [qa] + [v.q for v in vias] + [qb]
            if all(self._clear(_joint_line(chain[k], chain[k + 1])) for k in range(len(chain) - 1)):
                for k in range(len(chain) - 1):
                    self._measure(label, _joint_line(chain[k], chain[k + 1]), check)
                return vias
        return None

    def _clear(self, qs: np.ndarray) -> bool:
        return self.model.clear(self._samples(qs))

    def _transit(self, label: str, qa, qb, tags, indices, check: ProgramCheck, from_home=False, to_home=False):
        hit = self._measure(label, _joint_line(qa, qb), check, keep_if_hit=False)
        if hit is None:
            return []
        robot = self.solver.robot
        vias = self._lift(label, qa, robot.fk(qa), qb, robot.fk(qb), tags, indices, check, from_home, to_home)
        if vias is None:
            check.collisions.append(self._measure(label, _joint_line(qa, qb), check))
            return []
        check.lifted.append(label)
        return vias

    # ----------------------------------------------------------------- program
    def check(self, solved, q_home: np.ndarray) -> ProgramCheck:
        """Check a verified program: ``solved`` the post-processor's solved passes (each
        with ``targets``, ``q`` at the targets and ``q_path`` at every sample)."""
        check = ProgramCheck()
        q_prev, prev_label, prev_words = np.asarray(q_home, dtype=float), "home", "home"
        for i, sp in enumerate(solved):
            t = sp.targets
            name, words = f"segment {t.segment} pass {t.pass_index}", f"pass {t.pass_index} of segment {t.segment}"
            label = f"transit {prev_label} → {name} approach"
            k = len(check.collisions)
            vias = self._transit(label, q_prev, sp.q[0], ("V1", "V2"), (-3, -2), check, from_home=(i == 0))
            if vias:
                check.entry[i] = vias
            _tag(check.collisions[k:], t, f"the transit from {prev_words} to the approach of {words}")
            hit = self._measure(f"{name} (approach, scan and retract moves)", sp.q_path, check)
            if hit is not None:
                check.collisions.append(hit)
                _tag([hit], t, f"the approach, scan and retract moves of {words}")
            q_prev, prev_label, prev_words = sp.q[-1], f"{name} retract", f"the retract of {words}"
        n = len(solved[-1].targets) - 2 if solved else 0
        k = len(check.collisions)
        check.exit = self._transit(f"transit {prev_label} → home", q_prev, np.asarray(q_home, dtype=float),
                                   ("X1", "X2"), (n + 1, n + 2), check, to_home=True)
        if solved:
            _tag(check.collisions[k:], solved[-1].targets, f"the transit from {prev_words} to home")
        self._settle(check)
        return check


def _tag(collisions: list[Collision], t, where: str) -> None:
    """Name the pass (``t``: its PassTargets) and the motion in words of collisions."""
    for c in collisions:
        c.segment, c.pass_index, c.where = int(t.segment), int(t.pass_index), where
