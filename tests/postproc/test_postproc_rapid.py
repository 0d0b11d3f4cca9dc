"""RAPID output: snapshots of two fixed plans, byte-identical reruns, robtargets parsed
back against trajectory.csv and FK, program structure and instruction semantics."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from ndi_studio.config import load_cell
from ndi_studio.errors import NdiError
from ndi_studio.geometry import quat_to_matrix
from ndi_studio.postproc import rapid
from ndi_studio.robots.ik import rotation_angle
from ndi_studio.postproc.post import post_process
from ndi_studio.robots.robot_model import robot_for_cell
from ndi_studio.postproc.sample_plans import flat_plate_plan, tilted_plate_plan
from ndi_studio.postproc.trajectory import read_trajectory


def tilted_cell():
    cell = load_cell(None)
    a = np.radians(10.0)
    return dataclasses.replace(
        cell,
        tool=dataclasses.replace(cell.tool, tcp_xyz=(0.0, 20.0, 150.0), tcp_quat=(np.cos(a / 2), np.sin(a / 2), 0.0, 0.0)),
        motion=dataclasses.replace(cell.motion, wobj="wNdiPart", max_targets_per_module=8))


CASES = {
    "flat": (flat_plate_plan, lambda: load_cell(None), "flat plate"),
    "tilted": (tilted_plate_plan, tilted_cell, "tilted plate #2"),
}


def run_case(key: str, out: Path):
    plan_fn, cell_fn, name = CASES[key]
    cell = cell_fn()
    return post_process(plan_fn(), cell, out, name=name, source=f"{key}.json"), cell


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param)
    res, cell = run_case(request.param, out)
    texts = {p.name: p.read_text(encoding="ascii") for p in res.modules}
    return request.param, res, cell, texts


ROBTARGET = re.compile(r"CONST robtarget (\w+) := \[\[([^\]]*)\],\s*\[([^\]]*)\],\[([^\]]*)\],\s*"
                       r"\[9E9,9E9,9E9,9E9,9E9,9E9\]\];")


def statements(text: str) -> list[str]:
    """RAPID statements, continuation lines joined, comments dropped."""
    lines = [ln.split("!")[0].strip() if not ln.strip().startswith("!") else "" for ln in text.split("\n")]
    out, cur = [], ""
    for ln in lines:
        if not ln:
            continue
        cur = f"{cur} {ln}".strip()
        if cur.endswith(";") or re.match(r"^(MODULE|ENDMODULE|PROC|ENDPROC|ERROR)\b", cur):
            out.append(cur)
            cur = ""
    assert cur == ""
    return out


def test_snapshot(case, snapshot):
    key, res, _, texts = case
    csv = res.trajectory.read_text(encoding="ascii")
    assert {"modules": texts, "trajectory.csv": csv} == snapshot(name=key)


def test_byte_identical_rerun(case, tmp_path):
    key, res, _, texts = case
    res2, _ = run_case(key, tmp_path)
    assert [p.name for p in res2.modules] == list(texts)
    for p in res2.modules:
        assert p.read_bytes() == (res.out_dir / "rapid" / p.name).read_bytes()
    assert res2.trajectory.read_bytes() == res.trajectory.read_bytes()
    assert res2.report.read_bytes() == res.report.read_bytes()


def test_robtargets_match_trajectory_and_fk(case):
    key, res, cell, texts = case
    found = [m.groups() for text in texts.values() for m in ROBTARGET.finditer(text)]
    traj = read_trajectory(res.trajectory)
    assert len(found) == len(traj["x"]) == res.n_targets
    csv_lines = res.trajectory.read_text(encoding="ascii").splitlines()[1:]
    robot = robot_for_cell(cell)
    for k, (name, pos, quat, conf) in enumerate(found):
        fields = csv_lines[k].split(",")
        # the CSV repeats the robtarget's numbers character for character
        assert fields[4:7] == pos.split(",") and fields[7:11] == quat.split(",")
        assert [int(v) for v in fields[17:21]] == [int(v) for v in conf.split(",")]
        seg, pas, idx = int(fields[0]), int(fields[1]), int(fields[2])
        tail = "A" if idx == -1 else str(idx)
        assert name in (f"T_S{seg}_P{pas}_{tail}", f"T_S{seg}_P{pas}_R")
        q = np.array([float(v) for v in quat.split(",")])
        assert abs(np.linalg.norm(q) - 1.0) < 2e-6
        p = np.array([float(v) for v in pos.split(",")])
        r_fk, p_fk = robot.fk(np.radians([float(v) for v in fields[11:17]]))
        assert np.linalg.norm(p_fk - p) < 0.01
        assert np.degrees(rotation_angle(r_fk, quat_to_matrix(q))) < 0.01
    # configuration constant within every pass
    for seg, pas in set(zip(traj["segment"], traj["pass"])):
        sel = (traj["segment"] == seg) & (traj["pass"] == pas)
        assert len(set(traj["cfx"][sel])) == 1


def test_structure(case):
    key, res, cell, texts = case
    declared: list[str] = []
    used: list[str] = []
    for fname, text in texts.items():
        assert text.isascii() and "\t" not in text and "\r" not in text
        assert all(len(ln) <= 80 for ln in text.split("\n"))
        st = statements(text)
        assert st[0] == f"MODULE {fname[:-4]}" and st[-1] == "ENDMODULE"
        assert sum(s.startswith("PROC ") for s in st) == sum(s == "ENDPROC" for s in st)
        for s in st:
            m = re.match(r"^(?:CONST|PERS|VAR) \w+ (\w+)", s)
            if m:
                declared.append(m.group(1))
            m = re.match(r"^PROC (\w+)\(\)", s)
            if m:
                declared.append(m.group(1))
            m = re.match(r"^(?:MoveJ|MoveL|TriggL) (\w+),", s)
            if m:
                used.append(m.group(1))
    for n in declared + [m[:-4] for m in texts]:
        assert rapid.is_identifier(n), n
    assert len(set(n.upper() for n in declared)) == len(declared)  # RAPID is case-insensitive
    assert sorted(used) == sorted(n for n in declared if n.startswith("T_"))  # each target once
    modules_targets = [len(ROBTARGET.findall(t)) for t in texts.values()]
    assert max(modules_targets) <= cell.motion.max_targets_per_module
    if key == "tilted":
        assert len(texts) == 3 and "PERS wobjdata wNdiPart" in next(iter(texts.values()))


def _execute(texts: dict[str, str], names: rapid.Names):
    """Run main() symbolically: the moves in order with speed, acquisition and water."""
    procs: dict[str, list[str]] = {}
    for text in texts.values():
        cur = None
        for s in statements(text):
            m = re.match(r"^PROC (\w+)\(\)", s)
            if m:
                cur = procs.setdefault(m.group(1), [])
            elif s in ("ENDPROC", "ERROR"):  # error handlers are not part of the normal run
                cur = None
            elif cur is not None:
                cur.append(s)
    state = {"acq": False, "water": False, "waited": False}
    moves = []

    def run(proc):
        for s in procs[proc]:
            if s.startswith(("MoveL ", "MoveJ ", "TriggL ")):
                parts = [x.strip() for x in s[:-1].split(",")]
                target, speed = parts[0].split()[1], parts[1]
                on = s.startswith("TriggL") and names.trig_on in parts[2]
                off = s.startswith("TriggL") and names.trig_off in parts[2]
                during = state["acq"] or on
                moves.append((target, speed, during, state["water"], s.split()[0]))
                state["acq"] = during and not off
            elif s.startswith("SetDO "):
                sig, val = [x.strip() for x in s[6:-1].split(",")]
                if sig == names.water:
                    state["water"] = val == "1"
                    state["waited"] = False
                elif sig == names.trigger:
                    state["acq"] = val == "1"
            elif s.startswith("WaitTime "):
                state["waited"] = True
            elif re.match(r"^\w+;$", s) and s[:-1] in procs:
                run(s[:-1])
            elif s.startswith(("MoveAbsJ", "TriggIO", "ConfJ", "ConfL", "TPWrite", "Stop", "EXIT", "RAISE")):
                pass
            else:
                raise AssertionError(f"unexpected statement {s}")

    run("main")
    return moves, state


def test_instruction_semantics(case):
    """Acquisition is on exactly on the inspecting moves (trajectory.csv scan = 1), at the
    scan speed, with the water on; everything else runs at transit speed."""
    key, res, cell, texts = case
    names = rapid.Names(tool=cell.tool.name, wobj=cell.motion.wobj, water=cell.io.water_signal,
                        trigger=cell.io.trigger_signal)
    moves, state = _execute(texts, names)
    traj = read_trajectory(res.trajectory)
    assert len(moves) == len(traj["x"])
    assert not state["acq"] and not state["water"]
    for k, (target, speed, acq, water, kind) in enumerate(moves):
        assert acq == bool(traj["scan"][k]), (k, target)
        assert (speed == names.v_scan) == acq
        if acq:
            assert water
        if traj["index"][k] == -1:
            assert kind == "MoveJ" and target.endswith("_A") and not water
        else:
            assert kind in ("MoveL", "TriggL")
        if target.endswith("_R"):
            assert not water and not acq


def test_main_module_declarations(case):
    key, res, cell, texts = case
    main = next(iter(texts.values()))
    assert "PROC main()" in main
    assert f"PERS tooldata {cell.tool.name} := [TRUE," in main
    assert re.search(r"TriggIO trNdiOn, 0\.000\\Start\\DOp:=" + cell.io.trigger_signal + r", 1;", main)
    assert re.search(r"TriggIO trNdiOff, 0\.000\\DOp:=" + cell.io.trigger_signal + r", 0;", main)
    assert main.count("MoveAbsJ jNdiHome\\NoEOffs") == 2
    err = main[main.index("  ERROR"):main.index("ENDPROC", main.index("  ERROR"))]
    assert f"SetDO {cell.io.water_signal}, 0;" in err and f"SetDO {cell.io.trigger_signal}, 0;" in err
    assert "Stop;" in err and "EXIT;" in err
    assert f"[{cell.speeds.scan:.3f},500,5000,1000]" in main


# ------------------------------------------------------------------ names and layout
def test_sanitize_identifier():
    s = rapid.sanitize_identifier
    assert s("tilted plate #2") == "tilted_plate_2"
    assert s("123abc") == "N123abc"
    assert s("Größe-Teil") == "Gre_Teil"
    assert s("MODULE") == "MODULE_" and s("main") == "main_" and s("tool0") == "tool0_"
    assert s("") == "NdiProgram" and s("###") == "NdiProgram"
    long = s("a" * 50)
    assert len(long) == 32 and rapid.is_identifier(long)
    for text in ("x" * 40 + "if", "IF", "0", "é", "a b c " * 10):
        assert rapid.is_identifier(s(text))


def test_check_names():
    assert rapid.check_identifier("doWaterOn", "[io] water_signal") == "doWaterOn"
    assert rapid.check_identifier("wobj0", "[motion] wobj", allow=("wobj0",)) == "wobj0"
    for bad in ("1bad", "has space", "PROC", "tool0", "x" * 33, ""):
        with pytest.raises(NdiError):
            rapid.check_identifier(bad, "[tool] name")
    with pytest.raises(NdiError):
        rapid.check_zone("z7", "[motion] scan_zone")


def test_number_formats():
    assert rapid.fmt_num(-0.0001, 3) == "0.000"
    assert rapid.fmt_vec([1.23456, -2, 0], 3) == "[1.235,-2.000,0.000]"
    from ndi_studio.postproc.targets import round_quat
    q = round_quat(np.array([[0.3, -0.5, 0.1, 0.8]]))[0]
    assert abs(np.linalg.norm(q) - 1) < 1e-6 and np.allclose(q * 1e6, np.round(q * 1e6))
    assert q[0] > 0


def test_wrap_statement():
    line = "TriggL T_S12_P3_1234, vNdiScan, trNdiOn \\T2:=trNdiOff, z1, tPaProbeLongName\\WObj:=wobj0;"
    out = rapid.wrap_statement(line)
    assert out.replace("\n      ", " ") == line
    assert all(len(ln) + 4 <= 80 for ln in out.split("\n"))


def test_layout_bounds_targets():
    t = [rapid.Target(f"T_S0_P0_{i}", "[0,0,0]", "[1,0,0,0]", "[0,0,0,0]") for i in range(12)]
    steps = [rapid.Step("movel", x.name, "v", "z1") for x in t]
    mods = rapid.layout("Prog", [("Pass_S0_P0", ["c"], t, steps)], 5)
    assert [len(m.targets) for m in mods] == [5, 5, 2]
    assert [p.name for m in mods for p in m.procs] == ["Pass_S0_P0", "Pass_S0_P0_2", "Pass_S0_P0_3"]
    assert mods[0].procs[0].continues == "Pass_S0_P0_2" and mods[2].procs[0].continues == ""
    assert [m.name for m in mods] == ["Prog", "Prog_2", "Prog_3"]
    with pytest.raises(NdiError):
        rapid.layout("Prog", [], 0)
