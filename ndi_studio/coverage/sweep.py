"""Where the probe's footprint is evaluated along a pass: the model's sweep positions.

A move is the straight segment between consecutive pass points i → i+1; it is an
*inspecting* move if both ends have ``scan`` True, otherwise a transit (skip-ahead)
move. A *run* is a maximal chain of consecutive inspecting moves. Sweep positions, as
in ``shared/coverage-model.md``: along every inspecting move of length L, at arc
length s = 0, step, 2·step, … < L from its start point (so the last step is shorter),
plus the final point of each run. Positions are linear in the points, orientations
slerped (t = s / L). Units: mm; frame: the plan's (robot base) frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import normalize, quat_to_matrix
from ..types import Pass

# tolerance when counting steps so that an exactly integer length L gives positions
# 0 … L-1 (plus the next point), not a spurious one at L - 1e-13
_COUNT_EPS = 1e-9


@dataclass
class Sweep:
    """Sweep positions of one pass (P positions, N pass points, N-1 moves).

    points (P, 3) mm; quats (P, 4) w first; rotations (P, 3, 3), columns = pose x, y, z;
    move (P,) index i of the move i → i+1 each position lies on (a run's final point
    belongs to the run's last move); t (P,) in [0, 1] along that move.
    move_length (N-1,) mm; inspecting (N-1,) bool.
    """

    points: np.ndarray
    quats: np.ndarray
    rotations: np.ndarray
    move: np.ndarray
    t: np.ndarray
    move_length: np.ndarray
    inspecting: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    @property
    def scan_length_mm(self) -> float:
        """Total length of the inspecting moves."""
        return float(self.move_length[self.inspecting].sum())

    @property
    def transit_length_mm(self) -> float:
        """Total length of the pass's moves that touch a scan-false point."""
        return float(self.move_length[~self.inspecting].sum())


def move_lengths(p: Pass) -> np.ndarray:
    """(N-1,) straight-line lengths of a pass's moves, mm."""
    return np.linalg.norm(np.diff(p.points, axis=0), axis=1)


def inspecting_moves(p: Pass) -> np.ndarray:
    """(N-1,) bool: moves whose two end points both have scan True."""
    return p.scan[:-1] & p.scan[1:]


def slerp_pairs(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Row-wise spherical interpolation between unit quaternions q0[k] and q1[k] at t[k].

    Same formula as :func:`ndi_studio.geometry.slerp` (shorter arc; normalised linear
    interpolation when the two are within ~1.8°), vectorised over pairs.
    """
    q0 = normalize(np.asarray(q0, dtype=float))
    q1 = normalize(np.asarray(q1, dtype=float))
    t = np.asarray(t, dtype=float)[:, None]
    d = np.sum(q0 * q1, axis=1, keepdims=True)
    q1 = np.where(d < 0, -q1, q1)
    d = np.abs(d)
    near = d > 0.9995
    th = np.arccos(np.clip(d, -1.0, 1.0))
    s = np.sin(th)
    s = np.where(near, 1.0, s)
    out_slerp = (np.sin((1 - t) * th) * q0 + np.sin(t * th) * q1) / s
    out_lin = normalize(q0 + t * (q1 - q0))
    return np.where(near, out_lin, out_slerp)


#: with ``merge``, a short move's start within this share of the step (along its run) of
#: another position adds no position of its own: 0.1 mm at the model's 1 mm step
MERGE_FRACTION = 0.1


def sweep_positions(p: Pass, step: float = 1.0, merge: bool = False) -> Sweep:
    """The model's sweep positions along ``p`` (see the module docstring).

    ``merge``: a move shorter than ``step`` starts no position of its own where its run
    already has one within the same ``MERGE_FRACTION × step`` cell of its arc length —
    a pass sampled far finer than the step (a million points on a few hundred
    millimetres) is then swept about ten times per step instead of once per point,
    and coincident points add nothing. Positions on longer moves and each run's final
    point are always kept, so a plan whose points are a step or more apart sweeps
    exactly as without it."""
    n = len(p)
    length = move_lengths(p) if n > 1 else np.zeros(0)
    insp = inspecting_moves(p) if n > 1 else np.zeros(0, dtype=bool)
    moves = np.flatnonzero(insp)
    count = np.ceil(length[moves] / step - _COUNT_EPS).astype(np.int64)
    count = np.maximum(count, 0)
    mv = np.repeat(moves, count)
    k = np.arange(len(mv)) - np.repeat(np.cumsum(count) - count, count)
    L = length[mv]
    t = np.where(L > 0, k * step / np.where(L > 0, L, 1.0), 0.0)
    # final point of each run: an inspecting move not followed by an inspecting one
    nxt = np.append(insp[1:], False)
    ends = np.flatnonzero(insp & ~nxt)
    mv = np.concatenate([mv, ends])
    t = np.concatenate([t, np.ones(len(ends))])
    order = np.lexsort((t, mv))
    mv, t = mv[order], t[order]
    if merge and len(mv):
        keep = _merged(mv, t, length, insp, step, MERGE_FRACTION * step)
        mv, t = mv[keep], t[keep]
    a, b = p.points[mv], p.points[mv + 1]
    pts = a + t[:, None] * (b - a)
    q = slerp_pairs(p.quats[mv], p.quats[mv + 1], t)
    at_end = t >= 1.0
    pts[at_end] = p.points[mv[at_end] + 1]
    q[at_end] = normalize(p.quats[mv[at_end] + 1])
    return Sweep(pts, q, quat_to_matrix(q), mv, t, length, insp)


def _merged(mv: np.ndarray, t: np.ndarray, length: np.ndarray, insp: np.ndarray, step: float,
            cell_mm: float) -> np.ndarray:
    """(P,) bool: the positions :func:`sweep_positions` keeps with ``merge`` (positions
    sorted by move, then t)."""
    start = np.r_[0.0, np.cumsum(length)]                    # arc length at each move's start
    run_start = insp & ~np.r_[False, insp[:-1]]
    run_of_move = np.cumsum(run_start) - 1                     # run index of every move
    run_origin = start[np.flatnonzero(run_start)]
    run = run_of_move[mv]
    s = start[mv] + t * length[mv] - run_origin[run]           # arc length along the run
    cell = np.floor(s / cell_mm + 1e-9).astype(np.int64)
    droppable = (t == 0.0) & (length[mv] < step)
    firm = ~droppable
    key = run * (int(cell.max()) + 2) + cell
    firm_cells = np.unique(key[firm])
    keep = firm.copy()
    cand = np.flatnonzero(droppable & ~np.isin(key, firm_cells))
    if len(cand):
        _, first = np.unique(key[cand], return_index=True)     # the first candidate in each free cell
        keep[cand[first]] = True
    return keep
