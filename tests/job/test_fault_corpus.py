"""A generated corpus of broken inputs run against every command.

Each case is one command line with one broken input (a scan cut off at several
points or with a flipped header byte, a cell with NaN, a huge or a negative value or
binary bytes, a plan.json cut off or with a wrong type, a captures folder that is
wrong in shape, the wrong units). Every case must give exit 2, a message naming the
problem and no traceback, and leave the command's previous ``--out`` byte-identical
with nothing temporary beside it.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ndi_studio.cli import main

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow

FAST = ("--no-picture", "--mesh-spacing", "2")


def _tree(p: Path) -> dict[str, bytes]:
    if p.is_file():
        return {p.name: p.read_bytes()}
    return {str(f.relative_to(p)): f.read_bytes() for f in sorted(p.rglob("*")) if f.is_file()}


def _temporaries(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir()
                  if ".staging." in p.name or ".old." in p.name or p.name.endswith(".lock") or ".tmp" in p.name)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """Good inputs and one good previous result of every command."""
    d = tmp_path_factory.mktemp("corpus")
    assert main(["sample", "plate", "--out", str(d / "scan.ply"), "--spacing", "2.0"]) == 0
    assert main(["plan", str(d / "scan.ply"), "--out", str(d / "plan_out"), *FAST]) == 0
    assert main(["mesh", str(d / "scan.ply"), "--out", str(d / "mesh_out" / "mesh.ply"), "--mesh-spacing", "2"]) == 0
    assert main(["segment", str(d / "mesh_out" / "mesh.ply"), "--out", str(d / "segment_out")]) == 0
    assert main(["post", str(d / "plan_out" / "plan.json"), "--out", str(d / "post_out")]) == 0
    (d / "hand_eye.json").write_text('{"kept": true}\n')
    _broken(d)
    return d


def _broken(d: Path) -> None:
    """Write the corpus of broken files into ``d/bad/``."""
    bad = d / "bad"
    bad.mkdir()
    scan = (d / "scan.ply").read_bytes()
    head = scan.index(b"end_header\n") + len(b"end_header\n")
    for frac in (0.02, 0.3, 0.6, 0.95):            # cut off: in the header and in the data
        (bad / f"scan_cut{int(100 * frac):02d}.ply").write_bytes(scan[: int(frac * len(scan))])
    text = scan[:head].decode("ascii")
    n = int(text.split("element vertex ")[1].split()[0])
    (bad / "scan_count.ply").write_bytes(text.replace(f"element vertex {n}", f"element vertex {n * 2}").encode()
                                         + scan[head:])     # the header claims twice the points
    (bad / "scan_magic.ply").write_bytes(b"plx" + scan[3:])  # a flipped byte of the magic
    (bad / "scan_empty.ply").write_bytes(b"")
    (bad / "scan_text.ply").write_text("this is not a scan\n")
    mesh = (d / "mesh_out" / "mesh.ply").read_bytes()
    (bad / "mesh_cut.ply").write_bytes(mesh[: len(mesh) // 2])
    cells = {
        "cell_nan.toml": "[speeds]\nscan = nan\n",
        "cell_inf.toml": "[probe]\nscan_width = inf\n",
        "cell_huge.toml": "[probe]\nbreadth = 1e30\n",
        "cell_negative.toml": "[robot]\nreach_margin = -5\n",
        "cell_type.toml": '[motion]\nclearance = "high"\n',
        "cell_syntax.toml": "[probe\nscan_width = 32\n",
    }
    for name, body in cells.items():
        (bad / name).write_text(body)
    (bad / "cell_binary.toml").write_bytes(bytes(range(256)))
    plan = (d / "plan_out" / "plan.json").read_text()
    for frac in (0.1, 0.5, 0.99):
        (bad / f"plan_cut{int(100 * frac):02d}.json").write_text(plan[: int(frac * len(plan))])
    doc = json.loads(plan)
    doc["segments"][0]["id"] = "zero"
    (bad / "plan_id.json").write_text(json.dumps(doc))
    doc = json.loads(plan)
    doc["segments"][0]["passes"][0]["points"][0][0] = 1e300
    (bad / "plan_huge.json").write_text(json.dumps(doc))
    doc = json.loads(plan)
    doc["segments"] = True
    (bad / "plan_bool.json").write_text(json.dumps(doc))
    for name, body in (("list", "[1, 2]"), ("string", '"views"'), ("view", '{"schema": "ndi-studio/captures@1", '
                                                                       '"views": ["a"]}')):
        (bad / f"captures_{name}").mkdir()
        (bad / f"captures_{name}" / "captures.json").write_text(body)
    (bad / "captures_binary").mkdir()
    (bad / "captures_binary" / "captures.json").write_bytes(b"\xff\xfe\x00" * 40)
    _misnamed(d, bad)


def _misnamed(d: Path, bad: Path) -> None:
    """Inputs whose failure used to be blamed on another cause."""
    import numpy as np
    import open3d as o3d

    hdr = "ply\nformat ascii 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
    (bad / "ascii_words.ply").write_text(hdr.format(n=400) + "end_header\n" + "abc def ghi\n" * 400)
    pts = np.asarray(o3d.io.read_point_cloud(str(d / "scan.ply")).points) / 1000.0   # the plate in metres
    o3d.io.write_point_cloud(str(bad / "metres.ply"), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)))
    n = 300                                           # a mesh of zero-area triangles (points on a line)
    line = "".join(f"{x:.3f} 0 40\n" for x in np.linspace(300, 400, n))
    faces = "".join(f"3 {i} {i + 1} {i + 2}\n" for i in range(n - 2))
    (bad / "zero_area.ply").write_text(hdr.format(n=n) + f"element face {n - 2}\n"
                                       "property list uchar int vertex_indices\nend_header\n" + line + faces)
    (bad / "cell_long.toml").write_text('[tool]\nname = "' + "T" * 1_000_000 + '"\n')   # a 1 MB string
    (bad / "loop_a").symlink_to(bad / "loop_b")
    (bad / "loop_b").symlink_to(bad / "loop_a")


# (case id, argv template, the --out the command would write, words one of which the message holds)
# {d}: the world folder, {b}: its bad/ folder
CASES = [
    *[(f"plan-{c}", ["plan", "{b}/" + c, "--out", "{d}/plan_out", *FAST], "plan_out", ("truncated", "PLY", "empty",
                                                                                    "header", "not a"))
      for c in ("scan_cut02.ply", "scan_cut30.ply", "scan_cut60.ply", "scan_cut95.ply", "scan_count.ply",
                "scan_magic.ply", "scan_empty.ply", "scan_text.ply")],
    *[(f"mesh-{c}", ["mesh", "{b}/" + c, "--out", "{d}/mesh_out/mesh.ply", "--mesh-spacing", "2"], "mesh_out",
       ("truncated", "PLY", "empty", "header", "not a"))
      for c in ("scan_cut30.ply", "scan_count.ply", "scan_empty.ply")],
    ("segment-mesh_cut", ["segment", "{b}/mesh_cut.ply", "--out", "{d}/segment_out"], "segment_out", ("truncated",)),
    *[(f"plan-{c}", ["plan", "{d}/scan.ply", "--cell", "{b}/" + c, "--out", "{d}/plan_out", *FAST], "plan_out",
       (c.split("_")[1].split(".")[0], "finite", "range", "must", "TOML", "UTF-8", "number", "not a"))
      for c in ("cell_nan.toml", "cell_inf.toml", "cell_huge.toml", "cell_negative.toml", "cell_type.toml",
                "cell_syntax.toml", "cell_binary.toml")],
    *[(f"post-{c}", ["post", "{b}/" + c, "--out", "{d}/post_out"], "post_out",
       ("JSON", "truncated", "id", "coordinate", "list", "segments", "integer", "mm"))
      for c in ("plan_cut10.json", "plan_cut50.json", "plan_cut99.json", "plan_id.json", "plan_huge.json",
                "plan_bool.json")],
    ("post-cell_nan", ["post", "{d}/plan_out/plan.json", "--cell", "{b}/cell_nan.toml", "--out", "{d}/post_out"],
     "post_out", ("nan", "finite")),
    *[(f"calibrate-{c}", ["calibrate", "{b}/" + c, "--out", "{d}/hand_eye.json"], "hand_eye.json",
       ("captures.json", "view", "JSON", "UTF-8"))
      for c in ("captures_list", "captures_string", "captures_view", "captures_binary")],
    ("evaluate-plan_cut50", ["evaluate", "{d}/mesh_out/mesh.ply", "{b}/plan_cut50.json"], None, ("JSON",)),
    ("segment-units", ["segment", "{d}/mesh_out/mesh.ply", "--units", "m", "--out", "{d}/segment_out"],
     "segment_out", ("units", "mm", "reach", "large")),
    ("plan-units", ["plan", "{d}/scan.ply", "--units", "m", "--out", "{d}/plan_out", *FAST], "plan_out",
     ("units",)),
    ("plan-scan-width-nan", ["plan", "{d}/scan.ply", "--scan-width", "nan", "--out", "{d}/plan_out"], "plan_out",
     ("scan-width", "finite", "number")),
    # the real cause, not another one
    ("plan-ascii_words", ["plan", "{b}/ascii_words.ply", "--out", "{d}/plan_out", *FAST], "plan_out",
     ("not numbers",)),
    ("plan-metres_as_mm", ["plan", "{b}/metres.ply", "--units", "mm", "--out", "{d}/plan_out", *FAST], "plan_out",
     ("--units m",)),
    ("plan-zero_area", ["plan", "{b}/zero_area.ply", "--out", "{d}/plan_out", *FAST], "plan_out", ("degenerate",)),
    ("plan-cell_long", ["plan", "{d}/scan.ply", "--cell", "{b}/cell_long.toml", "--out", "{d}/plan_out", *FAST],
     "plan_out", ("1,000,000 characters",)),
    ("sample-under-a-file", ["sample", "plate", "--out", "{d}/plan_out/plan.json/scan.ply"], "plan_out",
     ("which is a file",)),
    ("plan-out-symlink-loop", ["plan", "{d}/scan.ply", "--out", "{b}/loop_a", *FAST], None, ("leads nowhere",)),
]


@pytest.mark.parametrize("case, argv, out, words", CASES, ids=[c[0] for c in CASES])
def test_a_broken_input_is_a_clear_error_and_changes_nothing(world, capsys, case, argv, out, words):
    d = world
    argv = [a.format(d=d, b=d / "bad") for a in argv]
    target = d / out if out else None
    before = _tree(target) if target is not None else None
    capsys.readouterr()
    assert main(argv) == 2, case
    err = capsys.readouterr().err
    assert "Traceback" not in err and "error:" in err, err
    assert len(err) < 5000, (case, len(err))              # one screen, never a file echoed whole
    assert any(w.lower() in err.lower() for w in words), (case, err)
    if target is not None:
        assert _tree(target) == before, case
        assert _temporaries(target.parent) == [], case


# ---------------------------------------------------------------- issue 38's defects: one command each
def _refused(d: Path, capsys, argv: list[str], out: str | None) -> str:
    """Run ``argv``: exit 2, no traceback, ``d/out`` unchanged, nothing temporary; the stderr."""
    target = d / out if out else None
    before = _tree(target) if target is not None else None
    capsys.readouterr()
    assert main(argv) == 2, argv[:2]
    err = capsys.readouterr().err
    assert "Traceback" not in err and "error:" in err, err
    if target is not None:
        assert _tree(target) == before
        assert _temporaries(target.parent) == []
    return err


def test_a_10_mb_pass_kind_is_quoted_by_its_start_and_its_length(world, capsys):
    """A 10 MB ``kind`` in plan.json: named by its start and its length — one short
    line and a small failed_run.json (it was a 4,049-character line and 4.3 KB)."""
    d = world
    doc = json.loads((d / "plan_out" / "plan.json").read_text())
    kind = "planned" + "d" * (10 * 2 ** 20 - 7)
    doc["segments"][0]["passes"][0]["kind"] = kind
    (d / "bad" / "plan_kind.json").write_text(json.dumps(doc))
    err = _refused(d, capsys, ["post", str(d / "bad" / "plan_kind.json"), "--out", str(d / "post_out")], "post_out")
    assert "kind" in err and "'planneddd" in err and f"({len(kind):,} characters)" in err, err[:600]
    assert max(len(line) for line in err.splitlines()) < 500, err[:600]
    failed = d / "post_out.failed" / "failed_run.json"
    assert failed.stat().st_size < 2048 and "10,485,760 characters" in failed.read_text()


def test_long_values_on_the_command_line_are_quoted_by_their_start_and_length(world, capsys):
    d = world
    for flag in ("--units", "--cores", "--method"):
        value = "m" * 1_000_000
        err = _refused(d, capsys, ["plan", str(d / "scan.ply"), flag, value, "--out", str(d / "plan_out"), *FAST],
                       "plan_out")
        assert "1,000,000 characters" in err and max(len(line) for line in err.splitlines()) < 500, (flag, err[:600])


@pytest.mark.parametrize("value, words", [("-1", "--cores -1"), ("2.5", "invalid int"), ("all", "invalid int")])
def test_nonsense_cores_are_refused(world, capsys, value, words):
    d = world
    err = _refused(d, capsys, ["plan", str(d / "scan.ply"), "--cores", value, "--out", str(d / "plan_out"), *FAST],
                   "plan_out")
    assert words in err, err


@pytest.fixture(scope="module")
def truths(world):
    """The plate's true surface (mm), the same in metres, and one 2 m away."""
    import numpy as np
    import open3d as o3d

    d = world / "truths"
    d.mkdir()
    assert main(["sample", "plate", "--out", str(d / "scan.ply"), "--truth", str(d / "truth.ply"),
                 "--spacing", "2.0"]) == 0
    for name, move in (("metres", lambda v: v / 1000.0), ("kilometres", lambda v: v * 1000.0),
                       ("far", lambda v: v + [2000.0, 0.0, 0.0]), ("tiny", lambda v: (v - v.mean(0)) / 40 + v.mean(0))):
        m = o3d.io.read_triangle_mesh(str(d / "truth.ply"))
        m.vertices = o3d.utility.Vector3dVector(move(np.asarray(m.vertices).copy()))
        o3d.io.write_triangle_mesh(str(d / f"{name}.ply"), m)
    return d


@pytest.mark.parametrize("truth, words", [("metres", ("metres", "1000 times smaller")),
                                          ("kilometres", ("1000 times larger",)),
                                          ("far", ("does not overlap", "base frame")),
                                          ("tiny", ("times the size",))])
def test_a_truth_that_is_not_the_scanned_part_is_refused_before_planning(world, truths, capsys, truth, words):
    """``--truth`` in metres was judged silently after the whole job ("0.0 %",
    0.046 mm²): its extent is checked against the scan's first."""
    d = world
    err = _refused(d, capsys, ["plan", str(truths / "scan.ply"), "--truth", str(truths / f"{truth}.ply"),
                               "--out", str(d / "plan_out"), *FAST], "plan_out")
    assert "--truth" in err and all(w in err for w in words), err
