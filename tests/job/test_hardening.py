"""No partial program, no lost result: the output transaction (lock, staging, swap,
OUT.failed/), signals and kills, truncated and unwritable files, exit codes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest

from ndi_studio.atomic import write_with
from ndi_studio.cli import main
from ndi_studio.errors import NdiError
from ndi_studio.scan.importer import load_scan
from ndi_studio.transaction import _Lock, failed_folder, output_folder

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow

PLAN_FLAGS = ("--no-picture", "--mesh-spacing", "2")
#: files that hold the run's timings or date (report.json, report.html): the rest is byte-identical
DATED = ("report.json", "report.html")


def _cli(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "ndi_studio", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if ".staging." in p.name or ".old." in p.name
                  or p.name.endswith(".lock") or ".tmp" in p.name)


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """A plate scan, a cut-off copy of it, and one good plan run in ``good/``."""
    d = tmp_path_factory.mktemp("tx")
    p = _cli("sample", "plate", "--out", d / "scan.ply", "--spacing", "2.0")
    assert p.wait(timeout=300) == 0, p.stderr.read()
    raw = (d / "scan.ply").read_bytes()
    (d / "cut.ply").write_bytes(raw[: int(0.8 * len(raw))])
    assert main(["plan", str(d / "scan.ply"), "--out", str(d / "good"), *PLAN_FLAGS]) == 0
    return d


def test_a_failed_rerun_keeps_the_previous_result(done, capsys):
    d, out = done, done / "good"
    before = _tree(out)
    assert "rapid/scan.mod" in before and "plan.json" in before
    assert main(["plan", str(d / "cut.ply"), "--out", str(out), *PLAN_FLAGS]) == 2
    err = capsys.readouterr().err
    assert "truncated" in err and "80 %" in err and "previous result" in err and "Traceback" not in err
    assert _tree(out) == before
    rep = json.loads((failed_folder(out) / "failed_run.json").read_text())
    assert rep["command"] == "plan" and "truncated" in rep["error"] and rep["kind"] == "user error"
    assert _leftovers(d) == []
    # a later good run replaces the result and clears the stale failure report
    assert main(["plan", str(d / "scan.ply"), "--out", str(out), *PLAN_FLAGS]) == 0
    after = _tree(out)
    assert not failed_folder(out).exists() and after.keys() == before.keys()
    # deterministic: the same bytes (report.json holds the run's timings)
    assert {k: v for k, v in after.items() if k not in DATED} == {k: v for k, v in before.items()
                                                                      if k not in DATED}


def test_a_second_run_on_the_same_folder_is_refused(done, capsys):
    out = done / "good"
    before = _tree(out)
    lock = _Lock(done / ".good.lock", out, "plan")   # another run holds it
    try:
        assert main(["plan", str(done / "scan.ply"), "--out", str(out), *PLAN_FLAGS]) == 2
    finally:
        lock.release()
    err = capsys.readouterr().err
    assert "another ndi-studio run is writing" in err and f"pid {os.getpid()}" in err
    assert _tree(out) == before


def _wait_for(parent: Path, name: str, proc, moment: str | None, timeout=120.0) -> None:
    """Until the run's staging folder exists (``moment`` None: then 0.5 s into the
    job) or holds the file ``moment`` (mesh.ply: meshed, planning under way)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        st = list(parent.glob(f".{name}.staging.*"))
        if st and (moment is None or (st[0] / moment).exists()):
            time.sleep(0.5 if moment is None else 0.2)
            return
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.05)
    raise AssertionError(f"the run never reached {moment or 'staging'}")


MOMENTS = [None, "mesh.ply"]   # at the start; after meshing, while it plans


@pytest.mark.parametrize("moment", MOMENTS)
@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_ctrl_c_and_sigterm_stop_cleanly(done, sig, code, word, moment):
    out = done / "good"
    for attempt in range(3):
        before = _tree(out)
        p = _cli("plan", done / "scan.ply", "--out", out, *PLAN_FLAGS)
        _wait_for(done, "good", p, moment)
        p.send_signal(sig)
        rc = p.wait(timeout=120)
        err = p.stderr.read()
        if rc == 0 and attempt < 2:     # the small job finished before the signal landed (a loaded machine): again
            continue
        assert rc == code and word in err and "Traceback" not in err, err
        assert _tree(out) == before and _leftovers(done) == [] and not failed_folder(out).exists()
        return


@pytest.mark.parametrize("moment", MOMENTS)
def test_kill_9_leaves_the_result_and_the_next_run_cleans_up(done, capsys, moment):
    out = done / "good"
    for attempt in range(3):
        before = _tree(out)
        p = _cli("plan", done / "scan.ply", "--out", out, *PLAN_FLAGS)
        _wait_for(done, "good", p, moment)
        p.kill()
        if p.wait(timeout=60) != 0 or attempt == 2:   # 0: the small job finished before the kill landed: again
            break
    assert _tree(out) == before
    assert any(".staging." in n for n in _leftovers(done))       # what a kill leaves …
    assert main(["plan", str(done / "cut.ply"), "--out", str(out), *PLAN_FLAGS]) == 2
    capsys.readouterr()
    assert _leftovers(done) == [] and _tree(out) == before        # … the next run removes


def test_a_swap_cut_between_its_renames_is_put_back(tmp_path):
    out = tmp_path / "res"
    with output_folder(out, "test") as st:
        (st / "plan.json").write_text("{}")
    os.rename(out, tmp_path / ".res.old.1.ab")                   # as if killed mid-swap
    with pytest.raises(NdiError):
        with output_folder(out, "test"):
            raise NdiError("boom")
    assert (out / "plan.json").read_text() == "{}" and _leftovers(tmp_path) == []


def test_folders_that_cannot_take_the_result(tmp_path, capsys):
    foreign = tmp_path / "docs"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    (tmp_path / "afile").write_text("x")
    mesh = o3d.geometry.TriangleMesh.create_box(50, 50, 2)
    o3d.io.write_triangle_mesh(str(tmp_path / "box.ply"), mesh)
    capsys.readouterr()
    for out, words in ((foreign, "did not write"), (tmp_path / "afile", "not a folder"),
                       (tmp_path / "afile" / "sub", "cannot")):
        assert main(["segment", str(tmp_path / "box.ply"), "--out", str(out), "--units", "mm"]) == 2
        err = capsys.readouterr().err
        assert words in err and "Traceback" not in err, err
    assert (foreign / "notes.txt").read_text() == "mine" and sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]


def test_a_read_only_disk_is_a_clear_error(tmp_path, capsys, monkeypatch):
    """The file system says EROFS (a read-only mount; as root, permissions alone never
    refuse): exit 2, the reason and what to do, nothing written."""
    import errno

    import ndi_studio.transaction as tx

    mesh = o3d.geometry.TriangleMesh.create_box(50, 50, 2)
    o3d.io.write_triangle_mesh(str(tmp_path / "box.ply"), mesh)
    real_open = os.open

    def ro_open(path, flags, *a, **k):
        if str(path).startswith(str(tmp_path / "ro")) and flags & os.O_CREAT:
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real_open(path, flags, *a, **k)

    (tmp_path / "ro").mkdir()
    monkeypatch.setattr(tx.os, "open", ro_open)
    assert main(["segment", str(tmp_path / "box.ply"), "--out", str(tmp_path / "ro" / "segs"), "--units", "mm"]) == 2
    err = capsys.readouterr().err
    assert "Read-only file system" in err and "read-only: give --out on a writable disk" in err
    assert list((tmp_path / "ro").iterdir()) == []


@pytest.mark.parametrize("ascii_", [False, True])
def test_a_cut_off_ply_is_refused_not_planned_in_part(tmp_path, ascii_):
    pts = np.random.default_rng(0).uniform(0, 100, (5000, 3))
    f = tmp_path / "full.ply"
    o3d.io.write_point_cloud(str(f), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)), write_ascii=ascii_)
    assert load_scan(f, units="mm", hand_eye=np.eye(4)).n_points == 5000
    raw = f.read_bytes()
    for frac in (0.5, 0.8, 0.99):
        cut = tmp_path / f"cut{frac}.ply"
        cut.write_bytes(raw[: int(frac * len(raw))])
        with pytest.raises(NdiError, match="truncated"):
            load_scan(cut, units="mm", hand_eye=np.eye(4))


def test_an_unverified_write_is_never_renamed_into_place(tmp_path):
    dst = tmp_path / "mesh.ply"

    def short_writer(tmp):          # a writer that "succeeds" with a cut-off file
        tmp.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\n"
                        b"property float y\nproperty float z\nend_header\n" + b"\0" * 40)
        return True

    from ndi_studio.scan.importer import ply_header

    def check(tmp):
        try:
            ply_header(tmp)
        except NdiError as e:
            return e.message
        return None

    with pytest.raises(NdiError, match="could not write"):
        write_with(dst, short_writer, check)
    assert not dst.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("text, key", [
    ("[speeds]\nscan = nan\n", "[speeds] scan"),
    ("[speeds]\ntransit = inf\n", "[speeds] transit"),
    ("[robot]\nreach_margin = -5.0\n", "[robot] reach_margin"),
    ("[robot]\nwrist_singularity_deg = -1.0\n", "[robot] wrist_singularity_deg"),
    ("[probe]\nbreadth = 1e9\n", "[probe] breadth"),
    ("[motion]\nhome_deg = [0, 0, 0, 0, nan, 0]\n", "[motion] home_deg"),
])
def test_cell_numbers_are_finite_and_in_range(tmp_path, text, key):
    from ndi_studio.config import load_cell

    f = tmp_path / "cell.toml"
    f.write_text(text)
    with pytest.raises(NdiError, match=key.replace("[", r"\[").replace("]", r"\]")) as e:
        load_cell(f)
    assert "finite number" in str(e.value)


def test_a_binary_cell_file_is_a_clear_error(tmp_path, capsys):
    f = tmp_path / "cell.toml"
    f.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00\x00")
    assert main(["post", str(tmp_path / "plan.json"), "--out", str(tmp_path / "o"), "--cell", str(f)]) == 2
    err = capsys.readouterr().err
    assert "not UTF-8" in err and "Traceback" not in err


@pytest.mark.parametrize("flag, value", [("--scan-width", "nan"), ("--scan-width", "inf"), ("--breadth", "1e9"),
                                         ("--spacing", "-1"), ("--mesh-spacing", "-1")])
def test_cli_numbers_are_checked_at_the_door(tmp_path, capsys, flag, value):
    assert main(["plan", str(tmp_path / "scan.ply"), "--out", str(tmp_path / "o"), f"{flag}={value}"]) == 2
    err = capsys.readouterr().err
    assert flag in err and "range" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("doc, words", [
    ({"segments": [{"id": "a", "passes": []}]}, "id must be a whole number"),
    ({"segments": [{"id": 0, "passes": [{"points": True, "quats": [[1, 0, 0, 0]], "scan": [True]}]}]}, "N×3"),
    ({"segments": [{"id": 0, "passes": [{"points": [[1e12, 0, 0]], "quats": [[1, 0, 0, 0]], "scan": [True]}]}]},
     "beyond"),
    ({"segments": [{"id": 0, "passes": [{"points": [[1, 0, 0]], "quats": [[1, 0, 0, 0]], "scan": True}]}]},
     "scan must be a list"),
])
def test_hostile_plan_files_are_user_errors(tmp_path, doc, words):
    from ndi_studio.planio import SCHEMA, read_plan

    f = tmp_path / "plan.json"
    f.write_text(json.dumps({"schema": SCHEMA, "probe": {"scan_width": 32, "breadth": 10, "standoff": 10}, **doc}))
    with pytest.raises(NdiError, match=words):
        read_plan(f)
    f.write_text("[" * 100000 + "]" * 100000)
    with pytest.raises(NdiError, match="nested too deeply|not valid JSON"):
        read_plan(f)


@pytest.mark.parametrize("content", [b"[]", b'"views"', b"\xff\xfe\x00binary", b'{"schema": 1, "views": ["a.png"]}'])
def test_hostile_capture_files_are_user_errors(tmp_path, capsys, content):
    (tmp_path / "caps").mkdir()
    (tmp_path / "caps" / "captures.json").write_bytes(content)
    assert main(["calibrate", str(tmp_path / "caps"), "--out", str(tmp_path / "he.json")]) == 2
    err = capsys.readouterr().err
    assert "captures.json" in err and "Traceback" not in err
    (tmp_path / "afile").write_text("x")
    assert main(["calibrate", str(tmp_path / "afile"), "--out", str(tmp_path / "he.json")]) == 2
    assert "not a capture folder" in capsys.readouterr().err and not (tmp_path / "he.json").exists()


def test_views_at_one_pose_are_refused_with_a_reason():
    from ndi_studio.calibration.hand_eye import HandEyeParams, make_transform, solve_hand_eye

    T = make_transform(np.eye(3), np.array([300.0, 0.0, 400.0]))
    board = make_transform(np.eye(3), np.array([0.0, 0.0, 600.0]))
    with pytest.raises(NdiError, match="too little motion"):
        solve_hand_eye([T, T.copy(), T.copy()], [board, board.copy(), board.copy()], HandEyeParams())


def test_a_second_piece_of_the_scan_is_reported_not_dropped_silently(tmp_path, capsys):
    def plate(x0, y0, w, h, z=20.0, step=2.0):
        x, y = np.meshgrid(np.arange(x0, x0 + w, step), np.arange(y0, y0 + h, step))
        return np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])

    # the part, and a 60 x 40 mm offcut beside it (18 % of it: below the remnant guard)
    pts = np.vstack([plate(250.0, -80.0, 180.0, 110.0), plate(300.0, 60.0, 60.0, 40.0)])
    f = tmp_path / "two.xyz"
    np.savetxt(f, pts, fmt="%.3f")
    out = tmp_path / "o"
    assert main(["plan", str(f), "--out", str(out), "--units", "mm", "--no-rapid", "--no-refine", "--no-picture",
                 "--mesh-spacing", "0"]) == 0
    rep = json.loads((out / "report.json").read_text())
    (c,) = rep["dropped_clusters"]
    assert abs(c["centre"][0] - 329) < 3 and abs(c["centre"][1] - 79) < 3 and 1800 < c["area_mm2"] < 3000
    assert "separate" in capsys.readouterr().out
    assert all(not Path(v).is_absolute() for v in rep["files"].values() if isinstance(v, str))


def test_keep_all_plans_every_piece_as_a_part_of_its_own(tmp_path, capsys):
    def plate(x0, y0, w, h, z=20.0, step=2.0):
        x, y = np.meshgrid(np.arange(x0, x0 + w, step), np.arange(y0, y0 + h, step))
        return np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])

    # two plates of comparable size side by side: without --keep-all the second one
    # trips the second-part guard (no RAPID); with it both are planned, each alone
    pts = np.vstack([plate(300.0, -140.0, 120.0, 90.0), plate(300.0, 20.0, 100.0, 80.0, z=25.0)])
    f = tmp_path / "pair.xyz"
    np.savetxt(f, pts, fmt="%.3f")
    out = tmp_path / "o"
    args = ["plan", str(f), "--out", str(out), "--units", "mm", "--no-refine", "--no-picture", "--mesh-spacing", "0"]
    assert main(args) == 2
    assert "second part" in capsys.readouterr().err
    assert main(args + ["--keep-all"]) == 0
    rep = json.loads((out / "report.json").read_text())
    (part,) = rep["parts"]
    assert part["status"] == "ok" and part["rapid"] and part["folder"] == "parts/part_02"
    sub = json.loads((out / "parts" / "part_02" / "report.json").read_text())
    lo, hi = sub["pipeline"]["clean"]["kept_bounds"]
    assert 18 < hi[1] - lo[1] + 2 < 20 + 80 and lo[1] > 10  # the second plate, not the first
    main_lo, main_hi = rep["pipeline"]["clean"]["kept_bounds"]
    assert main_hi[1] < 0
    mods = sorted(p.name for p in (out / "parts" / "part_02" / "rapid").glob("*.mod"))
    assert mods and all("pair_p02" in m for m in mods)
    assert part["figures"]["coverage"] > 0.95 and rep["figures_on_scanned_mesh"]["coverage"] > 0.95
    assert "planned as a part of its own" in capsys.readouterr().out


def test_a_noise_only_scan_is_refused_as_not_a_surface(tmp_path, capsys):
    f = tmp_path / "noise.xyz"
    np.savetxt(f, np.random.default_rng(0).uniform(0, 300, (3000, 3)), fmt="%.3f")
    assert main(["plan", str(f), "--out", str(tmp_path / "o"), "--units", "mm", "--no-picture"]) == 2
    err = capsys.readouterr().err
    assert "do not lie on a surface" in err and "Traceback" not in err and not (tmp_path / "o").exists()


# --------------------------------------------------------------------------------------
# real faults of the disk: a full tmpfs, a read-only mount, an immutable folder (root
# with mount / chattr rights; skipped where the machine does not give them)

@pytest.fixture
def disk(tmp_path):
    """A fresh 24 MB tmpfs mounted at ``tmp_path/disk`` (unmounted afterwards)."""
    d = tmp_path / "disk"
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=24m", "tmpfs", str(d)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    yield d
    subprocess.run(["umount", "-l", str(d)], check=False)


def _fill(d: Path, leave: int) -> None:
    st = os.statvfs(d)
    free = st.f_bavail * st.f_frsize
    with open(d / "filler", "wb") as f:
        f.write(b"\0" * max(free - leave, 0))


def test_a_full_disk_keeps_the_previous_result(done, disk, capsys):
    out = disk / "res"
    assert main(["plan", str(done / "scan.ply"), "--out", str(out), *PLAN_FLAGS]) == 0
    before = _tree(out)
    _fill(disk, 96 * 1024)            # room for some of a new result, not all of it
    capsys.readouterr()
    assert main(["plan", str(done / "scan.ply"), "--out", str(out), *PLAN_FLAGS]) == 2
    err = capsys.readouterr().err
    assert "No space left" in err and "free disk space" in err and "Traceback" not in err, err
    assert _tree(out) == before and _leftovers(disk) == []
    # sample: no scan at all rather than a cut-off one under the final name
    assert main(["sample", "plate", "--out", str(disk / "new.ply"), "--spacing", "2.0"]) == 2
    assert not (disk / "new.ply").exists() and _leftovers(disk) == []
    (disk / "filler").unlink()         # space again: the next run goes through
    assert main(["plan", str(done / "scan.ply"), "--out", str(out), *PLAN_FLAGS]) == 0
    assert not failed_folder(out).exists()


def test_a_read_only_mount_is_a_clear_error(done, disk, capsys):
    out = disk / "res"
    assert main(["plan", str(done / "scan.ply"), "--out", str(out), *PLAN_FLAGS]) == 0
    before = _tree(out)
    subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
    capsys.readouterr()
    assert main(["plan", str(done / "scan.ply"), "--out", str(out), *PLAN_FLAGS]) == 2
    err = capsys.readouterr().err
    assert "Read-only file system" in err and "writable disk" in err and "Traceback" not in err, err
    assert _tree(out) == before


def test_an_immutable_folder_is_a_clear_error(done, tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["plan", str(done / "scan.ply"), "--out", str(out), *PLAN_FLAGS]) == 0
    before = _tree(out)
    if subprocess.run(["chattr", "+i", str(tmp_path)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not possible here")
    try:
        capsys.readouterr()
        assert main(["plan", str(done / "scan.ply"), "--out", str(out), *PLAN_FLAGS]) == 2
        err = capsys.readouterr().err
        assert "Operation not permitted" in err and "immutable" in err and "Traceback" not in err, err
    finally:
        subprocess.run(["chattr", "-i", str(tmp_path)], check=False)
    assert _tree(out) == before


# ---------------------------------------------------------------- issue 38: the job's worker processes
def _workers_of(pid: int) -> list[int]:
    """The worker children (``python -m ndi_studio.workers``) of process ``pid``."""
    kids = []
    for f in Path(f"/proc/{pid}/task").glob("*/children"):
        try:
            kids += [int(x) for x in f.read_text().split()]
        except OSError:
            pass
    found = []
    for k in kids:
        try:
            if b"ndi_studio.workers" in Path(f"/proc/{k}/cmdline").read_bytes():
                found.append(k)
        except OSError:
            pass
    return found


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rfind(")") + 2:][:1] not in ("Z", "X")


def _until_a_worker(proc, timeout: float = 300.0) -> list[int]:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        found = _workers_of(proc.pid)
        if found:
            return found
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.05)
    raise AssertionError("the job never started a worker")


@pytest.fixture(scope="module")
def holed(tmp_path_factory):
    """A plate with a hole (4 segments: the job plans some in its worker) and its
    plan, undisturbed, with 2 cores."""
    from ndi_studio.workers import available_cores

    if not Path("/proc/self/task").is_dir() or available_cores() < 2:
        pytest.skip("needs Linux's /proc and 2 cores (a worker process)")
    d = tmp_path_factory.mktemp("workers")
    p = _cli("sample", "plate_hole", "--out", d / "scan.ply", "--spacing", "2.0")
    assert p.wait(timeout=300) == 0, p.stderr.read()
    p = _cli("plan", d / "scan.ply", "--out", d / "calm", "--cores", "2", *PLAN_FLAGS)
    assert p.wait(timeout=900) == 0, p.stderr.read()
    return d


def test_a_killed_worker_s_work_is_done_by_the_job_and_the_plan_is_the_same(holed):
    """kill -9 of the worker during a 4-segment plan: was exit 1, "the worker process
    ended (Broken pipe)" as an internal error; now its tasks run in the job, with a
    warning, and plan.json is byte-identical to the undisturbed run's."""
    p = _cli("plan", holed / "scan.ply", "--out", holed / "lost", "--cores", "2", *PLAN_FLAGS)
    found = _until_a_worker(p)
    time.sleep(0.5)
    for k in found:
        os.kill(k, signal.SIGKILL)
    out, err = p.communicate(timeout=900)
    assert p.returncode == 0, err
    assert "run in the job's process" in out + err and "Traceback" not in err, err
    assert (holed / "lost" / "plan.json").read_bytes() == (holed / "calm" / "plan.json").read_bytes()


@pytest.mark.parametrize("sig, code", [(signal.SIGKILL, -signal.SIGKILL), (signal.SIGTERM, 143)])
def test_the_workers_end_with_the_job_whatever_stops_it(holed, sig, code):
    """kill -9 of the job left its workers running (342 of them); SIGTERM stops the
    run at once (exit 143), its workers with it."""
    p = _cli("plan", holed / "scan.ply", "--out", holed / f"stopped{int(sig)}", "--cores", "2", *PLAN_FLAGS)
    found = _until_a_worker(p)
    t0 = time.monotonic()
    p.send_signal(sig)
    out, err = p.communicate(timeout=120)
    assert p.returncode == code, err
    assert time.monotonic() - t0 < 30.0
    while time.monotonic() - t0 < 40.0 and [k for k in found if _running(k)]:
        time.sleep(0.1)
    assert not [k for k in found if _running(k)]
    if sig == signal.SIGTERM:                               # a kill leaves its staging folder: the next run's
        assert [n for n in _leftovers(holed) if f"stopped{int(sig)}" in n] == [], err


def test_cores_beyond_the_machine_are_capped_with_a_note(done, capsys):
    from ndi_studio.workers import available_cores

    assert main(["plan", str(done / "scan.ply"), "--out", str(done / "capped"), "--cores", "100000",
                 *PLAN_FLAGS]) == 0
    assert f"--cores 100000 is more than the {available_cores()} core" in capsys.readouterr().out
