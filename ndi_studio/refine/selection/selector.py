"""The selector: the cheapest subset of candidate moves that meets the coverage
targets on a segment, with a certificate of how far it can be from the best.

:func:`select_moves` solves a :class:`~ndi_studio.refine.selection.problem.SelectionProblem`
(the model of :mod:`.milp`); :func:`select_passes` builds the problem from candidate
passes and their :class:`~ndi_studio.refine.pass_atlas.PassAtlas` on the segment's
:class:`~ndi_studio.coverage.SurfaceModel` (the judge's inspected triangles, areas and
edge band) and returns the passes with the chosen scan flags.

1. The targets: the time is minimised subject to the coverage targets (mode
   ``"targets"``). When no selection meets them (the relaxation is infeasible, or the
   solver finds no plan within its limits), the sum of the two shortfalls (fractions
   of the area and of the edge band) is minimised first, then the time at that
   coverage (mode ``"max_coverage"``).
2. The certificate (``report.json: selection``, exactly these keys): ``objective_s``
   the chosen plan's time (:func:`~ndi_studio.refine.selection.problem.pattern_time`);
   ``bound_s`` the best proven lower bound, the larger of the solver's dual bound and
   the LP relaxation's optimum (never above the objective); ``gap`` (objective −
   bound) / objective; ``atoms``, ``columns`` (the model's size); ``solve_s`` the wall
   time of the solves (reported, never deciding); ``status`` the solver's own words.
   When a limit stops the solver, its best plan is used and the gap says so.

Units: s, mm, mm²; frames: the robot base frame (points), the segment's scan frame
(crossings).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import LinearConstraint

from ...config import SpeedConfig
from ...coverage import SurfaceModel
from ...errors import NdiError
from ...types import Pass, ProbeSpec
from ..pass_atlas import PassAtlas
from .atoms import group_atoms
from .crossings import crossing_moves
from .milp import model, solve, status_text, time_costs
from .problem import SelectionParams, SelectionProblem, covered_fractions, link_estimates, pattern_time

#: the certificate's keys, in order
CERTIFICATE_KEYS = ("objective_s", "bound_s", "gap", "atoms", "columns", "solve_s", "status")


@dataclass
class Selection:
    """What the selector chose (P candidates, M moves).

    x (M,) bool: inspecting moves; used: candidate indices used, ascending; scans: (N,)
    bool scan flags of every candidate (all False for an unused one); passes: the used
    candidates with those flags, in candidate order (the route orders them);
    certificate: the dict of :data:`CERTIFICATE_KEYS`; mode: ``"targets"`` or
    ``"max_coverage"``; coverage, edge_coverage: on the segment surface; terms: the
    time terms, s.
    """

    x: np.ndarray
    used: list[int]
    scans: list[np.ndarray]
    passes: list[Pass]
    certificate: dict
    mode: str
    coverage: float
    edge_coverage: float | None
    terms: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready: the certificate, then mode, used, coverage and the terms (rounded)."""
        r6 = lambda v: None if v is None else round(float(v), 6)  # noqa: E731
        return {**self.certificate, "mode": self.mode, "used": [int(i) for i in self.used],
                "coverage": r6(self.coverage), "edge_coverage": r6(self.edge_coverage),
                "terms": {k: r6(v) for k, v in self.terms.items()}}


def certificate(objective: float, dual, lp, atoms: int, columns: int, solve_s: float, status: str) -> dict:
    """The certificate dict (module docstring); ``dual`` and ``lp`` may be None (not
    proven), the bound is then 0 (times are never negative)."""
    bounds = [v for v in (dual, lp) if v is not None and np.isfinite(v)]
    bound = min(max(bounds + [0.0]), objective)
    gap = (objective - bound) / objective if objective > 0 else 0.0
    return {"objective_s": round(objective, 6), "bound_s": round(bound, 6), "gap": round(gap, 6),
            "atoms": int(atoms), "columns": int(columns), "solve_s": round(solve_s, 3), "status": status}


def relaxed_solve(pb: SelectionProblem, params: SelectionParams):
    """Mode ``max_coverage``: the least shortfall, then the least time at it; returns
    (layout, LP result, MILP result)."""
    lay, rows, bounds, integ = model(pb, slack=True)
    cons = [rows.constraint(lay.n)]
    short = np.zeros(lay.n)
    short[lay.sigma:lay.sigma + 2] = 1.0
    first = solve(short, cons, bounds, integ, params.mip_rel_gap, params.node_limit)
    if first.x is None:
        raise NdiError(f"the selection found no plan at all ({status_text(first)})",
                       "raise the selection's node_limit")
    cap = short[None, :]
    cons.append(LinearConstraint(cap, -np.inf, float(short @ first.x) + params.shortfall_tol))
    c = time_costs(lay, pb)
    lp = solve(c, cons, bounds, integ, params.mip_rel_gap, params.node_limit, relax=True)
    res = solve(c, cons, bounds, integ, params.mip_rel_gap, params.node_limit)
    return lay, lp, (res if res.x is not None else first)


def select_moves(pb: SelectionProblem, params: SelectionParams | None = None) -> tuple[np.ndarray, dict, str]:
    """(x (M,) bool, certificate, mode) of the problem (module docstring)."""
    params = params or SelectionParams()
    params.check()
    t0 = time.perf_counter()
    lay, rows, bounds, integ = model(pb, slack=False)
    cons = [rows.constraint(lay.n)]
    c = time_costs(lay, pb)
    lp = solve(c, cons, bounds, integ, params.mip_rel_gap, params.node_limit, relax=True)
    res, mode = None, "targets"
    if lp.status == 0:
        res = solve(c, cons, bounds, integ, params.mip_rel_gap, params.node_limit)
    if res is None or res.x is None:
        lay, lp, res = relaxed_solve(pb, params)
        mode = "max_coverage"
    x = np.round(res.x[:lay.M]) > 0.5
    objective = pattern_time(pb, x)["total_s"]
    dual = getattr(res, "mip_dual_bound", None)
    cert = certificate(objective, dual, lp.fun if lp.status == 0 else None, lay.A, lay.n,
                       time.perf_counter() - t0, status_text(res))
    return x, cert, mode


def scan_flags(x: np.ndarray, counts: np.ndarray) -> list[np.ndarray]:
    """Per candidate, the (N,) point scan flags that make exactly the moves ``x``
    inspect: a point scans when a move beside it inspects."""
    offs = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    out = []
    for p in range(len(counts)):
        m = x[offs[p]:offs[p + 1]]
        out.append(np.r_[m, False] | np.r_[False, m])
    return out


def selection_problem(surface: SurfaceModel, candidates: list[Pass], atlases: list[PassAtlas], probe: ProbeSpec,
                      speeds: SpeedConfig, params: SelectionParams, axes=None,
                      crossings: np.ndarray | None = None) -> SelectionProblem:
    """The problem of a segment's candidates (each of at least two points) and their
    atlases on the segment surface; ``axes``: its scan frame (None: the PCA frame of
    the surface, as the pattern measure's :func:`~ndi_studio.coverage.pattern.segment_frame`);
    ``crossings``: the crossing move pairs, when given (several segments selected
    together: :func:`~ndi_studio.refine.selection.crossings.grouped_crossing_moves`)."""
    from ...surface.directions import scan_axes

    if len(candidates) != len(atlases):
        raise ValueError(f"{len(candidates)} candidates but {len(atlases)} atlases")
    if any(len(p) < 2 for p in candidates):
        raise ValueError("every candidate needs at least two points (one move)")
    move_tris = [np.asarray(m, dtype=np.int64) for a in atlases for m in a.move_tris]
    band = surface.edge_band(float(probe.scan_width) / 2)
    atoms = group_atoms(move_tris, surface.areas, band)
    if crossings is None:
        ax = axes if axes is not None else scan_axes(surface.vertices, surface.triangles)
        crossings = crossing_moves(candidates, ax)
    link = link_estimates(candidates) if params.link_estimate else np.zeros(len(candidates))
    return SelectionProblem(
        move_counts=np.array([len(p) - 1 for p in candidates], dtype=np.int64),
        move_length=np.concatenate([a.move_length for a in atlases]).astype(float),
        atoms=atoms, crossings=np.asarray(crossings, dtype=np.int64).reshape(-1, 2), link_mm=link,
        scan_mm_s=float(speeds.scan), transit_mm_s=float(speeds.transit),
        start_cost_s=float(params.start_cost_s),
        pass_cost_s=float(speeds.pass_start_s if params.pass_cost_s is None else params.pass_cost_s),
        targets=(float(params.coverage), float(params.edge_coverage)))


def select_passes(surface: SurfaceModel, candidates: list[Pass], atlases: list[PassAtlas], probe: ProbeSpec,
                  speeds: SpeedConfig, params: SelectionParams | None = None, axes=None,
                  crossings: np.ndarray | None = None) -> Selection:
    """The selection of a segment's candidates (module docstring; ``axes``,
    ``crossings``: as :func:`selection_problem`)."""
    params = params or SelectionParams()
    pb = selection_problem(surface, candidates, atlases, probe, speeds, params, axes, crossings)
    return selection_of(pb, candidates, params)


def selection_of(pb: SelectionProblem, candidates: list[Pass], params: SelectionParams | None = None) -> Selection:
    """Solve ``pb`` and dress the result as a :class:`Selection` of ``candidates``."""
    x, cert, mode = select_moves(pb, params)
    scans = scan_flags(x, pb.move_counts)
    used = [p for p, s in enumerate(scans) if s.any()]
    passes = [candidates[p].like(candidates[p].points.copy(), candidates[p].quats.copy(), scans[p]) for p in used]
    cov, edge = covered_fractions(pb, x)
    return Selection(x=x, used=used, scans=scans, passes=passes, certificate=cert, mode=mode,
                     coverage=cov, edge_coverage=edge, terms=pattern_time(pb, x))
