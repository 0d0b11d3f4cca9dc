"""Saving and opening a technician's session (:mod:`ndi_studio.gui.session_store`).

One session on the sample plate (2 mm scan spacing: small and fast) is taken through
scan, mesh, segment, plan with four picked corners and the primary edges picked in
the view (the plate's two short sides: along v2), refine, and the robot check drawn at
one target; it is saved once and opened once for the module. Opening restores the
segments, the decisions, the plans (byte for byte), the figures and the robot check; saving is
deterministic and one transaction; a damaged save is refused with a clear message.
Units mm, robot base frame.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from ndi_studio.errors import NdiError
from ndi_studio.gui import session_store
from ndi_studio.gui.session import Session
from ndi_studio.gui.session_store import SESSION_FILE, open_session, save_session
from ndi_studio.planio import dumps_plan, write_plan

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow

PLATE_LO = np.array([220.0, -90.0, 40.0])   # the sample plate's box, mm (ndi-studio sample plate)
PLATE_HI = np.array([480.0, 90.0, 40.0])


@pytest.fixture(scope="module")
def refined(plate, tmp_path_factory) -> Session:
    """Scan, mesh, segment; four corners and the two short sides picked as primary
    edges; plan; refine; the robot check, drawn at target 7 (tests must not change it)."""
    s = Session(out_dir=tmp_path_factory.mktemp("out"))
    for step, kw in (("scan", {"path": plate, "hand_eye": np.eye(4)}), ("mesh", {}), ("segment", {})):
        assert s.run(step, **kw).ok, s.log[-1].line()
    sid = s.segments[0].id
    d = 25.0 * (1 - np.sqrt(0.5)) + 3.0   # 3 mm inside the middle of each 25 mm corner radius
    for x, y in ((PLATE_LO[0] + d, PLATE_LO[1] + d), (PLATE_HI[0] - d, PLATE_LO[1] + d),
                 (PLATE_HI[0] - d, PLATE_HI[1] - d), (PLATE_LO[0] + d, PLATE_HI[1] - d)):
        hit = s.pick([x, y, 200.0], [0, 0, -1])
        assert hit is not None
        s.add_corner(*hit)
    for x in (PLATE_LO[0] + 1.0, PLATE_HI[0] - 1.0):                # the middles of the short sides
        s.decide("pick_edge", sid, [x, 0.0, 40.0])
    assert s.decisions.directions == {sid: "v2"} and len(s.decisions.edge_picks[sid]) == 2
    for step in ("plan", "refine", "robot"):
        r = s.run(step)
        assert r.ok, r.error
    s.robot_at(7)
    assert s.refined and s.plan.segments[0].diagnostics["direction"]["mode"] == "v2"
    return s


@pytest.fixture(scope="module")
def saved(refined, tmp_path_factory) -> Path:
    return save_session(refined, tmp_path_factory.mktemp("saved") / "plate_session")


@pytest.fixture(scope="module")
def reopened(saved) -> Session:
    return open_session(saved)


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_the_saved_folder_holds_inputs_parameters_decisions_and_results(refined, saved, plate):
    doc = json.loads((saved / SESSION_FILE).read_text())
    assert doc["schema"] == "ndi-studio/session@1"
    assert (saved / "inputs" / "plate.ply").read_bytes() == plate.read_bytes()
    assert doc["scan"]["file"] == "inputs/plate.ply" and doc["inputs"][0]["role"] == "scan"
    assert doc["options"]["hand_eye"] == {"matrix": np.eye(4).tolist()}
    assert doc["step_args"]["scan"] == {"path": "inputs/plate.ply", "hand_eye": np.eye(4).tolist()}
    assert doc["cell"]["source"] == "builtin"
    assert doc["results"] == {"scan": True, "mesh": True, "segment": True, "plan": True, "refine": True,
                              "robot": True}
    assert doc["decisions"]["edge_picks"] and doc["decisions"]["primary_edges"] == {"0": "v2"}
    assert doc["decisions"] == refined.decisions.to_dict() and doc["refined"] is True
    assert str(plate.parent) not in (saved / SESSION_FILE).read_text()     # no absolute input path
    for name in ("plan_planned.json", "plan.json", "figures.json", "refine_report.json", "robot_preview.json"):
        assert (saved / "results" / name).is_file()
    assert json.loads((saved / "results" / "figures.json").read_text()) == refined.figures


def test_open_restores_the_session(refined, reopened, saved, tmp_path):
    s = reopened
    assert len(s.segments) == len(refined.segments)
    assert s.decisions.to_dict() == refined.decisions.to_dict()
    assert s.refined and s.scan_path == saved / "inputs" / "plate.ply"
    assert write_plan(s.plan, tmp_path / "plan.json").read_bytes() == (saved / "results" / "plan.json").read_bytes()
    assert dumps_plan(s.planned_plan).encode() == (saved / "results" / "plan_planned.json").read_bytes()
    assert s.figures == refined.figures
    assert s.refine_report == json.loads((saved / "results" / "refine_report.json").read_text())
    assert not [e for e in s.log if e.level != "info"], [e.line() for e in s.log]
    assert [r.step for r in s.results] == ["scan", "mesh", "segment", "plan", "refine", "robot"]
    assert s.preview is not None and s.preview.to_dict() == refined.preview.to_dict() and s.robot_index == 7
    assert {layer.name for layer in s.layers()} >= {"segments", "corners", "edge_picks", "robot"}


def test_saving_twice_gives_byte_identical_files(refined, reopened, saved, tmp_path):
    first = _files(saved)
    assert _files(save_session(refined, tmp_path / "again")) == first
    assert _files(save_session(reopened, tmp_path / "reopened")) == first   # the opened session saves the same
    save_session(refined, saved)                                           # over the previous save
    assert _files(saved) == first
    assert sorted(p.name for p in saved.parent.iterdir()) == ["plate_session"]   # no staging, lock or .failed


def _copy(saved: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(saved, tmp_path / "copy"))


def test_a_changed_scan_is_refused(saved, tmp_path):
    folder = _copy(saved, tmp_path)
    scan = folder / "inputs" / "plate.ply"
    data = bytearray(scan.read_bytes())
    data[-10] ^= 0x01
    scan.write_bytes(bytes(data))
    with pytest.raises(NdiError, match=r"scan file .*plate\.ply was changed") as e:
        open_session(folder)
    assert "sha256" in str(e.value)
    scan.unlink()
    with pytest.raises(NdiError, match=r"scan file .*plate\.ply is missing"):
        open_session(folder)


def test_a_damaged_or_foreign_folder_is_refused(saved, tmp_path):
    with pytest.raises(NdiError, match="no saved session"):
        open_session(tmp_path / "nowhere")
    with pytest.raises(NdiError, match="holds no session.json"):
        open_session(tmp_path)
    folder = _copy(saved, tmp_path)
    text = (folder / SESSION_FILE).read_text()
    (folder / SESSION_FILE).write_text(text[: len(text) // 2])
    with pytest.raises(NdiError, match="corrupt"):
        open_session(folder)
    doc = json.loads(text)
    (folder / SESSION_FILE).write_text(json.dumps(dict(doc, schema="ndi-studio/session@9")))
    with pytest.raises(NdiError, match="unknown session schema") as e:
        open_session(folder)
    assert "NDI Studio that saved it" in str(e.value)
    (folder / SESSION_FILE).write_text(json.dumps(dict(doc, scan=dict(doc["scan"], file="../plate.ply"))))
    with pytest.raises(NdiError, match="not a name inside the folder"):
        open_session(folder)


def test_a_step_that_fails_on_opening_is_named(saved, tmp_path):
    folder = _copy(saved, tmp_path)
    doc = json.loads((folder / SESSION_FILE).read_text())
    (folder / SESSION_FILE).write_text(json.dumps(dict(doc, step_args=dict(doc["step_args"], mesh={"roi": "1,2,3"}))))
    with pytest.raises(NdiError, match="failed at the mesh step"):
        open_session(folder)
    segs = [dict(r, area_mm2=r["area_mm2"] * 2) for r in doc["segments"]]
    (folder / SESSION_FILE).write_text(json.dumps(dict(doc, segments=segs)))
    with pytest.raises(NdiError, match="failed at the segment step: the segmentation came out"):
        open_session(folder)
    (folder / SESSION_FILE).write_text(json.dumps(doc))
    plan = json.loads((folder / "results" / "plan_planned.json").read_text())
    plan["segments"][0]["id"] = 7
    (folder / "results" / "plan_planned.json").write_text(json.dumps(plan))
    with pytest.raises(NdiError, match=r"failed at the plan step: .*segment\(s\) \[7\]"):
        open_session(folder)


def test_a_save_under_a_file_fails_and_leaves_nothing(refined, tmp_path):
    (tmp_path / "notes.txt").write_text("a file\n")
    (tmp_path / "export").mkdir()
    (tmp_path / "export" / "plan.json").write_text("{}\n")          # an export: a save would replace it
    before = _files(tmp_path)
    with pytest.raises(NdiError, match="is a file"):
        save_session(refined, tmp_path / "notes.txt" / "session")
    with pytest.raises(NdiError, match="is a file"):
        save_session(refined, tmp_path / "notes.txt")
    with pytest.raises(NdiError, match="holds files but no saved session"):
        save_session(refined, tmp_path / "export")
    assert _files(tmp_path) == before and sorted(p.name for p in tmp_path.iterdir()) == ["export", "notes.txt"]


def test_a_failed_save_keeps_the_previous_one(refined, saved, tmp_path, monkeypatch):
    folder = _copy(saved, tmp_path)
    before = _files(folder)
    real = session_store.write_text

    def full_disk(path, text, *a, **k):
        if Path(path).name == SESSION_FILE:
            raise OSError(28, "No space left on device")
        return real(path, text, *a, **k)

    monkeypatch.setattr(session_store, "write_text", full_disk)
    with pytest.raises(NdiError, match="No space left on device") as e:
        save_session(refined, folder)
    assert "previous save is kept" in str(e.value)
    assert _files(folder) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["copy"]


def test_hand_eye_and_cell_files_are_copied(plate, tmp_path):
    he = tmp_path / "calib" / "my_hand_eye.json"
    he.parent.mkdir()
    he.write_text(json.dumps({"schema": "ndi-studio/hand_eye@1", "T_base_camera": np.eye(4).tolist(), "units": "mm"}))
    cell = tmp_path / "my_cell.toml"
    cell.write_text("[speeds]\nscan = 40.0\n")
    s = Session(cell_path=cell, out_dir=tmp_path / "out")
    assert s.run("scan", path=plate, hand_eye=str(he)).ok, s.log[-1].line()
    folder = save_session(s, tmp_path / "saved")
    doc = json.loads((folder / SESSION_FILE).read_text())
    assert doc["cell"]["source"] == "file" and (folder / "inputs" / "cell.toml").read_bytes() == cell.read_bytes()
    assert doc["options"]["hand_eye"] == {"file": "inputs/hand_eye.json"}
    assert doc["step_args"]["scan"]["hand_eye"] == "inputs/hand_eye.json"
    assert sorted(i["role"] for i in doc["inputs"]) == ["cell", "hand_eye", "scan"]
    back = open_session(folder, out_dir=tmp_path / "out2")
    assert back.base_cell == s.base_cell and back.base_cell.speeds.scan == 40.0
    assert back.cell_path == folder / "inputs" / "cell.toml" and back.out_dir == tmp_path / "out2"
    assert back.scan.frame_source == str(folder / "inputs" / "hand_eye.json") == back.options.hand_eye
    assert back.part is None and back.plan is None
    assert np.array_equal(back.scan.points, s.scan.points)
    again, first = _files(save_session(back, tmp_path / "again")), _files(folder)
    a, b = json.loads(again.pop(SESSION_FILE)), json.loads(first.pop(SESSION_FILE))
    assert again == first                           # the inputs, byte for byte
    assert a.pop("out_dir") == str(tmp_path / "out2") and b.pop("out_dir") == str(tmp_path / "out")
    assert a == b
