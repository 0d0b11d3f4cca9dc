"""The coverage guarantee: a hand-made gap gets a supplementary pass that closes it,
what cannot be covered is listed with a reason, and each step's switch changes the
figures the way the benchmark table says."""

from __future__ import annotations

import numpy as np
import pytest

from ndi_studio.baselines.raster import plan_raster
from ndi_studio.coverage import SurfaceModel, judge
from ndi_studio.surface.poses import SurfaceQuery
from ndi_studio.planio import dumps_plan, plan_from_dict, plan_to_dict
from ndi_studio.refine.chain import RefineParams, refine_plan
from ndi_studio.refine.fill import join_passes
from ndi_studio.refine.pass_atlas import PassAtlas
from ndi_studio.types import Plan, ProbeSpec, SegmentPlan
from tests.helpers.refine_kit import grid_mesh, line_pass, trapezoid

PROBE = ProbeSpec()
OFF = dict(refine=False, redundancy=False, fill=False)


@pytest.fixture(scope="module")
def gap():
    """160 × 120 plate, passes at y = −44, 12, 44: a 24 mm red strip (y −28 … −4)."""
    mesh = grid_mesh(0.0, 160.0, -60.0, 60.0, h=1.0)
    plan = Plan(PROBE, [SegmentPlan(0, [line_pass(6.0, 154.0, y) for y in (-44.0, 12.0, 44.0)])])
    full, rep = refine_plan(plan, [mesh], PROBE, RefineParams())
    return mesh, plan, full, rep


def test_a_hand_made_gap_gets_a_pass_that_closes_it(gap):
    mesh, plan, full, rep = gap
    before, after = judge(mesh, plan), judge(mesh, full)
    assert before.coverage < 0.85
    assert after.coverage >= 0.99 and after.edge_coverage >= 0.98
    strip = (after.tri_centroid[:, 1] > -27) & (after.tri_centroid[:, 1] < -5) & \
        (after.tri_centroid[:, 0] > 10) & (after.tri_centroid[:, 0] < 150)
    assert after.tri_inspected[strip].all()
    seg = full.segments[0]
    assert len(seg.passes) > len(plan.segments[0].passes)            # supplementary passes follow
    assert [len(p) for p in seg.passes[:3]] == [len(p) for p in plan.passes()]
    assert rep.segments[0]["fill"]["supplementary_passes"] == len(seg.passes) - 3
    assert [p.kind for p in seg.passes] == ["planned"] * 3 + ["supplementary"] * (len(seg.passes) - 3)
    # the strip lies along the passes: what inspects it runs along them (x), not across
    moves = [(p.points[i], p.points[i + 1]) for p in seg.passes[3:] for i in range(len(p) - 1)
             if p.scan[i] and p.scan[i + 1]]
    inside = [(a, b) for a, b in moves if 20 < 0.5 * (a[0] + b[0]) < 140 and -28 < 0.5 * (a[1] + b[1]) < -4]
    assert inside and all(abs(b[0] - a[0]) > 5.0 * abs(b[1] - a[1]) for a, b in inside)
    assert rep.segments[0]["coverage"] >= 0.99
    # plan.json contract: unit quaternions, the uncovered list under the segment
    doc = plan_to_dict(full)
    back = plan_from_dict(doc)
    assert "uncovered" in doc["segments"][0] and "refinement" in doc
    assert all(np.allclose(np.linalg.norm(p.quats, axis=1), 1.0) for p in back.passes())


def test_a_fill_pass_runs_along_the_nearest_pass_or_the_nearest_edge():
    """FillContext.directions: by a pass, its travel; by an edge across the passes,
    that edge as well; never a third direction."""
    from ndi_studio.refine.patches import FillContext

    mesh = grid_mesh(0.0, 160.0, -60.0, 60.0, h=2.0)
    model = SurfaceModel.from_mesh(mesh)
    q = SurfaceQuery(np.asarray(mesh.vertices), np.asarray(mesh.triangles), [0.0, 0.0, 1.0])
    ctx = FillContext(model, q, PROBE, pattern=[line_pass(6.0, 154.0, y) for y in (-44.0, 12.0, 44.0)])
    up = np.array([0.0, 0.0, 1.0])
    mid = ctx.directions(np.array([80.0, -20.0, 0.0]), up)       # nearest edge along x, as the passes
    assert [f for f, _ in mid] == ["pass"] and abs(mid[0][1][0]) > 0.999
    end = ctx.directions(np.array([3.0, -20.0, 0.0]), up)        # nearest edge the short side x = 0
    assert [f for f, _ in end] == ["pass", "edge"] and abs(end[1][1][1]) > 0.999
    assert FillContext(model, q, PROBE).directions(np.array([80.0, -20.0, 0.0]), up)[0][0] == "edge"


def test_switching_the_fill_off_leaves_the_gap_listed(gap):
    mesh, plan, full, _ = gap
    nofill, rep = refine_plan(plan, [mesh], PROBE, RefineParams(fill=False))
    assert judge(mesh, nofill).coverage < judge(mesh, full).coverage - 0.1
    unc = rep.segments[0]["uncovered"]
    big = max(unc, key=lambda u: u["area_mm2"])
    assert all(u["reason"] == "not_filled" for u in unc)
    assert big["area_mm2"] > 0.9 * 24 * 140 and -28 < big["centroid"][1] < -4    # the strip between the passes


def test_same_input_gives_byte_identical_plans(gap):
    mesh, plan, full, _ = gap
    again, _ = refine_plan(plan, [mesh], PROBE, RefineParams())
    assert dumps_plan(again) == dumps_plan(full)


def test_what_cannot_be_covered_is_listed_with_area_location_and_reason():
    # an 8 mm tongue: narrower than the probe's breadth and width, no footprint holds on it
    def keep(x, y):
        return ((x <= 120) & (np.abs(y) <= 40)) | ((x > 120) & (x <= 170) & (np.abs(y) <= 4))
    mesh = grid_mesh(0.0, 170.0, -40.0, 40.0, h=1.25, keep=keep)
    plan = plan_raster([mesh], PROBE)
    new, rep = refine_plan(plan, [mesh], PROBE, RefineParams(refine=False, redundancy=False, fill=True))
    res = judge(mesh, new)
    c = res.tri_centroid
    plate = c[:, 0] < 118
    assert res.tri_area[plate & res.tri_inspected].sum() / res.tri_area[plate].sum() >= 0.98
    unc = rep.segments[0]["uncovered"]
    tongue = [u for u in unc if u["centroid"][0] > 130]
    assert tongue and tongue[0]["reason"] == "edge" and tongue[0]["area_mm2"] > 150
    assert "narrower than the probe" in tongue[0]["detail"]
    assert tongue[0]["bbox"][1][0] == pytest.approx(170.0, abs=1.0)
    assert new.segments[0].diagnostics["uncovered"] == unc


def test_each_switch_changes_the_figures_as_the_table_says():
    mesh = trapezoid(length=120.0, wide=100.0, narrow=45.0, h=1.5)
    plan = plan_raster([mesh], PROBE)
    figs = {}
    for name, prm in (("none", OFF), ("refine", dict(OFF, refine=True)),
                      ("+redundancy", dict(refine=True, redundancy=True, fill=False)), ("full", {})):
        new, _ = refine_plan(plan, [mesh], PROBE, RefineParams(**prm))
        figs[name] = judge(mesh, new)
        unc = new.segments[0].diagnostics["uncovered"]
    assert figs["none"].coverage == judge(mesh, plan).coverage          # all off: the plan as it was
    assert figs["refine"].coverage >= figs["none"].coverage             # the field only helps
    assert figs["+redundancy"].coverage >= figs["refine"].coverage - 1e-12
    assert figs["+redundancy"].scan_length_mm <= figs["refine"].scan_length_mm
    assert figs["full"].coverage > figs["+redundancy"].coverage         # the raster lost its edges
    assert figs["full"].coverage >= 0.985
    assert figs["full"].passes >= figs["none"].passes
    # what the fill leaves is listed: slivers a pass would re-scan too much for
    assert unc and {u["reason"] for u in unc} <= {"small", "low_yield", "edge", "no_gain"}
    assert any(u["reason"] == "low_yield" and "per mm of scan" in u["detail"] for u in unc)


def test_joining_supplementary_passes_keeps_what_they_inspect():
    mesh = grid_mesh(0.0, 160.0, -60.0, 60.0, h=1.0)
    model = SurfaceModel.from_mesh(mesh)
    query = SurfaceQuery(model.vertices, model.triangles, np.array([0.0, 0.0, 1.0]))
    a, b = line_pass(20.0, 60.0, 0.0), line_pass(100.0, 140.0, 0.0)
    joined = join_passes([a, b], query, 10.0, 200.0)
    assert len(joined) == 1 and len(joined[0]) > len(a) + len(b)
    assert not joined[0].scan[len(a):len(joined[0]) - len(b)].any()     # skip-ahead between them
    want = PassAtlas(model, a, PROBE).inspected(a.scan) | PassAtlas(model, b, PROBE).inspected(b.scan)
    got = PassAtlas(model, joined[0], PROBE).inspected(joined[0].scan)
    assert np.array_equal(got, want)
    assert len(join_passes([a, b], query, 10.0, 20.0)) == 2             # too far apart: two passes


def test_bad_parameters_and_missing_meshes_are_user_errors(gap):
    from ndi_studio.errors import NdiError
    from ndi_studio.refine.fill import FillParams
    from ndi_studio.refine.potential_field import FieldParams

    mesh, plan, _, _ = gap
    with pytest.raises(NdiError, match="no mesh for segment"):
        refine_plan(plan, [], PROBE)
    with pytest.raises(NdiError, match="sigma_mm"):
        refine_plan(plan, [mesh], PROBE, RefineParams(field_params=FieldParams(sigma_mm=0.0)))
    with pytest.raises(NdiError, match="min_yield"):
        refine_plan(plan, [mesh], PROBE, RefineParams(fill_params=FillParams(min_yield=-1.0)))
    with pytest.raises(NdiError, match="differs from the plan"):
        refine_plan(plan, [mesh], ProbeSpec(scan_width=64.0))
    same, _ = refine_plan(plan, {0: mesh}, PROBE, RefineParams(**OFF))     # a mapping id → mesh works too
    assert dumps_plan(same).count('"scan"') == dumps_plan(plan).count('"scan"')


def test_pieces_are_not_joined_into_a_pass_that_winds_round():
    """Supplementary pieces tangent to a circle, joined in order round it, would turn the
    pose x (and the robot's axis 6) through a full turn: the join stops before that."""
    from ndi_studio.refine.fill import heading_span_deg
    from tests.helpers.refine_kit import polyline_pass

    mesh = grid_mesh(-80.0, 80.0, -80.0, 80.0, h=2.0)
    model = SurfaceModel.from_mesh(mesh)
    query = SurfaceQuery(model.vertices, model.triangles, np.array([0.0, 0.0, 1.0]))
    pieces = []
    for k in range(8):                       # short tangent pieces every 45° round r = 50
        a = np.radians(45.0 * k)
        c, t = 50.0 * np.array([np.cos(a), np.sin(a), 0.0]), np.array([-np.sin(a), np.cos(a), 0.0])
        pieces.append(polyline_pass(np.stack([c - 5.0 * t, c, c + 5.0 * t])))
    joined = join_passes(pieces, query, 10.0, 200.0)
    assert 1 < len(joined) < len(pieces)
    assert all(heading_span_deg(p, query.v3) <= 270.0 for p in joined)
    assert sum(int(p.scan.sum()) for p in joined) == sum(int(p.scan.sum()) for p in pieces)
    free = join_passes(pieces, query, 10.0, 200.0, max_turn_deg=1e9)
    assert len(free) == 1 and heading_span_deg(free[0], query.v3) > 300.0


def test_edge_weight_takes_edge_slivers_at_a_lower_yield():
    mesh = trapezoid(length=120.0, wide=100.0, narrow=45.0, h=1.5)
    plan = plan_raster([mesh], PROBE)
    from ndi_studio.refine.fill import FillParams

    got = {}
    for w in (0.0, 20.0):
        new, rep = refine_plan(plan, [mesh], PROBE, RefineParams(fill_params=FillParams(edge_weight=w)))
        r = judge(mesh, new)
        got[w] = (r.edge_coverage, rep.totals()["supplementary_passes"])
    assert got[20.0][0] > got[0.0][0] and got[20.0][1] >= got[0.0][1]


def test_split_pass_ends_in_the_refinement_keep_coverage_and_only_shorten(gap):
    from ndi_studio.refine.redundancy import RedundancyParams

    mesh, plan, full, _ = gap
    split, _ = refine_plan(plan, [mesh], PROBE, RefineParams(redundancy_params=RedundancyParams(prune_parts=4)))
    a, b = judge(mesh, full), judge(mesh, split)
    # the split moves are sampled at other 1 mm positions: a few triangles may change
    assert b.coverage == pytest.approx(a.coverage, abs=1e-4) and b.edge_coverage == pytest.approx(a.edge_coverage, abs=1e-4)
    assert b.scan_length_mm <= a.scan_length_mm + 1e-6 and b.redundant <= a.redundant + 1e-9
    assert len(split.passes()) == len(full.passes())     # supplementary passes all kept


def test_an_unmeasured_gap_is_not_stood_on():
    """A 12 mm gap the mesh filled (w/2 = 16) may be a hole: given as unmeasured, the
    judge inside the refinement does not count the water column on it, so the plan
    holds on the part where the gap really is a hole."""
    mesh = grid_mesh(0.0, 160.0, -60.0, 60.0, h=1.0)
    holed = grid_mesh(0.0, 160.0, -60.0, 60.0, h=1.0, keep=lambda x, y: np.hypot(x - 80.0, y) > 6.0)
    v, t = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    c = v[t].mean(axis=1)
    gap_c = c[np.hypot(c[:, 0] - 80.0, c[:, 1]) <= 6.0]
    plan = Plan(PROBE, [SegmentPlan(0, [line_pass(6.0, 154.0, y) for y in (-44.0, -14.7, 14.7, 44.0)])])
    blind, _ = refine_plan(plan, [mesh], PROBE, RefineParams())
    aware, rep = refine_plan(plan, [mesh], PROBE, RefineParams(), unmeasured=gap_c)
    truth_blind, truth_aware = judge(holed, blind), judge(holed, aware)
    # the filled mesh says the four passes cover it all; on the holed part they do not
    # (measured: 97.8 % blind, 99.4 % aware)
    assert judge(mesh, plan).coverage > 0.98 and truth_blind.coverage < 0.985
    assert truth_aware.coverage > truth_blind.coverage + 0.01 and truth_aware.coverage >= 0.99
    assert rep.segments[0]["fill"]["supplementary_passes"] >= 1
    # and the refinement's own figure (the gap is area to inspect, not ground) agrees
    assert rep.figures["final"]["coverage"] >= 0.99
    # what of the gap stays red is listed as not measured, not chased
    left = [u for u in aware.segments[0].diagnostics.get("uncovered", []) if np.hypot(u["centroid"][0] - 80.0,
                                                                                      u["centroid"][1]) < 6.0]
    assert left and all(u["reason"] == "not_measured" for u in left)
