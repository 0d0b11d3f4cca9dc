"""The selection problem as plain data: the candidate moves of one segment, what they
cost and what they inspect, and the plan's targets.

Units and frames: mm, mm², s, mm/s; points in the robot base frame. A candidate is a
:class:`~ndi_studio.types.Pass` of N points (N − 1 moves); its moves are the problem's
columns, pass by pass, in the order given (move j of candidate p is column
``offsets[p] + j``). What a move inspects is the judge's (its ``M_j`` of
:class:`~ndi_studio.refine.pass_atlas.PassAtlas`), grouped into
:class:`~ndi_studio.refine.selection.atoms.Atoms`.

The time of a selection (:func:`pattern_time`), in the terms of the coverage model's
``inspection_time_s`` (shared/coverage-model.md):

- scan: the inspecting moves' length / the scan speed;
- transit: a used pass's skipped moves between its first and last inspecting move /
  the transit speed (the route trims the idle ends: :func:`~ndi_studio.refine.route.trim_idle_ends`);
- starts: ``start_cost_s`` per run (a maximal stretch of inspecting moves);
- passes: ``pass_cost_s`` per used pass (the cell's water-on and settle, the judge's
  ``pass_start_s``);
- links: per used pass, half the distance from each of its two end points to the
  nearest end point of another candidate of the segment, over the transit speed. The
  links of a route of k passes sum to at least this estimate over all of them, less
  the halves at the route's two ends (each link leaves one pass's end and enters
  another's); it is linear, and it never charges a single-pass segment more than
  its nearest neighbour's distance.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ...errors import NdiError
from ...types import Pass
from .atoms import Atoms


@dataclass(frozen=True)
class SelectionParams:
    """coverage, edge_coverage: the targets on the segment surface (fractions of its
    area and of its edge band's; the plan's 99 % / 98 %, as report.html and the batch
    summary judge them); start_cost_s: time charged per run (a transit ↔ scan speed
    change and the acquisition trigger; the judge counts none, so 0 mirrors it; 0.2 s
    is what 10 mm of scanning costs at 50 mm/s, enough to keep a pass from breaking
    into runs for a few mm); pass_cost_s: per used pass (None: the cell's
    ``pass_start_s``); link_estimate: charge the between-pass transit estimate
    (module docstring); mip_rel_gap: the solver stops when (objective − bound) /
    objective is at most this; node_limit: branch-and-bound nodes at most (both
    deterministic: no time limit is ever set); shortfall_tol: when the targets cannot
    be met, the time is minimised at the best coverage less this (fraction)."""

    coverage: float = 0.99
    edge_coverage: float = 0.98
    start_cost_s: float = 0.2
    pass_cost_s: float | None = None
    link_estimate: bool = True
    mip_rel_gap: float = 0.005
    node_limit: int = 5000
    shortfall_tol: float = 1e-7

    def to_dict(self) -> dict:
        return asdict(self)

    def check(self) -> None:
        for name in ("coverage", "edge_coverage"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise NdiError(f"selection target {name} must be a fraction in [0, 1], got {v}", "use e.g. 0.99")
        for name in ("start_cost_s", "mip_rel_gap", "shortfall_tol"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise NdiError(f"selection parameter {name} must be zero or positive, got {v}", "use the default")
        if self.pass_cost_s is not None and not (self.pass_cost_s >= 0 and math.isfinite(self.pass_cost_s)):
            raise NdiError(f"selection pass_cost_s must be zero or positive, got {self.pass_cost_s}", "use None")
        if int(self.node_limit) < 1:
            raise NdiError(f"selection node_limit must be at least 1, got {self.node_limit}", "use the default")


@dataclass
class SelectionProblem:
    """One segment's selection (P candidates, M moves, A atoms, K crossing pairs).

    move_counts (P,): moves per candidate (N − 1); move_length (M,) mm; atoms: what
    the moves inspect; crossings (K, 2) move columns never both chosen; link_mm (P,)
    the link estimate per candidate (0 without it); scan_mm_s, transit_mm_s: speeds;
    start_cost_s, pass_cost_s: s; targets: (area, edge) fractions.
    """

    move_counts: np.ndarray
    move_length: np.ndarray
    atoms: Atoms
    crossings: np.ndarray
    link_mm: np.ndarray
    scan_mm_s: float
    transit_mm_s: float
    start_cost_s: float
    pass_cost_s: float
    targets: tuple[float, float]

    @property
    def offsets(self) -> np.ndarray:
        """(P + 1,) first move column of each candidate (and M)."""
        return np.concatenate([[0], np.cumsum(self.move_counts)]).astype(np.int64)

    @property
    def pass_of(self) -> np.ndarray:
        """(M,) the candidate of each move column."""
        return np.repeat(np.arange(len(self.move_counts)), self.move_counts)

    @property
    def n_moves(self) -> int:
        return int(np.sum(self.move_counts))


def link_estimates(passes: list[Pass]) -> np.ndarray:
    """(P,) mm: half the distance from each end of a pass to the nearest end of another
    pass, summed over its two ends (module docstring); 0 for a lone pass."""
    P = len(passes)
    if P < 2:
        return np.zeros(P)
    ends = np.array([q for p in passes for q in (p.points[0], p.points[-1])], dtype=float)
    d = np.linalg.norm(ends[:, None, :] - ends[None, :, :], axis=2)
    owner = np.repeat(np.arange(P), 2)
    d[owner[:, None] == owner[None, :]] = np.inf
    return 0.5 * d.min(axis=1).reshape(P, 2).sum(axis=1)


def runs_and_gaps(x: np.ndarray, counts: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per candidate, for the inspecting moves ``x`` (M,) bool: runs (P,), skipped
    length between its first and last inspecting move (P,) mm, used (P,) bool."""
    x = np.asarray(x, dtype=bool)
    counts = np.asarray(counts, dtype=np.int64)
    P = len(counts)
    offs = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    owner = np.repeat(np.arange(P), counts)
    first = np.zeros(len(x), dtype=bool)
    first[offs[:-1][counts > 0]] = True
    prev = np.r_[False, x[:-1]] & ~first
    runs = np.bincount(owner[x & ~prev], minlength=P)
    csum = np.r_[0, np.cumsum(x)]
    base = csum[offs[:-1]]
    upto = csum[1:] - base[owner]                      # inspecting moves at or before j, in its pass
    total = csum[offs[1:]] - base
    gap = (upto > 0) & (upto - x < total[owner]) & ~x  # inspecting moves both before and after j
    skipped = np.bincount(owner[gap], weights=length[gap], minlength=P)
    return runs, skipped, total > 0


def pattern_time(problem: SelectionProblem, x: np.ndarray) -> dict[str, float]:
    """The time terms of a selection (module docstring), s, and their sum ``total_s``."""
    x = np.asarray(x, dtype=bool)
    runs, skipped, used = runs_and_gaps(x, problem.move_counts, problem.move_length)
    terms = {
        "scan_s": float(problem.move_length[x].sum()) / problem.scan_mm_s,
        "transit_s": float(skipped.sum()) / problem.transit_mm_s,
        "starts_s": problem.start_cost_s * float(runs.sum()),
        "passes_s": problem.pass_cost_s * float(used.sum()),
        "links_s": float(problem.link_mm[used].sum()) / problem.transit_mm_s,
    }
    terms["total_s"] = float(sum(terms.values()))
    return terms


def covered_fractions(problem: SelectionProblem, x: np.ndarray) -> tuple[float, float | None]:
    """(coverage, edge coverage) of the segment surface under the inspecting moves
    ``x`` (M,) bool: the judge's figures on the segment (edge: None without a band)."""
    at = problem.atoms
    hit = (at.moves @ np.asarray(x, dtype=np.int64)) > 0 if len(at) else np.zeros(0, dtype=bool)
    cov = float(at.area[hit].sum()) / at.total_area if at.total_area > 0 else 0.0
    edge = float(at.edge_area[hit].sum()) / at.total_edge_area if at.total_edge_area > 0 else None
    return cov, edge
