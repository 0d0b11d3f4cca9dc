"""The judge's inspected triangles per move of a pass, for any skip-ahead pattern.

Units and frames: mm, the plan's (robot base) frame; triangles are those of the
judge's :class:`~ndi_studio.coverage.SurfaceModel` of the segment mesh.

The coverage model (``shared/coverage-model.md``) sweeps the footprint along every
move i → i+1 whose two end points have ``scan`` true, at 0, 1, 2 … mm from its start,
plus the final point of each run. The sweep positions of one move do not depend on
the other moves, and a run's final point is the end point of its last move; so the
triangles a pass inspects under *any* pattern of scan flags are the union, over its
inspecting moves j, of

    M_j = triangles inspected from the sweep positions of move j and from point j+1

(the start point of move j is its position at 0 mm). :class:`PassAtlas` computes M_j
once per pass with the judge's own functions (:func:`~ndi_studio.coverage.sweep_positions`,
:func:`~ndi_studio.coverage.column_holds`, :func:`~ndi_studio.coverage.inspected_by`),
so redundancy elimination and the coverage fill can try skip patterns by set unions
instead of judging the pass again. The result equals
:func:`~ndi_studio.coverage.judge_pass` for the same pattern (the tests check it).
"""

from __future__ import annotations

import numpy as np

from ..coverage import ModelConstants, SurfaceModel, column_holds, inspected_by, sweep_positions
from ..geometry import normalize, quat_to_matrix
from ..types import Pass, ProbeSpec


class _Moves:
    """M_j of each move, computed when first asked for (for passes with many short
    moves, where one judge call per move would cost more than the judging itself)."""

    def __init__(self, atlas: "PassAtlas"):
        self._a = atlas
        self._cache: dict[int, np.ndarray] = {}

    def __len__(self) -> int:
        return max(self._a.n_points - 1, 0)

    def __getitem__(self, j: int) -> np.ndarray:
        j = int(j)
        if not 0 <= j < len(self):
            raise IndexError(j)
        if j not in self._cache:
            self._cache[j] = self._a._tris_of_moves(np.array([j]))
        return self._cache[j]

    def __iter__(self):
        return (self[j] for j in range(len(self)))


class PassAtlas:
    """Per-move inspected triangles of one pass (N points, N − 1 moves).

    The water column is tested on ``surface``; the inspected triangles are those of
    ``inspect`` (default: ``surface``; a model of a subset of its triangles — the red
    ones — keeps the lookups small).

    move_tris: N − 1 sorted int64 arrays (triangle ids of M_j) — a list, or for passes
    whose moves average fewer than ``lazy_below`` sweep positions a lazy sequence that
    computes each M_j when asked; then :meth:`inspected_ids` judges the inspecting
    moves together (one call, as :func:`~ndi_studio.coverage.judge_pass`) and caches
    the result per scan pattern. move_length (N − 1,) mm; positions: sweep positions
    evaluated; holding: how many of them held the water column.
    """

    def __init__(self, surface: SurfaceModel, p: Pass, probe: ProbeSpec,
                 constants: ModelConstants | None = None, lazy_below: float = 4.0,
                 inspect: SurfaceModel | None = None):
        c = constants or ModelConstants()
        # the water column is tested on ``surface``; what is inspected is looked up in
        # ``inspect`` (default: the same) — e.g. only the red triangles, for speed
        self._surface, self._probe, self._c = surface, probe, c
        self._insp_surface = inspect if inspect is not None else surface
        n = len(p)
        self.n_points = n
        self.n_triangles = self._insp_surface.n_triangles
        full = Pass(p.points, p.quats, np.ones(n, dtype=bool))
        sw = sweep_positions(full, c.sample_step_mm)
        self.move_length = sw.move_length.copy()
        # the end point of every move, posed as the judge poses a run's final point
        pts = np.concatenate([sw.points, p.points]) if n else sw.points
        rot = np.concatenate([sw.rotations, quat_to_matrix(normalize(p.quats))]) if n else sw.rotations
        hold = column_holds(surface, pts, rot, probe, c).holds
        P = len(sw)
        self._pts, self._rot, self._P = pts, rot, P
        self._sw_hold, self._pt_hold = hold[:P], hold[P:]
        # positions of move j at t < 1 (the pass's last position, t = 1, is point N-1)
        self._inner = sw.t < 1.0
        self._order = np.argsort(sw.move, kind="stable")
        self._mv_sorted = sw.move[self._order]
        self.positions = int(P)
        self.holding = int(hold[:P].sum())
        self._pattern_cache: dict[bytes, np.ndarray] = {}
        self._unit_cache: dict[tuple, np.ndarray] = {}
        self.lazy = n > 1 and P / (n - 1) < lazy_below
        if self.lazy:
            self.move_tris = _Moves(self)
        else:
            self.move_tris = [self._tris_of_moves(np.array([j])) for j in range(max(n - 1, 0))]

    def _tris_of_moves(self, moves: np.ndarray) -> np.ndarray:
        """Triangle ids inspected from the positions of the given moves and their end points."""
        sel_list, end_pts = [], []
        for j in moves:
            lo, hi = np.searchsorted(self._mv_sorted, [j, j + 1])
            sel = self._order[lo:hi]
            sel_list.append(sel[self._inner[sel] & self._sw_hold[sel]])
            if self._pt_hold[j + 1]:
                end_pts.append(self._P + j + 1)
        idx = np.concatenate(sel_list + [np.asarray(end_pts, dtype=np.int64)]).astype(np.int64)
        if len(idx) == 0:
            return np.zeros(0, dtype=np.int64)
        return np.flatnonzero(inspected_by(self._insp_surface, self._pts[idx], self._rot[idx], self._probe, self._c))

    def units(self, moves: np.ndarray, chunk_mm: float = 10.0) -> list[np.ndarray]:
        """The given moves (sorted) as units for restoring skipped stretches: single
        moves, or — for a lazy atlas — runs of consecutive moves up to ``chunk_mm`` long."""
        moves = np.asarray(moves, dtype=np.int64)
        if not self.lazy:
            return [moves[i:i + 1] for i in range(len(moves))]
        out, cur, length = [], [], 0.0
        for j in moves:
            if cur and (j != cur[-1] + 1 or length + self.move_length[j] > chunk_mm):
                out.append(np.array(cur, dtype=np.int64))
                cur, length = [], 0.0
            cur.append(int(j))
            length += float(self.move_length[j])
        if cur:
            out.append(np.array(cur, dtype=np.int64))
        return out

    def unit_tris(self, unit: np.ndarray) -> np.ndarray:
        """Triangle ids inspected by a unit of moves (see :meth:`units`)."""
        if len(unit) == 1:
            return self.move_tris[int(unit[0])]
        key = ("u",) + tuple(int(j) for j in unit)
        if key not in self._unit_cache:
            self._unit_cache[key] = self._tris_of_moves(unit)
        return self._unit_cache[key]

    @staticmethod
    def inspecting(scan: np.ndarray) -> np.ndarray:
        """(N − 1,) bool: moves whose two end points scan."""
        s = np.asarray(scan, dtype=bool)
        return s[:-1] & s[1:] if len(s) > 1 else np.zeros(0, dtype=bool)

    def inspected_ids(self, scan: np.ndarray) -> np.ndarray:
        """Sorted unique triangle ids the pass inspects with these scan flags."""
        act = np.flatnonzero(self.inspecting(scan))
        if len(act) == 0:
            return np.zeros(0, dtype=np.int64)
        if self.lazy:
            key = np.asarray(scan, dtype=bool).tobytes()
            if key not in self._pattern_cache:
                self._pattern_cache[key] = self._tris_of_moves(act)
            return self._pattern_cache[key]
        # sorted unique ids through a mask (linear; np.unique sorts or hashes the
        # concatenation, several times the moves' ids)
        m = np.zeros(self.n_triangles, dtype=bool)
        m[np.concatenate([self.move_tris[j] for j in act])] = True
        return np.flatnonzero(m)

    def inspected(self, scan: np.ndarray) -> np.ndarray:
        """(T,) bool mask of :meth:`inspected_ids`."""
        m = np.zeros(self.n_triangles, dtype=bool)
        m[self.inspected_ids(scan)] = True
        return m

    def scan_length(self, scan: np.ndarray) -> float:
        """Length of the inspecting moves, mm."""
        return float(self.move_length[self.inspecting(scan)].sum())


def pass_counts(atlases: list[PassAtlas], scans: list[np.ndarray], n_triangles: int) -> np.ndarray:
    """(T,) int32: how many different passes inspect each triangle."""
    count = np.zeros(n_triangles, dtype=np.int32)
    for a, s in zip(atlases, scans):
        ids = a.inspected_ids(s)
        count[ids] += 1
    return count


def figures(surface: SurfaceModel, atlases: list[PassAtlas], scans: list[np.ndarray], probe: ProbeSpec,
            extra_masks: list[np.ndarray] | None = None, extra_scan_mm: float = 0.0) -> dict:
    """Coverage figures of the model on the segment mesh (no edge band, no transit):
    coverage, redundant, scan_length_mm, efficiency, inspected/red area (mm²).
    ``extra_masks``: (T,) masks of further passes (judged separately) with their scan
    length ``extra_scan_mm``."""
    count = pass_counts(atlases, scans, surface.n_triangles)
    for m in extra_masks or []:
        count += m
    area = surface.areas
    A = surface.total_area
    insp = float(area[count > 0].sum())
    scan = sum(a.scan_length(s) for a, s in zip(atlases, scans)) + float(extra_scan_mm)
    w = float(probe.scan_width)
    return {
        "coverage": round(insp / A, 6),
        "redundant": round(float(area[count >= 2].sum()) / A, 6),
        "scan_length_mm": round(scan, 3),
        "efficiency": round(insp / (w * scan), 6) if scan > 0 else 0.0,
        "red_area_mm2": round(A - insp, 3),
    }
