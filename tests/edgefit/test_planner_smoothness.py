"""Passes run smoothly: no pass doubles back, turns sharply, jumps or swings its pose.

The regression: passes ran past their ends and back (the edge and pass Bézier fits
were free to slide along themselves, overshoot their end points and retrace them),
and edge passes wrapped 90° round tight rounded corners — the post-processor then
(rightly) refused the program (axis 6 at ~500°/s). Checked on every sample part's
truth mesh and on synthetic segments that reproduce each cause, with the probe
defaults (w = 32, b = 10, d = b = 10 mm): within each pass every move advances along
the pass's overall direction and along ±v1, consecutive moves turn by < 20°,
consecutive points are at most d (+0.01 mm) apart, and the pose x axes of consecutive
points — the pass ends included — differ by < 20° and follow the travel.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ndi_studio.coverage import judge
from ndi_studio.edgefit import bezier as bz
from ndi_studio.surface.ordering import boustrophedon
from ndi_studio.edgefit.pass_sampling import PassCurve, _surface_samples
from ndi_studio.edgefit.passes import PassParams, turn_rates
from ndi_studio.edgefit.planner import EdgeFitParams, plan_segment
from ndi_studio.surface.poses import SurfaceQuery
from ndi_studio.geometry import quat_to_matrix
from ndi_studio.samples.parts import PART_NAMES
from ndi_studio.types import Pass, Plan, ProbeSpec
from tests.helpers.acceptance import planned, planned_heads, planned_pieces
from tests.helpers.planner_meshes import panel, rounded_rectangle

PROBE = ProbeSpec()
D = 10.0
MAX_TURN_DEG = 20.0


def _angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def pass_defects(p: Pass, v1: np.ndarray | None, d: float = D) -> list[str]:
    """What is wrong with one pass (run order), as readable messages; [] if nothing.
    ``v1`` None: a headland (it runs along an end edge, across v1)."""
    out = []
    P = p.points
    if len(P) < 2:
        return ["fewer than two points"]
    moves = np.diff(P, axis=0)
    step = np.linalg.norm(moves, axis=1)
    overall = P[-1] - P[0]
    overall = overall / np.linalg.norm(overall)
    if np.any(moves @ overall <= 0):
        out.append(f"moves {np.flatnonzero(moves @ overall <= 0).tolist()} run against the pass")
    way = np.sign(overall @ v1) if v1 is not None else 1.0
    if v1 is not None and (way == 0 or np.any(way * (moves @ v1) <= 0)):
        out.append("moves run backwards along v1")
    if step.max() > d + 0.01:
        out.append(f"a step of {step.max():.3f} mm > d = {d}")
    if len(moves) >= 2:
        turn = _angles_deg(moves[1:], moves[:-1])
        if turn.max() >= MAX_TURN_DEG:
            out.append(f"a turn of {turn.max():.1f}° between moves {int(turn.argmax())}, {int(turn.argmax()) + 1}")
    x = quat_to_matrix(p.quats)[:, :, 0]
    dx = _angles_deg(x[1:], x[:-1])
    if dx.max() >= MAX_TURN_DEG:
        out.append(f"pose x swings by {dx.max():.1f}° at point {int(dx.argmax())}")
    # the pass ends: pose x follows the first and the last move
    ends = _angles_deg(x[[0, -1]], moves[[0, -1]])
    if ends.max() >= MAX_TURN_DEG:
        out.append(f"pose x at a pass end is {ends.max():.1f}° off the travel")
    # and everywhere x points along the travel (never against it)
    if np.any(np.sum(x[:-1] * moves, axis=1) <= 0) or np.any(np.sum(x[1:] * moves, axis=1) <= 0):
        out.append("pose x points against the travel")
    return out


def _is_headland(p: Pass, heads: list[Pass]) -> bool:
    return any(len(h) == len(p) and (np.array_equal(h.points, p.points) or np.array_equal(h.points[::-1], p.points))
               for h in heads)


def segment_defects(seg, heads: list[Pass] = ()) -> list[str]:
    v1 = np.asarray(seg.diagnostics["axes"]["v1"], dtype=float)
    return [f"pass {k}: {m}" for k, p in enumerate(seg.passes)
            for m in pass_defects(p, None if _is_headland(p, heads) else v1)]


def piece_defects(pieces: list[list[Pass]], v1: np.ndarray) -> list[str]:
    """Per-pass pieces before ordering must all run along +v1, one after the other
    (a pass is split only at a hole, and its pieces do not overlap)."""
    out = []
    for i, pc in enumerate(pieces):
        for j, p in enumerate(pc):
            if np.any(np.diff(p.points, axis=0) @ v1 <= 0):
                out.append(f"pass {i} piece {j} runs backwards along v1")
        for j in range(1, len(pc)):
            if pc[j].points[0] @ v1 <= pc[j - 1].points[-1] @ v1:
                out.append(f"pass {i} pieces {j - 1} and {j} overlap")
    return out


@pytest.mark.parametrize("name", PART_NAMES)
def test_sample_part_passes_never_double_back_jump_or_swing(name):
    part, seg, res = planned(name)
    pieces = planned_pieces(name)
    v1 = np.asarray(seg.diagnostics["axes"]["v1"], dtype=float)
    heads = planned_heads(name)
    assert seg.passes
    assert segment_defects(seg, heads) == [], name
    assert piece_defects(pieces, v1) == [], name
    if seg.diagnostics["boundary"]["n_loops"] == 1:          # no hole: no pass is split
        assert seg.diagnostics["split_passes"] == [] and all(len(pc) == 1 for pc in pieces if pc)
    # the run order is the boustrophedon of those pieces, the first along +v1, with
    # each headland before or after it
    run = boustrophedon(pieces)
    body = [p for p in seg.passes if not _is_headland(p, heads)]
    assert len(run) == len(body) and len(seg.passes) == len(run) + len(heads)
    assert all(np.array_equal(a.points, b.points) for a, b in zip(run, body))
    assert (body[0].points[-1] - body[0].points[0]) @ v1 > 0


def test_square_ends_do_not_bend_and_rounded_corners_bend_the_edge_passes_in():
    """Known in advance: the plate's 25 mm corner radius is below w = 32 (the inward
    offset of its edge has radius 25 − 16 = 9 mm), so its two edge passes bend in at
    all four corners and the middle passes do not; the stiffener (4 mm corners, square
    ends) and the taper (sharp corners) get no bend."""
    plate = planned("plate")[1]
    assert plate.diagnostics["end_turns"] == 4
    body = [p for p in plate.passes if not _is_headland(p, planned_heads("plate"))]
    ys = [float(np.mean(p.points[:, 1])) for p in body]
    edge = {int(np.argmin(ys)), int(np.argmax(ys))}
    for k, p in enumerate(body):
        moves = np.diff(p.points, axis=0)
        heading = np.degrees(np.abs(np.arctan2(moves[:, 1], np.abs(moves[:, 0]))))
        if k in edge:
            # the bend reaches the 45° limit (edge_max_angle_deg) and no farther
            assert 30.0 < heading.max() <= 45.0 + 1.0
        else:
            assert heading.max() < 5.0
    for name in ("stiffener", "taper"):
        assert planned(name)[1].diagnostics["end_turns"] == 0, name


# --------------------------------------------------------------------- synthetic segments
@pytest.fixture(scope="module")
def bent_strip():
    """The stiffener's case: a long strip with 4 mm rounded corners, bent along its
    length (crest at z = 70, radius 1200 mm). Its edges hook round the corners at
    their ends, and an unconstrained edge fit overshoots the corners and runs back."""
    m = panel(rounded_rectangle(380, 60, 4, cx=350, per_corner=8), height=lambda x, y: 70 - (x - 350) ** 2 / 2400,
              h=1.5)
    return m, plan_segment(m, PROBE)


@pytest.fixture(scope="module")
def rounded_plate():
    """The plate's case: no clear corners (25 mm radii), so the outline is split at its
    v1 extremes and the edges include the rounded ends across the scan direction."""
    m = panel(rounded_rectangle(240, 160, 25, cx=350, per_corner=24), h=2.0)
    return m, plan_segment(m, PROBE)


def test_bent_strip_with_small_corner_radii_has_clean_passes_end_to_end(bent_strip):
    m, seg = bent_strip
    d = seg.diagnostics
    assert d["corners"]["source"] == "detected" and d["n_passes"] == 2
    assert len(seg.passes) == 2 and not d["split_passes"]      # one piece per pass, none doubled
    assert segment_defects(seg) == []
    # the edge fits run forward along v1 and stay between their corners (no overshoot)
    v1 = np.asarray(d["axes"]["v1"])
    for e in ("E1", "E2"):
        c = np.asarray(d["edges"][e]["control_points"])
        s = bz.evaluate(c, np.linspace(0, 1, 2001)) @ v1
        assert np.all(np.diff(s) > 0)
        assert s.min() >= s[0] - 1e-9 and s.max() <= s[-1] + 1e-9
    # each pass spans the strip: its ends within b/2 + 1 mm of the short edges
    for p in seg.passes:
        xs = np.sort(p.points[[0, -1], 0])
        assert xs[0] == pytest.approx(160 + 5, abs=1.5) and xs[1] == pytest.approx(540 - 5, abs=1.5)
    res = judge(m, Plan(PROBE, [seg]))
    assert res.coverage >= 0.99 and res.edge_coverage >= 0.99


def test_rounded_plate_passes_are_smooth_and_still_cover_the_corners(rounded_plate):
    m, seg = rounded_plate
    d = seg.diagnostics
    assert d["fallback"] and d["corners"]["source"] == "extremes"
    assert segment_defects(seg) == []
    assert d["end_turns"] == 4
    res = judge(m, Plan(PROBE, [seg]))
    assert res.coverage >= 0.97 and res.edge_coverage >= 0.92


def test_straight_pass_ends_when_bends_are_switched_off(rounded_plate):
    """bend_ends=False: straight continuations only — still smooth, and the
    corners' edge band is what the bends won."""
    m, seg = rounded_plate
    straight = plan_segment(m, PROBE, EdgeFitParams.from_dict(dict(bend_ends=False)))
    assert straight.diagnostics["end_turns"] == 0
    assert segment_defects(straight) == []
    a = judge(m, Plan(PROBE, [seg])).edge_coverage
    b = judge(m, Plan(PROBE, [straight])).edge_coverage
    assert a > b + 0.005


# --------------------------------------------------------------------- the building blocks
def test_forward_fit_of_a_hooked_straight_edge_never_runs_back():
    """A straight 376 mm edge whose ends hook round 4 mm corners (as between corner
    mid-points): with ``forward`` the fit advances along +x everywhere and stays
    within the corners, and it still fits the data to well under a millimetre."""
    th = np.radians(np.linspace(225.0, 270.0, 8))[:-1]       # half of a 4 mm corner round …
    hook0 = np.column_stack([-186 + 4 * np.cos(th), 4 + 4 * np.sin(th), 0 * th])
    line = np.column_stack([np.linspace(-186, 186, 373), np.zeros(373), np.zeros(373)])
    hook1 = hook0[::-1] * [-1, 1, 1]                          # … at both ends
    pts = np.vstack([hook0, line, hook1])
    pts[:, 2] = 70 - pts[:, 0] ** 2 / 2400                  # bent like the stiffener
    for order in (4, 5, 6):
        fit = bz.fit_bezier(pts, order, forward=np.array([1.0, 0.0, 0.0]))
        assert bz.runs_forward(fit.ctrl, [1, 0, 0])
        x = bz.evaluate(fit.ctrl, np.linspace(0, 1, 4001))[:, 0]
        assert np.all(np.diff(x) > 0)
        assert x.min() >= pts[0, 0] - 1e-9 and x.max() <= pts[-1, 0] + 1e-9
        assert fit.max_mm < 1.0
    # data that already run forward: the constraint changes nothing
    P5 = np.array([[0, 0, 0], [60, 20, 5], [120, -15, 10], [180, 30, 0], [240, -10, -5], [300, 0, 0]], float)
    smooth = bz.evaluate(P5, np.linspace(0, 1, 301))
    assert np.abs(bz.fit_bezier(smooth, 5, forward=np.array([1.0, 0, 0])).ctrl - P5).max() < 1e-6


def test_forward_free_end_fit_does_not_fold_where_its_data_are_weighted_out():
    u = np.linspace(0, 1, 60)
    data = np.column_stack([300 * u, 5 * np.sin(6 * u), np.zeros_like(u)])
    data[:8, 0] = data[8, 0] - 3.0 * np.arange(8, 0, -1) * 0.1     # a hook at the start …
    w = np.ones(60)
    w[:8] = 0.0                                                   # … that is left out
    c = bz.fit_fixed_parameters(data[None], u, 6, w, fix_ends=False, forward=np.array([1.0, 0, 0]),
                                min_forward=0.05)[0]
    x = bz.evaluate(c, np.linspace(0, 1, 2001))[:, 0]
    assert np.all(np.diff(x) > 0)
    steps = np.diff(c[:, 0])
    assert steps.min() >= 0.05 * (data[-1, 0] - data[8, 0]) / 6 * (1 - 1e-6)


def test_turn_rates_of_a_circle_and_a_line():
    axes2 = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    t = np.linspace(0, math.pi, 400)
    circle = np.column_stack([40 * np.cos(t), 40 * np.sin(t), np.zeros_like(t)])
    r = turn_rates(circle, axes2, 5.0)
    assert np.allclose(r[20:-20], 1 / 40, rtol=0.01)
    line = np.column_stack([np.linspace(0, 100, 50), np.zeros(50), np.zeros(50)])
    assert np.allclose(turn_rates(line, axes2, 5.0), 0.0, atol=1e-12)


def test_bent_continuation_is_an_arc_of_the_given_radius_up_to_the_angle_limit():
    axes = np.eye(3)
    ctrl = np.array([[0.0, 0, 0], [50, 0, 0], [100, 0, 0]])
    c = PassCurve(ctrl, 100.0, 100.0, axes, turn=(0.0, 1 / 32), max_angle_deg=45.0)
    s = np.linspace(0, 100, 401)
    pts, tan = c.continuation(1, s, 1 / 32)
    heading = np.degrees(np.arctan2(tan[:, 1], tan[:, 0]))
    bend = s <= 32 * math.pi / 4
    assert np.allclose(heading[bend], np.degrees(s[bend] / 32), atol=1e-9)     # 1/R per mm
    assert np.allclose(heading[~bend], 45.0)                                    # then straight
    centre = np.array([100.0, 32.0])
    assert np.allclose(np.linalg.norm(pts[bend, :2] - centre, axis=1), 32.0, atol=1e-9)
    # through PassCurve.at: the curve, then the arc, continuous in position and heading
    p_in, t_in = c.at(np.array([c.length - 1e-9, c.length + 1e-9]))
    assert np.allclose(p_in[0], p_in[1], atol=1e-6) and np.allclose(t_in[0], t_in[1], atol=1e-6)


def test_surface_samples_are_d_apart_on_a_steep_curved_surface():
    m = panel(np.array([[0, -40], [200, -40], [200, 40], [0, 40]], float),
              height=lambda x, y: 40 * np.sin(x / 30.0), h=1.0)
    sq = SurfaceQuery(np.asarray(m.vertices), np.asarray(m.triangles), np.array([0, 0, 1.0]))
    ctrl = np.array([[5.0, 0, 0], [100, 0, 0], [195, 0, 0]])     # a flat curve under a wavy surface
    c = PassCurve(ctrl, 0.0)
    hp, nrm = _surface_samples(c, 0.0, c.length, D, sq)
    step = np.linalg.norm(np.diff(hp, axis=0), axis=1)
    # d apart along the surface (chords a little shorter where it curves), not in plan
    assert np.all(step <= D + 0.01) and np.all(step[:-2] >= 0.98 * D)
    assert np.allclose(hp[:, 2], 40 * np.sin(hp[:, 0] / 30.0), atol=0.05)
    assert len(hp) > 190 / D * 1.3                                 # the surface is longer than its plan


def test_pass_params_defaults_match_the_planner():
    p = EdgeFitParams()
    pp = PassParams(spacing_mm=10.0)
    mine = p.pass_params(10.0)                       # the planner's own pass step
    assert mine.max_angle_deg == p.corners.edge_max_angle_deg == pp.max_angle_deg
    assert mine.min_forward == pp.min_forward and mine.min_turn_radius_mm is None and pp.min_turn_radius_mm is None
    assert mine.bend_ends and pp.bend_ends and mine.spacing_mm == 10.0


def test_edge_fit_params_are_nested_and_read_back_from_their_flat_keys():
    import dataclasses

    p = EdgeFitParams()
    assert all(len(dataclasses.fields(x)) <= 16 for x in (p, p.fit, p.corners, p.passes, p.headlands))
    d = p.to_dict()
    assert EdgeFitParams.from_dict(d) == p                           # plan.json's keys give the same planner
    q = EdgeFitParams.from_dict({"headlands": False, "bend_ends": False, "corner_overrides": [[1.0, 2.0, 3.0]]})
    assert not q.headlands.enabled and not q.passes.bend_ends and q.corners.overrides == ((1.0, 2.0, 3.0),)
    assert q.passes.pass_overlap_mm == p.passes.pass_overlap_mm        # the rest keeps the planner's defaults
    with pytest.raises(TypeError, match="no_such_key"):
        EdgeFitParams.from_dict({"no_such_key": 1})
