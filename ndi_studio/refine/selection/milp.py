"""The selection as a mixed-integer programme, solved by HiGHS (``scipy.optimize.milp``).

Columns, in this fixed order (M moves, P candidates, A atoms):

- ``x`` (M) binary: move j inspects;
- ``s`` (M) in [0, 1]: a run starts at move j, s_j ≥ x_j − x_{j−1} (s_j ≥ x_j at a
  candidate's first move);
- ``g`` (M) in [0, 1]: move j is skipped between two inspecting moves of its pass,
  g_j ≥ b_j + f_j − 1 − x_j, with ``b`` (M) ≥ every x before j (b_j ≥ b_{j−1},
  b_j ≥ x_{j−1}) and ``f`` (M) ≥ every x after j, both in [0, 1];
- ``u`` (P) binary: the candidate is used, u_p ≥ x_j of its moves;
- ``y`` (A) in [0, 1]: atom a counts as covered, y_a ≤ Σ x over its moves;
- with relaxed targets only: the shortfalls ``σ_area``, ``σ_edge`` ≥ 0 (fractions).

For binary x every continuous column sits at its integer value at the optimum (s, g,
b, f and y are pushed to their lower bounds by positive costs, or up to their
integer upper bounds by the targets), so only x and u are declared integer.

Rows: Σ area·y / total ≥ coverage target (− σ_area), the same for the edge band;
x_i + x_k ≤ 1 for crossing moves; x_{j−1} − x_j + x_{j+1} ≤ 1 (a single skipped move
cannot be: its two end points scan for the moves beside it, so it would inspect —
scan flags live on points, shared/coverage-model.md). Objective: the time terms of
:mod:`.problem`, s.

Deterministic: fixed column and row order; HiGHS's branch and bound is run to
``mip_rel_gap`` or ``node_limit`` (no time limit is set; scipy runs HiGHS's MIP
solver on one thread), so the same problem gives the same plan on every machine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import Bounds, LinearConstraint, milp

from .problem import SelectionProblem


@dataclass
class Layout:
    """Column offsets of the model (see the module docstring)."""

    M: int
    P: int
    A: int
    slack: bool

    @property
    def x(self) -> int:
        return 0

    @property
    def s(self) -> int:
        return self.M

    @property
    def g(self) -> int:
        return 2 * self.M

    @property
    def b(self) -> int:
        return 3 * self.M

    @property
    def f(self) -> int:
        return 4 * self.M

    @property
    def u(self) -> int:
        return 5 * self.M

    @property
    def y(self) -> int:
        return 5 * self.M + self.P

    @property
    def sigma(self) -> int:
        return 5 * self.M + self.P + self.A

    @property
    def n(self) -> int:
        return self.sigma + (2 if self.slack else 0)


class Rows:
    """Sparse rows lo ≤ Σ coef·col ≤ hi, collected in order."""

    def __init__(self) -> None:
        self.r, self.c, self.v, self.lo, self.hi = [], [], [], [], []
        self.n = 0

    def add(self, cols: list[np.ndarray], coefs: list, lo, hi) -> None:
        """K rows at once: row k has coef[i][k] on column cols[i][k] (or a scalar coef)."""
        k = len(cols[0])
        if k == 0:
            return
        rows = self.n + np.arange(k)
        for col, coef in zip(cols, coefs):
            self.r.append(rows)
            self.c.append(np.asarray(col, dtype=np.int64))
            self.v.append(np.broadcast_to(np.asarray(coef, dtype=float), (k,)))
        self.lo.append(np.broadcast_to(np.asarray(lo, dtype=float), (k,)))
        self.hi.append(np.broadcast_to(np.asarray(hi, dtype=float), (k,)))
        self.n += k

    def constraint(self, n_cols: int) -> LinearConstraint:
        cat = lambda parts, dt: np.concatenate(parts).astype(dt) if parts else np.zeros(0, dt)  # noqa: E731
        mat = sp.csr_matrix((cat(self.v, float), (cat(self.r, np.int64), cat(self.c, np.int64))),
                            shape=(self.n, n_cols))
        return LinearConstraint(mat, cat(self.lo, float), cat(self.hi, float))


def pass_rows(rows: Rows, lay: Layout, pb: SelectionProblem) -> None:
    """The rows tying moves to runs, gaps and used passes (module docstring)."""
    M = lay.M
    j = np.arange(M)
    owner = pb.pass_of
    offs = pb.offsets
    first = np.zeros(M, dtype=bool)
    first[offs[:-1][pb.move_counts > 0]] = True
    last = np.zeros(M, dtype=bool)
    last[offs[1:][pb.move_counts > 0] - 1] = True
    rows.add([lay.x + j, lay.u + owner], [1.0, -1.0], -np.inf, 0.0)                  # x ≤ u
    nf, nl = j[~first], j[~last]
    rows.add([lay.s + j[first], lay.x + j[first]], [1.0, -1.0], 0.0, np.inf)        # s ≥ x (first)
    rows.add([lay.s + nf, lay.x + nf, lay.x + nf - 1], [1.0, -1.0, 1.0], 0.0, np.inf)
    mid = j[~first & ~last]
    rows.add([lay.x + mid - 1, lay.x + mid, lay.x + mid + 1], [1.0, -1.0, 1.0], -np.inf, 1.0)
    rows.add([lay.b + nf, lay.b + nf - 1], [1.0, -1.0], 0.0, np.inf)                # b_j ≥ b_{j-1}
    rows.add([lay.b + nf, lay.x + nf - 1], [1.0, -1.0], 0.0, np.inf)                # b_j ≥ x_{j-1}
    rows.add([lay.f + nl, lay.f + nl + 1], [1.0, -1.0], 0.0, np.inf)                # f_j ≥ f_{j+1}
    rows.add([lay.f + nl, lay.x + nl + 1], [1.0, -1.0], 0.0, np.inf)                # f_j ≥ x_{j+1}
    rows.add([lay.g + j, lay.b + j, lay.f + j, lay.x + j], [1.0, -1.0, -1.0, 1.0], -1.0, np.inf)


def cover_rows(rows: Rows, lay: Layout, pb: SelectionProblem) -> None:
    """y_a ≤ Σ x over the atom's moves; the two target rows (with σ if relaxed);
    the crossing pairs."""
    at = pb.atoms
    mv = at.moves.tocsr()
    counts = np.diff(mv.indptr)
    a = np.arange(lay.A)
    # one row per atom: y_a − Σ x_j ≤ 0 (written as a block: the atom's column, then its moves)
    rows.r.append(np.concatenate([rows.n + a, rows.n + np.repeat(a, counts)]))
    rows.c.append(np.concatenate([lay.y + a, lay.x + mv.indices]).astype(np.int64))
    rows.v.append(np.concatenate([np.ones(lay.A), -np.ones(len(mv.indices))]))
    rows.lo.append(np.full(lay.A, -np.inf))
    rows.hi.append(np.zeros(lay.A))
    rows.n += lay.A
    t_area, t_edge = pb.targets
    for k, (w, total, target) in enumerate(((at.area, at.total_area, t_area),
                                            (at.edge_area, at.total_edge_area, t_edge))):
        if total <= 0 or target <= 0:
            continue
        cols, coefs = [lay.y + a], [w / total]
        if lay.slack:
            cols, coefs = [np.r_[lay.y + a, lay.sigma + k]], [np.r_[w / total, 1.0]]
        rows.r.append(np.full(len(cols[0]), rows.n))
        rows.c.append(cols[0].astype(np.int64))
        rows.v.append(coefs[0])
        rows.lo.append(np.array([target]))
        rows.hi.append(np.array([np.inf]))
        rows.n += 1
    cr = pb.crossings
    if len(cr):
        rows.add([lay.x + cr[:, 0], lay.x + cr[:, 1]], [1.0, 1.0], -np.inf, 1.0)


def time_costs(lay: Layout, pb: SelectionProblem) -> np.ndarray:
    """(n,) objective coefficients, s per unit of each column."""
    c = np.zeros(lay.n)
    c[lay.x:lay.x + lay.M] = pb.move_length / pb.scan_mm_s
    c[lay.s:lay.s + lay.M] = pb.start_cost_s
    c[lay.g:lay.g + lay.M] = pb.move_length / pb.transit_mm_s
    c[lay.u:lay.u + lay.P] = pb.pass_cost_s + pb.link_mm / pb.transit_mm_s
    return c


def model(pb: SelectionProblem, slack: bool) -> tuple[Layout, Rows, Bounds, np.ndarray]:
    """The columns, rows, bounds and integrality of the problem (module docstring)."""
    lay = Layout(pb.n_moves, len(pb.move_counts), len(pb.atoms), slack)
    rows = Rows()
    pass_rows(rows, lay, pb)
    cover_rows(rows, lay, pb)
    lo, hi = np.zeros(lay.n), np.ones(lay.n)
    offs = pb.offsets
    starts = offs[:-1][pb.move_counts > 0]
    hi[lay.b + starts] = 0.0                         # nothing before a pass's first move
    hi[lay.f + offs[1:][pb.move_counts > 0] - 1] = 0.0
    if slack:
        hi[lay.sigma:lay.sigma + 2] = np.inf
    integ = np.zeros(lay.n)
    integ[lay.x:lay.x + lay.M] = 1
    integ[lay.u:lay.u + lay.P] = 1
    return lay, rows, Bounds(lo, hi), integ


def solve(c: np.ndarray, cons: list[LinearConstraint], bounds: Bounds, integ: np.ndarray,
          rel_gap: float, node_limit: int, relax: bool = False):
    """``scipy.optimize.milp`` with HiGHS on deterministic limits only (no time limit)."""
    opts = {"disp": False, "mip_rel_gap": float(rel_gap), "node_limit": int(node_limit)}
    return milp(c=c, integrality=np.zeros_like(integ) if relax else integ, bounds=bounds,
                constraints=cons, options=opts)


def status_text(res) -> str:
    """The solver's own status words ("Optimal", "Solution limit reached", …)."""
    msg = str(res.message)
    if "HiGHS Status" in msg:
        return msg.split("HiGHS Status", 1)[1].split(":", 1)[-1].strip().rstrip(")").strip()
    return msg
