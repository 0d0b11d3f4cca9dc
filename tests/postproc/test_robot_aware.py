"""Robot-aware planning: passes run another way (robot_fit), the part moved (placement)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ndi_studio.config import load_cell
from ndi_studio.errors import NdiError
from ndi_studio.postproc.placement import (PlacementParams, _strict, move_matrix, plan_setups, search_placement,
                                           transform_plan)
from ndi_studio.postproc.post import Verifier, post_process
from ndi_studio.postproc.robot_fit import RobotFitParams, fit_plan, reversed_pass, tilted_pass
from ndi_studio.postproc.sample_plans import line_pass
from ndi_studio.transaction import failed_folder
from ndi_studio.types import Plan, ProbeSpec, SegmentPlan

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def verifier():
    return Verifier(load_cell(None))


def _rows(x0, x1, y0, y1, z, n_rows, n_pts=12):
    """Boustrophedon passes along y over a flat patch, rows spread in x."""
    passes = []
    for i, x in enumerate(np.linspace(x0, x1, n_rows)):
        a, b = (y0, y1) if i % 2 == 0 else (y1, y0)
        passes.append(line_pass((x, a, z), (x, b, z), n_pts))
    return passes


def _angle_to_normal(p, q):
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", p.rotations()[:, :, 2], q.rotations()[:, :, 2]),
                                        -1, 1)))


def test_reversal_and_tilt_keep_the_strip():
    p = line_pass((350.0, -40.0, 50.0), (350.0, 40.0, 50.0), 9)
    r = reversed_pass(p)
    assert np.allclose(r.points, p.points[::-1])
    # travel direction flips with the order, the normal stays
    assert np.allclose(r.rotations()[:, :, 0], -p.rotations()[::-1][:, :, 0])
    assert np.allclose(r.rotations()[:, :, 2], p.rotations()[::-1][:, :, 2])
    t = tilted_pass(p, 1, 3.0)
    assert np.allclose(t.points, p.points)
    assert np.allclose(_angle_to_normal(p, t), 3.0)


def test_a_safe_plan_comes_back_unchanged(verifier):
    plan = Plan(ProbeSpec(), [SegmentPlan(0, _rows(330, 400, -60, 60, 40.0, 3))])
    assert verifier.verify(plan).ok
    new, rep = fit_plan(plan, verifier)
    assert not rep.changes and not rep.unsafe_passes
    for a, b in zip(plan.passes(), new.passes()):
        assert np.array_equal(a.points, b.points) and np.array_equal(a.quats, b.quats)


def test_a_tilt_that_loses_the_water_column_is_not_taken(verifier):
    """The same pass over the wrist singularity, on a surface whose poses already lean
    4.5° from its normal: the tilt that makes the pass reachable leans further and loses
    the column (5°). Without the surface the fit takes it (the pass then inspects
    nothing); with it the fit refuses it and cuts the pass instead, the rest listed."""
    from ndi_studio.coverage import SurfaceModel
    from ndi_studio.coverage.judge import pass_inspected
    from tests.helpers.refine_kit import grid_mesh

    lean = math.radians(8.0)
    normal = np.array([-math.sin(lean), 0.0, math.cos(lean)])
    p = line_pass((260.0, 50.0, 32.0), (260.0, -50.0, 32.0), 11, normal)
    off = math.radians(4.5)           # the surface's own normal: 4.5° from the poses' z, about their x
    plate = grid_mesh(-60.0, 60.0, -70.0, 70.0, h=2.0)
    v = np.asarray(plate.vertices)
    x_ax = p.rotations()[0][:, 0]
    z_true = math.cos(off) * normal + math.sin(off) * np.cross(x_ax, normal)
    y_ax = np.cross(z_true, x_ax)
    pts = np.array([260.0, 0.0, 32.0]) + v[:, :1] * np.cross(y_ax, z_true) + v[:, 1:2] * y_ax
    plate.vertices = __import__("open3d").utility.Vector3dVector(pts)
    model = SurfaceModel.from_mesh(plate)
    area = lambda q: float(model.areas[pass_inspected(model, q, ProbeSpec())].sum())      # noqa: E731
    assert area(p) > 1000.0
    plan = Plan(ProbeSpec(), [SegmentPlan(0, [p])])
    blind, rb = fit_plan(plan, verifier)
    aware, ra = fit_plan(plan, verifier, inspects=area)
    assert rb.changes and sum(area(q) for q in blind.passes()) < 0.1 * area(p)
    assert not ra.changes and ra.trimmed                       # no tilt taken; the unreachable stretch cut
    assert sum(area(q) for q in aware.passes()) > 0.25 * area(p)


def test_a_pass_over_the_wrist_singularity_is_tilted_within_the_water_column(verifier, tmp_path):
    # the near pass of a low part close to the robot, its surface leaning 8° towards the
    # robot (the taper sample's): |axis 5| under the 5° margin
    lean = math.radians(8.0)
    normal = (-math.sin(lean), 0.0, math.cos(lean))
    plan = Plan(ProbeSpec(), [SegmentPlan(0, [line_pass((260.0, 50.0, 32.0), (260.0, -50.0, 32.0), 11, normal)])])
    before = verifier.verify(plan)
    assert not before.ok and any("wrist singularity" in o.problems for o in before.offences)
    new, rep = fit_plan(plan, verifier)
    assert verifier.verify(new).ok, rep.to_dict()
    assert len(rep.changes) == 1 and not rep.unsafe_passes
    fixed = new.passes()[0]
    # the same surface points, the probe within the coverage model's 5° of the normal
    assert np.allclose(np.sort(fixed.points, axis=0), np.sort(plan.passes()[0].points, axis=0))
    tilt = np.degrees(np.arccos(np.clip(fixed.rotations()[:, :, 2] @ np.asarray(normal), -1, 1)))
    assert 0 < tilt.max() <= 3.0 + 1e-6
    assert post_process(new, verifier.cell, tmp_path).modules  # and the post-processor writes it


def test_an_out_of_reach_part_gets_the_smallest_move_that_makes_it_safe(verifier, tmp_path):
    # a patch 590-650 mm out: the wrist centre is beyond the arm's reach
    plan = Plan(ProbeSpec(), [SegmentPlan(0, _rows(590, 650, -40, 40, 30.0, 3))])
    assert not verifier.verify(plan).ok
    _, rep = fit_plan(plan, verifier, RobotFitParams(trim_unsafe=False))
    assert rep.unsafe_passes  # no tilt or reversal reaches it
    cut, rep_cut = fit_plan(plan, verifier)          # by default: cut, each stretch with its reason
    assert not cut.passes() and rep_cut.whole is not None and len(rep_cut.whole.passes()) == 3
    assert {e["reason"] for e in rep_cut.trimmed} == {"unreachable where the part lies"}
    found = search_placement(plan, verifier)
    assert found is not None
    assert found.shift_mm[0] < 0  # towards the robot
    moved = transform_plan(plan, found.T)
    assert verifier.verify(moved).ok
    res = post_process(moved, verifier.cell, tmp_path)
    assert res.modules and res.modules[0].is_file()
    d = found.to_dict("out of reach")
    assert d["instruction"].startswith("move the part") and d["instruction"].endswith("then re-scan")
    assert np.allclose(np.asarray(d["T"]), found.T, atol=1e-6)
    # the smallest move: one grid step less is not safe with the search's margins (the
    # cell's plus some, so that the re-scanned part's plan passes too)
    assert found.turn_deg == 0 and found.shift_mm[1] == 0
    strict = _strict(verifier, PlacementParams())
    smaller = move_matrix(found.centre, (found.shift_mm[0] + PlacementParams().shift_step_mm, 0.0), 0.0)
    assert strict.verify(moved).ok and not strict.verify(transform_plan(plan, smaller)).ok


def test_move_matrix_turns_about_the_centre_counter_clockwise():
    T = move_matrix((400.0, 0.0), (10.0, -5.0), 90.0)
    p = T @ np.array([410.0, 0.0, 7.0, 1.0])
    assert np.allclose(p[:3], [410.0, 5.0, 7.0])  # +x from the centre turns to +y, then the shift


def test_a_part_larger_than_the_reach_gets_setups(verifier, tmp_path):
    # a 500 x 500 mm patch: no single placement of the IRB-120 (580 mm reach) covers it
    plan = Plan(ProbeSpec(), [SegmentPlan(0, _rows(200, 700, -250, 250, 30.0, 16, 12))])
    assert search_placement(plan, verifier) is None
    setups, left = plan_setups(plan, verifier)
    assert len(setups) >= 2 and not left
    covered = sorted(k for s in setups for k in s.passes)
    assert covered == [(0, i) for i in range(16)]
    for st in setups:
        sub = transform_plan(plan, st.T, set(st.passes))
        assert verifier.verify(sub).ok


def test_the_plan_job_suggests_a_placement_and_the_moved_scan_writes_rapid(tmp_path):
    """End to end: a small plate scanned out of reach; the job refuses RAPID with the
    one-line move; the scan moved by T re-plans with RAPID."""
    import json

    import open3d as o3d

    from ndi_studio.cli import main
    from ndi_studio.samples.parts import ParamSurface, build_part, rounded_rectangle
    from ndi_studio.samples.scanner import ScanParams, simulate_scan

    def plate(x0):
        surf = ParamSurface(lambda uv: np.column_stack([x0 + uv[:, 0], uv[:, 1], np.full(len(uv), 20.0)]))
        return build_part("far plate", "", [rounded_rectangle(70.0, 60.0, 8.0)], surf, 70.0 * 60.0 - (4 - math.pi) * 64)

    def scan_to(part, path):
        pts = simulate_scan(part, ScanParams(spacing=0.7, seed=3)).points
        o3d.io.write_point_cloud(str(path), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)))

    scan_to(plate(610.0), tmp_path / "far.ply")
    out = tmp_path / "out"
    rc = main(["plan", str(tmp_path / "far.ply"), "--out", str(out)])
    assert rc == 2
    rep = json.loads((failed_folder(out) / "report.json").read_text())   # a refused run: OUT.failed/
    sp = rep["suggested_placement"]
    assert sp is not None and sp["translation_mm"][0] < 0 and "re-scan" in sp["instruction"]
    assert not out.exists() and not list(failed_folder(out).glob("rapid/*.mod"))
    # move the part as suggested (the scan moved by T), plan again: RAPID
    T = np.asarray(sp["T"])
    assert abs(T[2, 3]) < 1e-9 and np.allclose(T[2, :3], [0, 0, 1])  # on the table: no lift, no tip
    pcd = o3d.io.read_point_cloud(str(tmp_path / "far.ply"))
    pcd.transform(T)
    o3d.io.write_point_cloud(str(tmp_path / "moved.ply"), pcd)
    out2 = tmp_path / "out2"
    assert main(["plan", str(tmp_path / "moved.ply"), "--out", str(out2)]) == 0
    assert list((out2 / "rapid").glob("*.mod"))
    assert json.loads((out2 / "report.json").read_text())["suggested_placement"] is None


def test_verifier_refuses_a_bad_home(tmp_path):
    import dataclasses

    cell = load_cell(None)
    bad = dataclasses.replace(cell, motion=dataclasses.replace(cell.motion, home_deg=(0, 0, 0, 0, 200, 0)))
    with pytest.raises(NdiError):
        Verifier(bad)


class _SideVerifier:
    """A verifier for an arm that runs a pass in one of two configurations, one
    reaching y ≤ 5 mm and the other y ≥ -5 mm: a pass across the overlap needs two
    pieces. It checks the splitting logic on its own."""

    def __init__(self):
        self.q_home = np.zeros(6)

    def check_pass(self, sid, pi, p, q_ref):
        from types import SimpleNamespace

        y = p.points[:, 1]
        bad = []
        if not (np.all(y <= 5.0) or np.all(y >= -5.0)):
            # the first point the configuration of the pass's start cannot reach
            first = int(np.argmax(y > 5.0)) if y[0] <= 5.0 else int(np.argmax(y < -5.0))
            bad = [SimpleNamespace(problems=("configuration jump",), index=first)]
        return SimpleNamespace(q=np.zeros((len(p) + 2, 6))), bad, []


def test_a_pass_no_variant_saves_is_split_where_its_pieces_are_safe():
    from ndi_studio.postproc.robot_fit import fit_plan

    p = line_pass((350.0, -90.0, 40.0), (350.0, 70.0, 40.0), 17)  # y = -90 .. 70 every 10 mm
    plan = Plan(ProbeSpec(), [SegmentPlan(3, [p])])
    new, rep = fit_plan(plan, _SideVerifier())
    pieces = new.segments[0].passes
    assert len(rep.changes) == 1 and rep.changes[0]["fix"].startswith("split into 2")
    assert [len(q) for q in pieces] == [10, 8]  # split at y = 0, the point both reach
    # no inspected move is lost: consecutive pieces share their end point, in order
    for a, b in zip(pieces, pieces[1:]):
        assert np.allclose(a.points[-1], b.points[0])
    joined = np.vstack([pieces[0].points] + [q.points[1:] for q in pieces[1:]])
    assert np.allclose(joined, p.points)
    assert np.array_equal(np.concatenate([pieces[0].scan] + [q.scan[1:] for q in pieces[1:]]), p.scan)


def test_a_part_scanned_far_out_of_reach_is_brought_into_it(verifier):
    # 1.4 m out (a scan in the wrong frame, or a part on the far table): the search
    # reaches beyond its local shifts to where the arm reaches
    plan = Plan(ProbeSpec(), [SegmentPlan(0, _rows(1380, 1440, -40, 40, 30.0, 3))])
    found = search_placement(plan, verifier)
    assert found is not None and found.shift_mm[0] < -800
    assert verifier.verify(transform_plan(plan, found.T)).ok


def test_an_unsafe_supplementary_pass_is_left_out_a_planned_one_is_not(verifier):
    safe = _rows(330, 400, -60, 60, 40.0, 5)                   # 5 × 120 mm of scan
    planned_short = _rows(600, 640, -5, 5, 30.0, 1)[0]         # 10 mm, out of reach: no variant saves it
    short = planned_short.copy()
    short.kind = "supplementary"
    diag = {"refinement": {"fill": {"supplementary_passes": 1}}}
    plan = Plan(ProbeSpec(), [SegmentPlan(0, safe + [short], diag)])
    new, rep = fit_plan(plan, verifier, RobotFitParams(trim_unsafe=False))
    assert len(new.segments[0].passes) == 5 and verifier.verify(new).ok
    (d,) = rep.dropped_supplementary
    assert d["pass"] == 5 and 5 < d["scan_mm"] < 15 and not rep.unsafe_passes
    assert new.segments[0].diagnostics["refinement"]["fill"] == {"supplementary_passes": 0, "dropped_by_robot_fit": 1}
    # the same pass as a planned one is kept and reported unsafe (the program is refused)
    planned, rep2 = fit_plan(Plan(ProbeSpec(), [SegmentPlan(0, safe + [planned_short])]), verifier,
                             RobotFitParams(trim_unsafe=False))
    assert len(planned.segments[0].passes) == 6 and rep2.unsafe_passes and not rep2.dropped_supplementary
    # too much fill to leave out (40 of 640 mm, over 3 %): kept, the program refused (a placement then)
    long = _rows(600, 640, -20, 20, 30.0, 1)[0]
    long.kind = "supplementary"
    kept, rep3 = fit_plan(Plan(ProbeSpec(), [SegmentPlan(0, safe + [long], diag)]), verifier,
                          RobotFitParams(trim_unsafe=False))
    assert len(kept.segments[0].passes) == 6 and rep3.unsafe_passes and not rep3.dropped_supplementary
