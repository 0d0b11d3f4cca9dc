"""The post stage end to end: never unsafe, clear errors, the CLI."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest

from ndi_studio.cli import main
from ndi_studio.config import load_cell
from ndi_studio.errors import NdiError
from ndi_studio.planio import write_plan
from ndi_studio.postproc.post import PostOptions, default_program_name, post_process
from ndi_studio.postproc.sample_plans import flat_plate_plan, line_pass
from ndi_studio.postproc.trajectory import read_trajectory
from ndi_studio.types import Plan, ProbeSpec, SegmentPlan


def unreachable_plan():
    """A good pass, then a pass that runs out of reach (x up to 700 mm)."""
    return Plan(ProbeSpec(), [SegmentPlan(0, [line_pass((320.0, 0.0, 50.0), (380.0, 0.0, 50.0), 4)]),
                              SegmentPlan(3, [line_pass((500.0, 0.0, 50.0), (700.0, 0.0, 50.0), 5)])])


def test_unreachable_writes_no_rapid(tmp_path):
    cell = load_cell(None)
    # an earlier good run leaves modules and a trajectory behind...
    post_process(flat_plate_plan(), cell, tmp_path, name="part")
    assert (tmp_path / "rapid" / "part.mod").is_file()
    user_mod = tmp_path / "rapid" / "UserTools.mod"
    user_mod.write_text("MODULE UserTools\nENDMODULE\n")
    with pytest.raises(NdiError) as e:
        post_process(unreachable_plan(), cell, tmp_path, name="part")
    msg = str(e.value)
    assert "no RAPID written" in msg
    assert "segment 3: 4 targets: unreachable 4 (pass 0)" in msg and ": out of reach" in msg  # by kind, counted
    assert "segment 0" not in msg.split("\n", 1)[1]  # the good pass is not listed
    # ...which are removed, so nothing stale can be loaded; the user's own module stays
    assert sorted(p.name for p in (tmp_path / "rapid").glob("*.mod")) == ["UserTools.mod"]
    assert not (tmp_path / "trajectory.csv").exists()
    rep = json.loads((tmp_path / "post_report.json").read_text())
    assert rep["ok"] is False and rep["n_offences"] == len(rep["offences"])
    bad = {(o["segment"], o["pass"], o["index"]) for o in rep["offences"]}
    assert (3, 0, 4) in bad and (3, 0, 5) in bad and not any(s == 0 for s, _, _ in bad)
    o = next(o for o in rep["offences"] if o["index"] == 4)
    assert o["position"] == [700.0, 0.0, 50.0] and "unreachable" in o["problems"]


def test_singularity_blocks_output_and_axis_speed_is_flagged(tmp_path):
    cell = load_cell(None)
    sing = Plan(ProbeSpec(), [SegmentPlan(1, [line_pass((534.0, -8.0, 630.0), (534.0, 8.0, 630.0), 5,
                                                        normal=(-1.0, 0.0, 0.0))])])
    with pytest.raises(NdiError, match="wrist singularity"):
        post_process(sing, cell, tmp_path / "a")
    assert not (tmp_path / "a" / "rapid").exists()
    # 90 deg about the normal within 1 mm at 50 mm/s: axis 6 would need ~500 deg/s
    fast = Plan(ProbeSpec(), [SegmentPlan(0, [line_pass((350.0, 0.0, 50.0), (350.0, 1.0, 50.0), 2, spin_deg=90.0)])])
    res = post_process(fast, cell, tmp_path / "c")  # the controller slows down there: flagged, not unsafe
    flags = res.summary["axis_speed_flags"]
    assert flags and all(f["problems"] == ["axis speed"] for f in flags)
    assert any(re.search(r"axis 6 would need \d+ deg/s \(max 420\)", f["reason"]) for f in flags)
    assert json.loads((tmp_path / "c" / "post_report.json").read_text())["axis_speed_flags"] == flags
    with pytest.raises(NdiError, match=r"axis 6 would need \d+ deg/s \(max 420\)"):
        post_process(fast, cell, tmp_path / "b", options=PostOptions(speed_blocks=True))
    rep = json.loads((tmp_path / "b" / "post_report.json").read_text())
    assert any("axis speed" in o["problems"] for o in rep["offences"])
    assert not (tmp_path / "b" / "rapid").exists()


def test_bad_inputs(tmp_path):
    cell = load_cell(None)
    with pytest.raises(NdiError, match="standoff"):
        post_process(Plan(ProbeSpec(standoff=15.0), flat_plate_plan().segments), cell, tmp_path)
    with pytest.raises(NdiError, match="no passes"):
        post_process(Plan(ProbeSpec(), []), cell, tmp_path)
    bad_io = dataclasses.replace(cell, io=dataclasses.replace(cell.io, water_signal="1water"))
    with pytest.raises(NdiError, match=r"\[io\] water_signal"):
        post_process(flat_plate_plan(), bad_io, tmp_path)
    bad_home = dataclasses.replace(cell, motion=dataclasses.replace(cell.motion, home_deg=(0, 0, 90, 0, 0, 0)))
    with pytest.raises(NdiError, match="home_deg"):
        post_process(flat_plate_plan(), bad_home, tmp_path)
    dup = Plan(ProbeSpec(), [SegmentPlan(0, flat_plate_plan().segments[0].passes), SegmentPlan(0, [])])
    with pytest.raises(NdiError, match="unique"):
        post_process(dup, cell, tmp_path)
    assert not (tmp_path / "rapid").exists()


def test_split_modules_and_result(tmp_path):
    cell = load_cell(None)
    cell = dataclasses.replace(cell, motion=dataclasses.replace(cell.motion, max_targets_per_module=5))
    res = post_process(flat_plate_plan(), cell, tmp_path, name="flat plate")
    assert [p.name for p in res.modules] == ["flat_plate.mod", "flat_plate_2.mod", "flat_plate_3.mod"]
    assert res.n_targets == 12 and res.n_passes == 2
    traj = read_trajectory(res.trajectory)
    assert list(traj["index"][:6]) == [-1, 0, 1, 2, 3, 4] and traj["scan"].sum() == 6
    # a smaller rerun removes the modules it no longer needs
    cell1 = dataclasses.replace(cell, motion=dataclasses.replace(cell.motion, max_targets_per_module=100))
    post_process(flat_plate_plan(), cell1, tmp_path, name="flat plate")
    assert sorted(p.name for p in (tmp_path / "rapid").glob("*.mod")) == ["flat_plate.mod"]


def test_default_program_name(tmp_path):
    assert default_program_name(flat_plate_plan()) == "flat plate"
    plan = Plan(ProbeSpec(), flat_plate_plan().segments)
    assert default_program_name(plan, tmp_path / "wing7" / "plan.json") == "wing7"
    assert default_program_name(plan, tmp_path / "bracket.json") == "bracket"


def test_cli(tmp_path, capsys):
    good = tmp_path / "good" / "plan.json"
    write_plan(flat_plate_plan(), good)
    assert main(["post", str(good), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "12 robot targets in 2 passes" in out
    assert (tmp_path / "out" / "rapid" / "flat_plate.mod").is_file()
    assert (tmp_path / "out" / "trajectory.csv").is_file()
    cell = tmp_path / "cell.toml"
    cell.write_text('[io]\nwater_signal = "doBubbler"\n')
    assert main(["post", str(good), "--out", str(tmp_path / "out2"), "--cell", str(cell), "--name", "Wing"]) == 0
    assert "SetDO doBubbler, 1;" in (tmp_path / "out2" / "rapid" / "Wing.mod").read_text()
    bad = tmp_path / "bad.json"
    write_plan(unreachable_plan(), bad)
    assert main(["post", str(bad), "--out", str(tmp_path / "out3")]) == 2
    err = capsys.readouterr().err
    assert "unsafe plan" in err and "segment 3 pass 0" in err
    assert not list((tmp_path / "out3").glob("rapid/*.mod"))
    assert main(["post", str(tmp_path / "missing.json"), "--out", str(tmp_path / "o4")]) == 2


def test_scan_flags_follow_plan(tmp_path):
    scan = [False, True, True, False, True, True, True]
    plan = Plan(ProbeSpec(), [SegmentPlan(0, [line_pass((330.0, -30.0, 50.0), (330.0, 30.0, 50.0), 7, scan=scan)])])
    res = post_process(plan, load_cell(None), tmp_path)
    traj = read_trajectory(res.trajectory)
    # rows: approach, 7 points, retract; acquisition on the move ending at a point when both ends scan
    assert list(traj["scan"]) == [0, 0, 0, 1, 0, 0, 1, 1, 0]
    text = res.modules[0].read_text()
    assert text.count("TriggL ") == 3 and text.count("trNdiOn") == 4  # VAR, TriggIO, 2 runs
    np.testing.assert_array_equal(traj["cfx"], traj["cfx"][0])
