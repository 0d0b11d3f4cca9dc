"""The selector of issue 39 (ndi_studio/refine/selection): on small instances its
objective equals brute force over every scan pattern; its proven bound is never above
its objective; crossing moves are never both chosen; the result is the same twice; a
strip of width 2w − 2 among three candidate passes gets the two outer ones, and the
judge measures what the selector says."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from ndi_studio.config import SpeedConfig
from ndi_studio.coverage import SurfaceModel, judge
from ndi_studio.coverage.pattern import count_crossings, crossings
from ndi_studio.refine.pass_atlas import PassAtlas
from ndi_studio.refine.selection import CERTIFICATE_KEYS, SelectionParams, SelectionProblem, select_moves, select_passes
from ndi_studio.refine.selection.atoms import group_atoms
from ndi_studio.coverage.pattern import crossing_pairs
from ndi_studio.refine.selection.crossings import grouped_crossing_moves, moves_2d
from ndi_studio.refine.selection.problem import pattern_time
from ndi_studio.refine.selection.selector import selection_problem
from ndi_studio.surface.directions import scan_axes
from ndi_studio.types import Pass, Plan, ProbeSpec, SegmentPlan

EXACT = SelectionParams(mip_rel_gap=0.0, node_limit=100000)


# --- brute force, written independently of the model -------------------------------

def patterns(counts) -> np.ndarray:
    """(S, M) bool: the inspecting moves of every scan pattern of the points."""
    n_pts = [int(c) + 1 for c in counts]
    flags = np.array(list(itertools.product([False, True], repeat=sum(n_pts))), dtype=bool)
    xs, o = [], 0
    for n in n_pts:
        f = flags[:, o:o + n]
        xs.append(f[:, :-1] & f[:, 1:])
        o += n
    return np.unique(np.hstack(xs), axis=0)


def times(X: np.ndarray, counts, length, speeds, start_s, pass_s, link_mm) -> np.ndarray:
    """(S,) s: scan, skipped moves inside each pass, runs, passes, links."""
    t = (X * length).sum(axis=1) / speeds[0]
    o = 0
    for p, c in enumerate(counts):
        x = X[:, o:o + c]
        before = np.maximum.accumulate(np.hstack([np.zeros((len(x), 1), bool), x[:, :-1]]), axis=1)
        after = np.maximum.accumulate(np.hstack([x[:, 1:], np.zeros((len(x), 1), bool)])[:, ::-1], axis=1)[:, ::-1]
        gap = before & after & ~x
        runs = x[:, 0].astype(int) + (x[:, 1:] & ~x[:, :-1]).sum(axis=1)
        used = x.any(axis=1)
        t = t + (gap * length[o:o + c]).sum(axis=1) / speeds[1] + start_s * runs
        t = t + used * (pass_s + link_mm[p] / speeds[1])
        o += c
    return t


def brute_force(X, cover, edge, t_area, t_edge, cost, cross) -> float:
    """The least time meeting the targets; else the least time at the least total shortfall."""
    ok = np.ones(len(X), dtype=bool)
    for i, k in cross:
        ok &= ~(X[:, i] & X[:, k])
    short = np.maximum(0, t_area - cover) + np.maximum(0, t_edge - edge)
    best = short[ok].min()
    pick = ok & (short <= best + 1e-9)
    return float(cost[pick].min())


def untied(values: np.ndarray, t: float, gapmin: float = 1e-5) -> float:
    """A target at least ``gapmin`` from every achievable value (no test on a tie)."""
    while np.abs(values - t).min() < gapmin:
        t += 2 * gapmin
    return t


def random_instance(seed: int, P=3, n=5, T=40, density=0.25, n_cross=3, reach=0.85, brute=True):
    """A random selection problem (P candidates of 2..n points, T triangles) and, with
    ``brute``, every scan pattern's moves, coverage, edge coverage and time."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(2, n, size=P)
    M = int(counts.sum())
    inc = rng.random((T, M)) < density
    areas = rng.random(T) + 0.2
    band = rng.random(T) < 0.35
    length = rng.random(M) * 25 + 3
    link = rng.random(P) * 60
    cross = rng.choice(M, size=(n_cross, 2), replace=True)
    cross = np.unique(np.sort(cross[cross[:, 0] != cross[:, 1]], axis=1), axis=0).reshape(-1, 2)
    at = group_atoms([np.flatnonzero(inc[:, j]) for j in range(M)], areas, band)
    pb = SelectionProblem(counts, length, at, cross, link, 50.0, 250.0, 0.2, 2.0, (reach, reach))
    if not brute:      # targets: a share of what every move together inspects
        pb.targets = (reach * (1 - at.idle_area / at.total_area), reach * (1 - at.idle_edge_area / at.total_edge_area))
        return pb, None, None, None, None
    X = patterns(counts)
    cov_t = (X.astype(int) @ inc.T) > 0
    cover = cov_t @ areas / areas.sum()
    edge = cov_t @ (areas * band) / (areas * band).sum()
    pb.targets = (untied(cover, reach * cover.max()), untied(edge, reach * edge.max()))
    cost = times(X, counts, length, (50.0, 250.0), 0.2, 2.0, link)
    return pb, X, cover, edge, cost


@pytest.mark.parametrize("seed", range(8))
def test_the_objective_equals_brute_force_over_every_scan_pattern(seed):
    pb, X, cover, edge, cost = random_instance(seed)
    x, cert, mode = select_moves(pb, EXACT)
    assert mode == "targets"
    want = brute_force(X, cover, edge, *pb.targets, cost, pb.crossings)
    assert cert["objective_s"] == pytest.approx(want, rel=1e-6, abs=1e-6)
    # the library's time of the chosen pattern is the test's own
    got = times(x[None, :], pb.move_counts, pb.move_length, (50.0, 250.0), 0.2, 2.0, pb.link_mm)[0]
    assert pattern_time(pb, x)["total_s"] == pytest.approx(got, rel=1e-9)
    assert cert["bound_s"] <= cert["objective_s"] and cert["gap"] >= 0
    assert list(cert) == list(CERTIFICATE_KEYS)


@pytest.mark.parametrize("seed", range(3))
def test_unreachable_targets_give_the_best_coverage_at_the_least_time(seed):
    pb, X, cover, edge, cost = random_instance(100 + seed, n_cross=8)
    pb.targets = (1.0, 1.0)     # beyond reach: idle triangles, and crossings forbid some pairs
    x, cert, mode = select_moves(pb, EXACT)
    assert mode == "max_coverage"
    assert cert["objective_s"] == pytest.approx(brute_force(X, cover, edge, 1.0, 1.0, cost, pb.crossings), rel=1e-6)


def test_crossing_moves_are_never_both_chosen():
    pb, X, cover, edge, cost = random_instance(7, n_cross=0, reach=0.99)
    free, _, _ = select_moves(pb, EXACT)
    on = np.flatnonzero(free)
    assert len(on) >= 2
    pb.crossings = np.array([[on[0], on[-1]]])       # forbid a pair the free optimum uses
    x, cert, _ = select_moves(pb, EXACT)
    assert not (x[on[0]] and x[on[-1]])
    assert cert["objective_s"] == pytest.approx(brute_force(X, cover, edge, *pb.targets, cost, pb.crossings), rel=1e-6)


def test_a_stopped_solve_keeps_its_bound_below_its_objective():
    pb, *_ = random_instance(0, P=6, n=10, T=300, density=0.1, n_cross=6, reach=0.95, brute=False)
    x, stopped, mode = select_moves(pb, SelectionParams(mip_rel_gap=0.0, node_limit=5))
    assert mode == "targets" and stopped["status"] != "Optimal"
    assert 0 < stopped["bound_s"] < stopped["objective_s"]
    assert stopped["gap"] == pytest.approx((stopped["objective_s"] - stopped["bound_s"]) / stopped["objective_s"],
                                           abs=2e-6)
    _, done, _ = select_moves(pb, EXACT)
    assert done["status"] == "Optimal" and done["gap"] == 0
    assert stopped["bound_s"] <= done["objective_s"] <= stopped["objective_s"]
    assert done["columns"] > done["atoms"] > 0


def test_the_selection_is_the_same_twice():
    pb, *_ = random_instance(1, P=6, n=10, T=300, density=0.1, n_cross=6, reach=0.95, brute=False)
    runs = []
    for _ in range(2):
        x, cert, mode = select_moves(pb)
        runs.append(json.dumps({**{k: v for k, v in cert.items() if k != "solve_s"}, "mode": mode,
                                "x": x.astype(int).tolist()}))
    assert runs[0] == runs[1]


def test_atoms_group_exactly_the_triangles_with_equal_move_sets():
    rng = np.random.default_rng(11)
    T, M = 300, 25
    inc = rng.random((T, M)) < 0.15
    inc[:40] = inc[0]                                   # many equal rows
    areas, band = rng.random(T), rng.random(T) < 0.5
    at = group_atoms([np.flatnonzero(inc[:, j]) for j in range(M)], areas, band)
    keys = [tuple(np.flatnonzero(r)) for r in inc]
    for i in range(T):
        if not keys[i]:
            assert at.label[i] == -1
            continue
        assert tuple(at.moves[at.label[i]].indices) == keys[i]
    same = np.array([[keys[i] == keys[k] for k in range(T)] for i in range(T)])
    assert ((at.label[:, None] == at.label[None, :]) == same).all()
    assert at.area.sum() + at.idle_area == pytest.approx(areas.sum())
    assert at.edge_area.sum() + at.idle_edge_area == pytest.approx((areas * band).sum())


def _crosses(p, q, r, t) -> bool:
    """One pair by the textbook orientation test (strictly on both sides, both ways)."""
    def o(u, v, w):
        return (v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0])
    return o(p, q, r) * o(p, q, t) < 0 and o(r, t, p) * o(r, t, q) < 0


def test_crossing_pairs_are_every_proper_crossing_pair():
    rng = np.random.default_rng(4)
    a, b = rng.random((60, 2)) * 100, rng.random((60, 2)) * 100
    own = np.repeat(np.arange(6), 10)
    idx = np.tile(np.arange(10), 6)
    b[:-1][own[:-1] == own[1:]] = a[1:][own[:-1] == own[1:]]        # polylines: each move starts where the last ended
    pairs = crossing_pairs(a, b, own, idx)
    brute = [[i, j] for i in range(60) for j in range(i + 1, 60)
             if not (own[i] == own[j] and abs(idx[i] - idx[j]) <= 1) and _crosses(a[i], b[i], a[j], b[j])]
    assert pairs.tolist() == brute and len(brute) == count_crossings(a, b, own, idx) > 0
    x = [np.array([[0, 0, 0], [10, 10, 0]]), np.array([[0, 10, 0], [10, 0, 0]]), np.array([[10, 10, 0], [20, 10, 0]])]
    passes = [Pass(p, np.tile([1.0, 0, 0, 0], (len(p), 1)), np.ones(len(p), bool)) for p in x]
    ax = scan_axes(np.array([[0, 0, 0], [20, 0, 0], [0, 10, 0], [20, 10, 0.0]]))
    assert crossing_pairs(*moves_2d(passes, ax)).tolist() == [[0, 1]]   # the X crosses; touching ends do not
    # selected together with a second segment's copy of the X: pairs within each segment only
    both = passes + [p.copy() for p in passes[:2]]
    pairs = grouped_crossing_moves(both, [0, 0, 0, 1, 1], {0: ax, 1: ax})
    assert pairs.tolist() == [[0, 1], [3, 4]]


# --- a real instance: a flat strip 2w − 2 mm wide -----------------------------------

def strip(width: float, length: float, step: float = 2.0) -> SurfaceModel:
    xs, ys = np.arange(0, length + 1e-9, step), np.linspace(0, width, int(round(width / step)) + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    v = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    nx, ny = len(xs), len(ys)
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    a = (i * ny + j).ravel()
    t = np.vstack([np.column_stack([a, a + ny, a + ny + 1]), np.column_stack([a, a + ny + 1, a + 1])])
    return SurfaceModel(v, t)


def along(y: float, x0: float, x1: float, n: int) -> Pass:
    pts = np.column_stack([np.linspace(x0, x1, n), np.full(n, y), np.zeros(n)])
    return Pass(pts, np.tile([1.0, 0, 0, 0], (n, 1)), np.ones(n, dtype=bool))


@pytest.fixture(scope="module")
def strip_case():
    probe = ProbeSpec()
    w = probe.scan_width
    surf = strip(2 * w - 2, 100.0)
    # footprints hang 0.5 mm over the long edges and stop 0.5 mm short of the ends (a
    # ray cast exactly on an edge may miss)
    cands = [along(y, 5.5, 94.5, 10) for y in (w / 2 - 0.5, w - 1, 1.5 * w - 1.5)]
    atlases = [PassAtlas(surf, p, probe) for p in cands]
    return surf, cands, atlases, probe


def test_a_strip_of_width_2w_minus_2_gets_the_two_outer_passes_and_the_judge_agrees(strip_case):
    surf, cands, atlases, probe = strip_case
    sel = select_passes(surf, cands, atlases, probe, SpeedConfig(), EXACT)
    assert sel.used == [0, 2] and sel.mode == "targets"
    plan = Plan(probe, [SegmentPlan(0, sel.passes)])
    res = judge(surf, plan)
    assert res.coverage == pytest.approx(sel.coverage, abs=1e-12) and res.coverage >= 0.99
    assert res.edge_coverage == pytest.approx(sel.edge_coverage, abs=1e-12) and res.edge_coverage >= 0.98
    assert crossings(plan.segments[0], scan_axes(surf.vertices)) == 0
    assert sel.certificate["bound_s"] <= sel.certificate["objective_s"]


def test_real_atlases_brute_force_with_a_crossing_diagonal(strip_case):
    surf, cands, atlases, probe = strip_case
    short = [along(y, 5.0, 95.0, 4) for y in (15.0, 31.0, 47.0)]
    diag = Pass(np.array([[20.0, 5, 0], [50, 31, 0], [80, 57, 0]]),
                np.tile([np.cos(np.radians(20.5)), 0, 0, np.sin(np.radians(20.5))], (3, 1)), np.ones(3, bool))
    cands = short + [diag]
    atl = [PassAtlas(surf, p, probe) for p in cands]
    params = SelectionParams(coverage=0.9, edge_coverage=0.85, mip_rel_gap=0.0, node_limit=100000)
    pb = selection_problem(surf, cands, atl, probe, SpeedConfig(), params)
    assert len(pb.crossings) > 0
    X = patterns(pb.move_counts)
    hit = (X.astype(int) @ pb.atoms.moves.T.toarray()) > 0
    cover = hit @ pb.atoms.area / pb.atoms.total_area
    edge = hit @ pb.atoms.edge_area / pb.atoms.total_edge_area
    pb.targets = (untied(cover, 0.9), untied(edge, 0.85))
    cost = times(X, pb.move_counts, pb.move_length, (50.0, 250.0), pb.start_cost_s, pb.pass_cost_s, pb.link_mm)
    x, cert, mode = select_moves(pb, params)
    assert cert["objective_s"] == pytest.approx(brute_force(X, cover, edge, *pb.targets, cost, pb.crossings), rel=1e-6)
    assert not any(x[i] and x[k] for i, k in pb.crossings)
