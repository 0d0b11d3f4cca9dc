"""The nightly batch stopped on the way: a killed batch (its group, or the batch alone)
leaves no half-written part folder and the next run finishes; a part's timeout stops
it and cleans up, even when it has to be killed; two batches on one folder never mix;
every inbox entry is accounted for. (The four-part night itself: test_batch.py.)"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ndi_studio.cli import main
from tests.helpers.built import PLATE_SCAN

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow


def _cli(*args):
    return subprocess.Popen([sys.executable, "-m", "ndi_studio", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


@pytest.fixture(scope="module")
def inbox(built):
    """The sample plate scanned at 2 mm, plate.ply (read only: tests copy it)."""
    return built(*PLATE_SCAN)


def _inbox_of(inbox: Path, tmp_path: Path, name: str) -> Path:
    """An inbox holding only the scan ``name`` of the module's inbox."""
    one = tmp_path / "one"
    one.mkdir()
    (one / f"{name}.ply").write_bytes((inbox / f"{name}.ply").read_bytes())
    return one


def test_a_killed_batch_leaves_no_half_written_part_and_the_next_run_finishes(inbox, tmp_path):
    one = _inbox_of(inbox, tmp_path, "plate")
    out = tmp_path / "out"
    p = _cli("batch", one, "--out", out, "--jobs", "1")
    t0 = time.monotonic()
    while not list(out.glob(".plate.staging.*")) if out.exists() else True:
        assert p.poll() is None, p.stderr.read()
        assert time.monotonic() - t0 < 120
        time.sleep(0.1)
    time.sleep(2.0)
    os.killpg(p.pid, signal.SIGKILL)                       # the batch and its part process
    p.wait(timeout=30)
    assert not (out / "plate").exists()                    # never a half-written part folder
    assert main(["batch", str(one), "--out", str(out), "--jobs", "1"]) == 0
    assert (out / "plate" / "plan.json").is_file() and not list(out.glob(".plate.*"))


def _children_of_batch(pid: int) -> list[int]:
    """Part processes started by the batch ``pid`` (their task file lies in ndi-part-<pid>-…)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmd = (d / "cmdline").read_bytes().decode(errors="replace")
            except OSError:
                continue
            if "ndi_studio.batch.child" in cmd and f"ndi-part-{pid}-" in cmd:
                out.append(int(d.name))
    return out


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc (Linux)")
def test_a_batch_killed_outright_takes_its_part_with_it(inbox, tmp_path):
    """kill -9 of the batch alone (not its group): the part process stops, removes its
    staging and temporary folders, and an immediate re-run plans the part. (The part is
    scanned finer than the module's, so the kill lands while it runs; should it still
    finish first, its batch's temporary folder is the next batch's to sweep.)"""
    import tempfile

    one = tmp_path / "one"
    one.mkdir()
    assert main(["sample", "plate", "--out", str(one / "plate.ply"), "--spacing", "1.0"]) == 0
    out = tmp_path / "out"
    p = _cli("batch", one, "--out", out, "--jobs", "1")
    t0 = time.monotonic()
    while not _children_of_batch(p.pid) or not list(out.glob(".plate.staging.*")):
        assert p.poll() is None, p.stderr.read()
        assert time.monotonic() - t0 < 120
        time.sleep(0.1)
    os.kill(p.pid, signal.SIGKILL)                         # the batch only
    p.wait(timeout=30)
    t0 = time.monotonic()
    left = lambda: _children_of_batch(p.pid) or list(Path(tempfile.gettempdir()).glob(f"ndi-part-{p.pid}-*"))  # noqa
    while left() and time.monotonic() - t0 < 60:     # the part process stops and cleans up by itself
        time.sleep(0.2)
    assert not _children_of_batch(p.pid), "the part process outlived its batch"
    left = list(Path(tempfile.gettempdir()).glob(f"ndi-part-{p.pid}-*"))
    # only a part that finished before the kill (its row written) leaves its folder
    assert all((d / "row.json").is_file() for d in left), [sorted(x.name for x in d.iterdir()) for d in left]
    assert not list(out.glob(".plate.staging.*"))
    assert main(["batch", str(one), "--out", str(out), "--jobs", "1"]) == 0
    assert not list(Path(tempfile.gettempdir()).glob(f"ndi-part-{p.pid}-*"))      # swept by the re-run


def test_every_inbox_entry_is_accounted_for(inbox, tmp_path, capsys):
    """A folder named like a scan, a link to a device, a link to nothing: failed parts
    with their reasons; other files: listed as ignored. Exit 3 (some parts failed)."""
    d = tmp_path / "inbox"
    d.mkdir()
    (d / "plate.ply").write_bytes((inbox / "plate.ply").read_bytes())
    (d / "box.ply").mkdir()
    (d / "zero.ply").symlink_to("/dev/zero")
    (d / "gone.ply").symlink_to(d / "nothing-here.ply")
    (d / "notes.txt").write_text("scanned on Monday\n")
    out = tmp_path / "out"
    assert main(["batch", str(d), "--out", str(out), "--jobs", "1"]) == 3
    doc = json.loads((out / "summary.json").read_text())
    rows = {r["name"]: r for r in doc["parts"]}
    assert rows["plate"]["status"] == "ok"
    assert "is a folder" in rows["box"]["reason"] and "not a regular file" in rows["zero"]["reason"]
    assert "leads nowhere" in rows["gone"]["reason"]
    assert doc["ignored"] == [{"entry": "notes.txt", "reason": doc["ignored"][0]["reason"]}]
    assert "not a scan format (.txt)" in doc["ignored"][0]["reason"]
    assert "notes.txt: ignored" in capsys.readouterr().out


def test_a_timeout_stops_the_part_and_cleans_up(inbox, tmp_path):
    one = _inbox_of(inbox, tmp_path, "plate")
    out = tmp_path / "out"
    assert main(["batch", str(one), "--out", str(out), "--jobs", "1", "--timeout", "4"]) == 3
    (row,) = json.loads((out / "summary.json").read_text())["parts"]
    assert row["status"] == "failed" and row["reason"].startswith("timeout")
    assert not (out / "plate").exists() and not list(out.glob(".plate.staging.*"))


def test_two_batches_on_one_folder_never_mix(inbox, tmp_path):
    one = _inbox_of(inbox, tmp_path, "plate")
    out = tmp_path / "out"
    p = _cli("batch", one, "--out", out, "--jobs", "1")
    t0 = time.monotonic()
    while not (out.exists() and list(out.glob(".plate.lock"))):
        assert p.poll() is None, p.stderr.read()
        assert time.monotonic() - t0 < 120
        time.sleep(0.05)
    assert main(["batch", str(one), "--out", str(out), "--jobs", "1", "--retry-failed"]) == 3
    rows = json.loads((out / "summary.json").read_text())["parts"]
    assert "another ndi-studio run is writing" in rows[0]["reason"]
    assert p.wait(timeout=300) == 0, p.stderr.read()
    assert json.loads((out / "plate" / "batch.json").read_text())["status"] == "ok"


def test_a_part_killed_after_its_timeout_leaves_no_staging_folder_or_lock(inbox, tmp_path, monkeypatch):
    # a part that does not stop within the grace period is killed outright (SIGKILL):
    # its own transaction cannot clean up, the batch removes its staging folder and lock
    import ndi_studio.batch.part as part

    monkeypatch.setattr(part, "GRACE_S", 0.0)            # killed at once after the SIGTERM
    one = _inbox_of(inbox, tmp_path, "plate")
    out = tmp_path / "out"
    assert main(["batch", str(one), "--out", str(out), "--jobs", "1", "--timeout", "6"]) == 3
    (row,) = json.loads((out / "summary.json").read_text())["parts"]
    assert row["status"] == "failed" and row["reason"].startswith("timeout")
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".plate.")) == []
    assert not (out / "plate").exists()
