"""Core contracts: plan.json round trip and validation, cell config overrides, CLI errors."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from ndi_studio.config import default_cell, load_cell
from ndi_studio.errors import NdiError
from ndi_studio.geometry import frames_from_x_z, matrix_to_quat, quat_to_matrix, unique_rows
from ndi_studio.planio import dumps_plan, plan_from_dict, plan_to_dict, read_plan, write_plan
from ndi_studio.types import Pass, Plan, ProbeSpec, SegmentPlan


def _plan() -> Plan:
    pts = np.column_stack([np.linspace(300, 400, 11), np.zeros(11), np.full(11, 50.0)])
    q = np.tile([1.0, 0, 0, 0], (11, 1))
    scan = np.ones(11, bool)
    scan[5] = False
    seg = SegmentPlan(0, [Pass(pts, q, scan), Pass(pts[::-1] + [0, 30, 0], q, np.ones(11, bool), "supplementary")],
                      {"n_passes": 2})
    return Plan(ProbeSpec(), [seg], {"metrics": {"coverage": 0.5}})


def test_plan_roundtrip_is_exact_and_deterministic(tmp_path):
    plan = _plan()
    p = write_plan(plan, tmp_path / "plan.json")
    text = p.read_text()
    doc = json.loads(text)
    assert list(doc)[:5] == ["schema", "units", "frame", "probe", "segments"]
    assert doc["schema"] == "ndi-studio/plan@1" and doc["units"] == "mm" and doc["frame"] == "robot_base"
    assert doc["probe"] == {"scan_width": 32.0, "breadth": 10.0, "standoff": 10.0}
    back = read_plan(p)
    assert dumps_plan(back) == text
    assert back.segments[0].passes[0].scan[5] == False  # noqa: E712
    assert back.extras["metrics"]["coverage"] == 0.5
    assert back.segments[0].diagnostics["n_passes"] == 2
    assert [p["kind"] for p in doc["segments"][0]["passes"]] == ["planned", "supplementary"]
    assert [p.kind for p in back.passes()] == ["planned", "supplementary"]
    del doc["segments"][0]["passes"][1]["kind"]            # a file from before the key: planned
    assert plan_from_dict(doc).passes()[1].kind == "planned"


def test_plan_written_read_and_written_again_is_byte_identical(tmp_path):
    """Arbitrary unit quaternions (not only the identity) survive write → read → write
    to the byte: re-normalising a quaternion rounded to 1e-9 used to move it by 1e-9."""
    rng = np.random.default_rng(7)
    q = rng.normal(size=(2000, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    pts = rng.uniform(-500, 500, (2000, 3))
    plan = Plan(ProbeSpec(), [SegmentPlan(0, [Pass(pts, q, np.ones(2000, bool))], {})], {})
    first = write_plan(plan, tmp_path / "a.json").read_text()
    second = write_plan(read_plan(tmp_path / "a.json"), tmp_path / "b.json").read_text()
    assert second == first
    assert dumps_plan(read_plan(tmp_path / "b.json")) == first


@pytest.mark.parametrize(
    "mutate, words",
    [
        (lambda d: d["segments"][0]["passes"][1]["quats"].__setitem__(3, [2.0, 0, 0, 0]), "segment 0 pass 1 point 3"),
        (lambda d: d["segments"][0]["passes"][0]["scan"].pop(), "differ in length"),
        (lambda d: d["segments"][0]["passes"][0]["points"].__setitem__(2, [float("nan"), 0, 0]), "point 2"),
        (lambda d: d.__setitem__("schema", "other@9"), "schema"),
        (lambda d: d["probe"].pop("breadth"), "probe"),
        (lambda d: d["segments"][0]["passes"][1].__setitem__("kind", "extra"), "segment 0 pass 1: kind"),
    ],
)
def test_plan_validation_names_the_spot(mutate, words):
    doc = plan_to_dict(_plan())
    mutate(doc)
    with pytest.raises(NdiError) as e:
        plan_from_dict(doc)
    assert words in str(e.value)


def test_read_plan_bad_files(tmp_path):
    with pytest.raises(NdiError, match="does not exist"):
        read_plan(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(NdiError, match="not valid JSON"):
        read_plan(bad)


def test_cell_override_only_named_keys(tmp_path):
    base = default_cell()
    f = tmp_path / "cell.toml"
    f.write_text('[probe]\nscan_width = 64\n[io]\nwater_signal = "doH2O"\n')
    cell = load_cell(f)
    assert cell.probe.scan_width == 64.0 and cell.probe.breadth == base.probe.breadth
    assert cell.io.water_signal == "doH2O" and cell.io.trigger_signal == base.io.trigger_signal
    assert cell.speeds == base.speeds


def test_the_standoff_is_stated_once(tmp_path):
    """The TCP is the probe face plus the standoff along the tool's z: a new standoff
    moves the TCP, a TCP given alone moves the face, and both given must agree."""
    base = default_cell()
    assert base.tool.face_xyz == (0.0, 0.0, 150.0) and base.tool.tcp_xyz == (0.0, 0.0, 160.0)
    f = tmp_path / "cell.toml"
    f.write_text("[probe]\nstandoff = 14\n")
    cell = load_cell(f)
    assert cell.tool.tcp_xyz == (0.0, 0.0, 164.0) and cell.tool.face_xyz == base.tool.face_xyz
    f.write_text("[tool]\ntcp_xyz = [0, 0, 175]\n")
    cell = load_cell(f)
    assert cell.tool.tcp_xyz == (0.0, 0.0, 175.0) and cell.tool.face_xyz == (0.0, 0.0, 165.0)
    half = float(np.sqrt(0.5))
    f.write_text(f"[tool]\nface_xyz = [10, 0, 100]\ntcp_quat = [{half}, 0, {half}, 0]\n")   # z turned to +x
    cell = load_cell(f)
    np.testing.assert_allclose(cell.tool.tcp_xyz, (20.0, 0.0, 100.0), atol=1e-9)
    f.write_text("[tool]\nface_xyz = [0, 0, 150]\ntcp_xyz = [0, 0, 170]\n")
    with pytest.raises(NdiError) as e:
        load_cell(f)
    assert "[tool] tcp_xyz" in str(e.value) and "standoff" in str(e.value) and "face_xyz" in str(e.value)


@pytest.mark.parametrize(
    "text, words",
    [
        ("[probe]\nwidth = 3\n", "unknown key [probe] width"),
        ("[prob]\nscan_width = 3\n", "unknown section [prob]"),
        ('[probe]\nscan_width = "wide"\n', "[probe] scan_width must be a number"),
        ("[motion]\nhome_deg = [0, 0]\n", "[motion] home_deg must be a list of 6 numbers"),
        ("[speeds]\nscan = -5\n", "[speeds] scan must be a finite number in (0, 1000]"),
        ("[probe\n", "not valid TOML"),
    ],
)
def test_cell_errors_name_the_key(tmp_path, text, words):
    f = tmp_path / "cell.toml"
    f.write_text(text)
    with pytest.raises(NdiError) as e:
        load_cell(f)
    assert words in str(e.value)


def test_quaternion_helpers_roundtrip():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    r = quat_to_matrix(q)
    assert np.allclose(np.einsum("nij,nkj->nik", r, r), np.eye(3), atol=1e-12)
    assert np.allclose(matrix_to_quat(r), q, atol=1e-10)
    f = frames_from_x_z(rng.normal(size=(50, 3)), rng.normal(size=(50, 3)))
    assert np.allclose(np.linalg.det(f), 1.0)


def test_cli_help_and_user_error_exit_code(tmp_path):
    out = subprocess.run([sys.executable, "-m", "ndi_studio", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "ndi-studio" in out.stdout
    f = tmp_path / "cell.toml"
    f.write_text("[probe]\nwidth = 3\n")
    bad = tmp_path / "nope.json"
    r = subprocess.run(
        [sys.executable, "-m", "ndi_studio", "evaluate", str(tmp_path / "none.ply"), str(bad)],
        capture_output=True, text=True,
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "error" in r.stderr


@pytest.mark.parametrize("case", ["small_int", "wide_int", "float", "huge_int", "empty"])
def test_unique_rows_matches_numpy(case):
    rng = np.random.default_rng(3)
    a = {"small_int": rng.integers(-4, 4, (500, 3)),
         "wide_int": rng.integers(0, 10**6, (2000, 2)),
         "float": rng.normal(size=(800, 3)).round(1),
         "huge_int": rng.integers(-2**62, 2**62, (50, 2)),  # too wide to pack: the lexsort path
         "empty": np.zeros((0, 2), dtype=np.int64)}[case]
    want = np.unique(a, axis=0, return_index=True, return_inverse=True, return_counts=True)
    got = unique_rows(a, return_index=True, return_inverse=True, return_counts=True)
    for w, g in zip(want, got):
        assert np.array_equal(np.reshape(w, np.shape(g)), g)
    assert np.array_equal(unique_rows(a), want[0])


def test_a_signal_waits_for_the_worker_threads_before_it_raises():
    """The command line's handler lets native worker threads (SciPy's cKDTree workers)
    finish before the exception unwinds the arrays they write into."""
    import signal
    import threading
    import time

    from ndi_studio.interrupts import handler
    from ndi_studio.transaction import Interrupted

    done = []
    worker = threading.Thread(target=lambda: (time.sleep(0.3), done.append(1)))
    worker.start()
    with pytest.raises(Interrupted):
        handler(signal.SIGTERM, None)
    assert done == [1] and not worker.is_alive()
    with pytest.raises(KeyboardInterrupt):
        handler(signal.SIGINT, None)
