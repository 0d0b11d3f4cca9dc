"""The nightly batch: bad parts fail alone, re-runs skip what is done, the dask path
gives the same bytes as the local one; inbox and manifest errors. (Kills, timeouts and
two batches on one folder: test_batch_kills.py.)"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest

from ndi_studio.cli import main
from tests.helpers.built import PLATE_SCAN, STIFFENER_SCAN

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow

CONTRACT = ("plan.json", "trajectory.csv", "segments/segments.json", "mesh.ply")


def _bytes(folder: Path) -> dict[str, bytes]:
    names = list(CONTRACT) + [str(p.relative_to(folder)) for p in sorted((folder / "rapid").glob("*.mod"))]
    return {n: (folder / n).read_bytes() for n in names}


def _inbox_of(inbox: Path, tmp_path: Path, name: str) -> Path:
    """An inbox holding only the scan ``name`` of the module's inbox."""
    one = tmp_path / "one"
    one.mkdir()
    (one / f"{name}.ply").write_bytes((inbox / f"{name}.ply").read_bytes())
    return one


@pytest.fixture(scope="module")
def inbox(built, tmp_path_factory):
    """Two good scans, a cut-off copy, and the plate moved 900 mm out of reach."""
    d = tmp_path_factory.mktemp("inbox")
    for name, build in (("plate", PLATE_SCAN), ("stiffener", STIFFENER_SCAN)):
        shutil.copyfile(built(*build) / f"{name}.ply", d / f"{name}.ply")
    raw = (d / "plate.ply").read_bytes()
    (d / "cut.ply").write_bytes(raw[: int(0.7 * len(raw))])
    pc = o3d.io.read_point_cloud(str(d / "plate.ply"))
    pc.points = o3d.utility.Vector3dVector(np.asarray(pc.points) + [900.0, 0.0, 0.0])
    o3d.io.write_point_cloud(str(d / "far.ply"), pc)
    return d


@pytest.fixture(scope="module")
def night(inbox, tmp_path_factory):
    out = tmp_path_factory.mktemp("night") / "out"
    assert main(["batch", str(inbox), "--out", str(out), "--jobs", "2", "--timeout", "600"]) == 3
    return out


def test_bad_parts_fail_alone_and_are_named(night, capsys):
    doc = json.loads((night / "summary.json").read_text())
    rows = {r["name"]: r for r in doc["parts"]}
    assert [r["name"] for r in doc["parts"]] == ["cut", "far", "plate", "stiffener"]
    assert rows["plate"]["status"] == rows["stiffener"]["status"] == "ok"
    assert rows["plate"]["coverage"] > 0.98 and rows["plate"]["rapid"]
    for name in ("plate", "stiffener"):
        folder = night / name
        assert (folder / "plan.json").is_file() and list((folder / "rapid").glob("*.mod"))
        assert (folder / "log.txt").is_file() and json.loads((folder / "batch.json").read_text())["status"] == "ok"
    assert rows["cut"]["status"] == "failed" and "truncated" in rows["cut"]["reason"]
    assert rows["far"]["status"] == "failed" and "no RAPID" in rows["far"]["reason"]
    assert rows["far"]["suggested_placement"]            # the refused part says where to put it
    assert not (night / "cut").exists() and (night / "cut.failed" / "failed_run.json").is_file()
    html = (night / "summary.html").read_text()
    assert "plate/report.html" in html and "truncated" in html
    assert doc["ok"] == 2 and doc["failed"] == 2


def test_a_rerun_skips_what_is_done_and_retries_on_request(inbox, night, capsys):
    before = {n: _bytes(night / n) for n in ("plate", "stiffener")}
    t0 = time.perf_counter()
    assert main(["batch", str(inbox), "--out", str(night), "--jobs", "2"]) == 3
    assert time.perf_counter() - t0 < 30
    rows = {r["name"]: r for r in json.loads((night / "summary.json").read_text())["parts"]}
    assert rows["plate"]["status"] == rows["stiffener"]["status"] == "skipped"
    assert rows["plate"]["coverage"] > 0.98                  # the kept result's figures
    assert "unchanged since it failed" in rows["cut"]["reason"]
    assert rows["far"]["suggested_placement"]        # an unchanged failure still says where to put the part
    assert {n: _bytes(night / n) for n in ("plate", "stiffener")} == before
    capsys.readouterr()
    # a changed scan is planned again; --retry-failed runs the failures again
    assert main(["batch", str(inbox), "--out", str(night), "--jobs", "2", "--retry-failed"]) == 3
    rows = {r["name"]: r for r in json.loads((night / "summary.json").read_text())["parts"]}
    assert "unchanged since" not in rows["cut"]["reason"] and rows["plate"]["status"] == "skipped"


def test_the_dask_path_gives_the_same_bytes(inbox, night, tmp_path):
    pytest.importorskip("distributed")
    one = _inbox_of(inbox, tmp_path, "stiffener")
    out = tmp_path / "dask"
    assert main(["batch", str(one), "--out", str(out), "--scheduler", "local:1"]) == 0
    assert _bytes(out / "stiffener") == _bytes(night / "stiffener")


def test_inbox_and_manifest_errors_are_clear(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["batch", str(tmp_path / "empty"), "--out", str(tmp_path / "o")]) == 2
    assert "holds no scan" in capsys.readouterr().err
    m = tmp_path / "batch.toml"
    m.write_text('[[part]]\nname = "<script>"\nscan = "x.ply"\n')
    assert main(["batch", str(m), "--out", str(tmp_path / "o")]) == 2
    assert "cannot name an output folder" in capsys.readouterr().err
    m.write_text('[[part]]\nname = "p1"\nscan = "<script>alert(1)</script>.ply"\n')
    assert main(["batch", str(m), "--out", str(tmp_path / "o")]) == 3
    html = (tmp_path / "o" / "summary.html").read_text()
    assert "<script>" not in html and "&lt;script&gt;" in html


def test_a_manifest_part_may_name_its_true_surface(tmp_path):
    from ndi_studio.batch.inbox import read_inbox
    from ndi_studio.batch.part import part_key
    from ndi_studio.config import CellConfig
    from ndi_studio.errors import NdiError

    (tmp_path / "cad").mkdir()
    (tmp_path / "cad" / "p1.ply").write_bytes(b"ply\n")
    m = tmp_path / "batch.toml"
    m.write_text('[[part]]\nname = "p1"\nscan = "p1.ply"\ntruth = "cad/p1.ply"\n')
    (spec,) = read_inbox(m)
    assert spec.options["truth"] == str((tmp_path / "cad" / "p1.ply").resolve())
    key = part_key("0" * 64, spec.options, CellConfig())
    (tmp_path / "cad" / "p1.ply").write_bytes(b"ply\nother\n")          # a new true surface: the part is redone
    assert part_key("0" * 64, spec.options, CellConfig()) != key
    m.write_text('[[part]]\nname = "p1"\nscan = "p1.ply"\ntruth = "cad/none.ply"\n')
    with pytest.raises(NdiError, match="truth 'cad/none.ply' is not a mesh file"):
        read_inbox(m)


def test_parts_rapid_would_take_for_one_module_are_refused(tmp_path, capsys):
    inbox = tmp_path / "inbox"
    inbox.mkdir()
    for name in ("part", "PART"):                        # RAPID names ignore case
        (inbox / f"{name}.ply").write_text("ply\n")
    assert main(["batch", str(inbox), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "same RAPID module name" in err and "'PART'" in err and "'part'" in err
    assert not (tmp_path / "o").exists()
    m = tmp_path / "batch.toml"                           # - becomes _ in a RAPID name
    m.write_text('[[part]]\nname = "plate-1"\nscan = "inbox/part.ply"\n'
                 '[[part]]\nname = "plate_1"\nscan = "inbox/PART.ply"\n')
    assert main(["batch", str(m), "--out", str(tmp_path / "o")]) == 2
    assert "same RAPID module name plate_1" in capsys.readouterr().err


def test_a_part_s_program_is_named_after_the_part(tmp_path):
    # two scans of one stem in a manifest, named apart: their programs are named apart too
    from ndi_studio.batch.inbox import read_inbox
    from ndi_studio.batch.part import make_task
    from ndi_studio.config import load_cell

    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "part.ply").write_text("ply\n")
    m = tmp_path / "batch.toml"
    m.write_text('[[part]]\nname = "left"\nscan = "a/part.ply"\n[[part]]\nname = "right"\nscan = "b/part.ply"\n')
    tasks = [make_task(s, tmp_path / "o", load_cell(None), {}) for s in read_inbox(m)]
    assert [t["options"]["name"] for t in tasks] == ["left", "right"]
