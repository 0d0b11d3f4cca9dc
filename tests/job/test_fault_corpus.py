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

import numpy as np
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


# ------------------------------------------------------------ issue 38: the minor cases
def _small_plan(folder: Path, plan=None) -> Path:
    """plan.json of a small reachable plate (or ``plan``) in ``folder``."""
    from ndi_studio.planio import write_plan
    from ndi_studio.postproc.sample_plans import flat_plate_plan

    folder.mkdir(parents=True, exist_ok=True)
    return write_plan(plan if plan is not None else flat_plate_plan(), folder / "plan.json")


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def test_a_failed_post_leaves_only_its_own_files_in_out_failed(tmp_path, capsys):
    # post's staging folder starts with links to what --out holds: a run refused before
    # it wrote anything must not show the previous run's program as its own
    plan = _small_plan(tmp_path / "in")
    out = tmp_path / "post_out"
    assert main(["post", str(plan), "--out", str(out)]) == 0
    before = _tree(out)
    assert "trajectory.csv" in before and any(n.startswith("rapid/") for n in before)
    bad = tmp_path / "cut.json"
    bad.write_text(plan.read_text()[:200])
    assert main(["post", str(bad), "--out", str(out)]) == 2
    assert _tree(out) == before
    assert _files(tmp_path / "post_out.failed") == ["failed_run.json"]
    # the plan in its own folder, refused there (the cell's standoff differs): the plan
    # and the program of the folder are not the failed run's output either
    assert main(["post", str(plan), "--out", str(plan.parent)]) == 0
    held = _tree(plan.parent)
    cell = tmp_path / "cell.toml"
    cell.write_text("[probe]\nstandoff = 14\n")
    capsys.readouterr()
    assert main(["post", str(plan), "--out", str(plan.parent), "--cell", str(cell)]) == 2
    assert "standoff" in capsys.readouterr().err
    assert _tree(plan.parent) == held
    assert _files(tmp_path / "in.failed") == ["failed_run.json"]


def test_a_refused_post_keeps_the_report_it_wrote_in_out_failed(tmp_path):
    from ndi_studio.types import Plan, ProbeSpec, SegmentPlan
    from ndi_studio.postproc.sample_plans import line_pass

    out = tmp_path / "post_out"
    assert main(["post", str(_small_plan(tmp_path / "in")), "--out", str(out)]) == 0
    far = Plan(ProbeSpec(), [SegmentPlan(0, [line_pass((500.0, 0.0, 50.0), (700.0, 0.0, 50.0), 5)])])
    assert main(["post", str(_small_plan(tmp_path / "far", far)), "--out", str(out)]) == 2
    failed = tmp_path / "post_out.failed"
    assert _files(failed) == ["failed_run.json", "post_report.json"]
    assert json.loads((failed / "post_report.json").read_text())["ok"] is False


def _environment(folder: Path, items: list[dict]) -> Path:
    p = folder / "env.json"
    p.write_text(json.dumps({"schema": "ndi-studio/environment@1", "units": "mm", "frame": "robot_base",
                             "obstacles": items}))
    return p


def _post_env(tmp_path, capsys, items) -> str:
    plan = _small_plan(tmp_path / "in")
    env = _environment(tmp_path, items)
    capsys.readouterr()
    assert main(["post", str(plan), "--out", str(tmp_path / "out"), "--environment", str(env)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "error:" in err
    assert not (tmp_path / "out").exists()
    return err


def _box_file(folder: Path, half_mm: float) -> str:
    import open3d as o3d

    box = o3d.geometry.TriangleMesh.create_box(2 * half_mm, 2 * half_mm, 2 * half_mm)
    box.translate((-half_mm, -half_mm, -half_mm))
    o3d.io.write_triangle_mesh(str(folder / "box.ply"), box)
    return "box.ply"


def test_an_obstacle_of_an_unknown_kind_is_refused_naming_the_kinds(tmp_path, capsys):
    name = _box_file(tmp_path, 50.0)           # a readable mesh: it must not be read as one
    err = _post_env(tmp_path, capsys, [{"name": "ball", "kind": "sphere", "file": name, "radius": 30}])
    assert "'sphere'" in err and "'mesh'" in err and "'halfspace'" in err


def test_an_obstacle_file_that_is_no_mesh_is_refused_clearly(tmp_path, capsys):
    (tmp_path / "passwd").write_text("root:x:0:0:root:/root:/bin/bash\n")
    err = _post_env(tmp_path, capsys, [{"name": "clamp", "kind": "mesh", "file": str(tmp_path / "passwd")}])
    assert "obstacle 'clamp'" in err and "not a mesh" in err and ".ply" in err
    assert "format ''" not in err


@pytest.mark.parametrize("item", [{"name": "box", "kind": "mesh", "file": "box.ply"},
                                  {"name": "floor", "kind": "halfspace", "plane": [0.0, 0.0, 1.0, 1e9]}],
                         ids=["mesh", "halfspace"])
def test_an_obstacle_out_of_the_cell_is_refused(tmp_path, capsys, item):
    _box_file(tmp_path, 1e9)                   # a ±1e9 mm box
    err = _post_env(tmp_path, capsys, [item])
    assert f"obstacle '{item['name']}'" in err and "10 m" in err and "units" in err


def test_an_obstacle_just_inside_the_bound_is_taken(tmp_path, capsys):
    plan = _small_plan(tmp_path / "in")
    env = _environment(tmp_path, [{"name": "floor", "kind": "halfspace", "plane": [0.0, 0.0, 1.0, 9_000.0]}])
    assert main(["post", str(plan), "--out", str(tmp_path / "out"), "--environment", str(env)]) == 0
    assert "clear of floor" in capsys.readouterr().out


def test_the_axis_speed_note_names_the_report_where_it_is(tmp_path, capsys):
    from ndi_studio.types import Plan, ProbeSpec, SegmentPlan
    from ndi_studio.postproc.sample_plans import line_pass

    # 90 deg about the normal within 1 mm at the scan speed: axis 6 would exceed its speed
    fast = Plan(ProbeSpec(), [SegmentPlan(0, [line_pass((350.0, 0.0, 50.0), (350.0, 1.0, 50.0), 2,
                                                        spin_deg=90.0)])])
    out = tmp_path / "out"
    capsys.readouterr()
    assert main(["post", str(_small_plan(tmp_path / "in", fast)), "--out", str(out)]) == 0
    note = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("note:"))
    listed = Path(note.split("(listed in ")[1].rstrip(")"))
    assert listed == out.resolve() / "post_report.json" and listed.is_file()
    assert json.loads(listed.read_text())["axis_speed_flags"]


def test_a_refused_program_says_which_motions_collide_in_words(tmp_path, capsys):
    from ndi_studio.postproc.obstacles import Obstacle, columns, table_obstacle, write_environment
    from ndi_studio.postproc.sample_plans import line_pass
    from ndi_studio.types import Plan, ProbeSpec, SegmentPlan

    # two plates with a 900 mm wall between them: the transit cannot be lifted over it
    plan = Plan(ProbeSpec(), [SegmentPlan(0, [line_pass((305.0, -40.0, 50.0), (305.0, 40.0, 50.0), 5)]),
                              SegmentPlan(1, [line_pass((435.0, 40.0, 50.0), (435.0, -40.0, 50.0), 5)])])
    folder = tmp_path / "in"
    _small_plan(folder, plan)
    xs, ys = np.meshgrid(np.arange(360.0, 380.1, 4.0), np.arange(-80.0, 80.1, 4.0), indexing="ij")
    wall = np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, 900.0)])
    v, t = columns(wall, 4.0, 20.0)
    write_environment(folder, [table_obstacle([0.0, 0.0, 1.0, -20.0]), Obstacle("fixture_1", "mesh", v, t)])
    capsys.readouterr()
    assert main(["post", str(folder / "plan.json"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "colliding program" in err and "segment -1" not in err and "pass -1" not in err, err
    assert "the transit from the retract of pass 0 of segment 0 to the approach of pass 0 of segment 1" in err
    doc = json.loads((tmp_path / "out.failed" / "post_report.json").read_text())
    assert all(o["segment"] in (0, 1) and o["where"] for o in doc["offences"])


def test_a_plate_standing_on_edge_is_refused_with_the_cause(tmp_path, capsys):
    import open3d as o3d

    assert main(["sample", "plate", "--out", str(tmp_path / "plate.ply"), "--spacing", "2.0"]) == 0
    p = np.asarray(o3d.io.read_point_cloud(str(tmp_path / "plate.ply")).points)
    c = p.mean(axis=0)
    edge = (p - c) @ np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]).T + c   # turned about x
    o3d.io.write_point_cloud(str(tmp_path / "edge.ply"), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(edge)))
    capsys.readouterr()
    assert main(["plan", str(tmp_path / "edge.ply"), "--out", str(tmp_path / "out"), *FAST]) == 2
    err = capsys.readouterr().err
    assert "steep faces (slope > 80°)" in err and "most went to steep faces" in err, err
    assert f"of the {len(p)} points" in err and "on edge" in err


def test_cell_names_rapid_takes_for_one_are_refused(tmp_path, capsys):
    plan = _small_plan(tmp_path / "in")
    cell = tmp_path / "cell.toml"
    cell.write_text('[tool]\nname = "VNDISCAN"\n')          # the program's speed is vNdiScan
    capsys.readouterr()
    assert main(["post", str(plan), "--out", str(tmp_path / "out"), "--cell", str(cell)]) == 2
    assert "same RAPID name" in capsys.readouterr().err
    cell.write_text('[motion]\nwobj = "WOBJ0"\n')           # wobj0, in capitals
    assert main(["post", str(plan), "--out", str(tmp_path / "out"), "--cell", str(cell)]) == 0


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
