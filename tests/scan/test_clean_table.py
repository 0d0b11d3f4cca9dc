"""The table finder never takes the part for the table, and a remnant is not planned.

A plane through a flat or gently curved part (no table in the scan) used to be taken for
the table and most of the part removed with it; now a plane is the table only if the
surface above it does not rise continuously out of it (clean.py, step 4). What cleaning
keeps is flagged as a remnant if it is small against what was removed, or if a second
cluster of comparable size was removed (step 7); ``ndi-studio plan`` then writes no
RAPID without ``--accept-remnant``.

Shapes and poses are drawn from seeded random generators, so no test sits on one shape.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from ndi_studio.cli import main
from ndi_studio.samples.parts import PART_NAMES, ParamSurface, build_part, line, make_part, rounded_rectangle
from ndi_studio.samples.scanner import LABEL_FIXTURE, LABEL_PART, ScanParams, simulate_scan
from ndi_studio.scan.clean import clean_scan
from ndi_studio.scan.clean_params import CleanParams
from ndi_studio.scan.handeye_frame import hand_eye_to_dict
from ndi_studio.scan.importer import scan_from_arrays
from ndi_studio.scan.table import find_table
from ndi_studio.transaction import failed_folder

SPACING = 1.0


def _placed(fn_local, rot: float, centre=(350.0, 0.0)):
    """A surface z = fn_local(u, v) laid out rotated by ``rot`` about z, centred at ``centre``."""
    c, s = math.cos(rot), math.sin(rot)

    def fn(uv):
        u, v = uv[:, 0], uv[:, 1]
        return np.column_stack([centre[0] + c * u - s * v, centre[1] + s * u + c * v, fn_local(u, v)])

    return ParamSurface(fn)


def kite(rng) -> object:
    """A ~250 x 180 mm kite, flat-ish at one end, rising a few to ~15 mm and gently twisted."""
    a, k, u0 = rng.uniform(3e-4, 6e-4), rng.uniform(-6e-4, 6e-4), rng.uniform(-70.0, -40.0)
    tip = rng.uniform(-30.0, -10.0)
    loop = [line((-125, 0), (tip, -90)), line((tip, -90), (125, 0)), line((125, 0), (tip, 90)),
            line((tip, 90), (-125, 0))]
    surf = _placed(lambda u, v: 40.0 + a * np.maximum(u - u0, 0.0) ** 2 + k * u * v, rng.uniform(0, 2 * math.pi))
    return build_part("kite", "twisted kite panel", [loop], surf, 1.0)


def near_flat_plate(rng) -> object:
    """A plate whose top sags by 3-10 mm across (a plane through it holds most of it)."""
    sag = rng.uniform(3.0, 10.0)
    surf = _placed(lambda u, v: 30.0 + sag * (u / 100.0) ** 2, rng.uniform(0, 2 * math.pi))
    return build_part("plate", "nearly flat plate", [rounded_rectangle(200, 150, 10)], surf, 1.0)


def flat_plate(rng) -> object:
    surf = _placed(lambda u, v: np.full(len(u), 30.0), rng.uniform(0, 2 * math.pi))
    return build_part("flat", "flat plate", [rounded_rectangle(rng.uniform(150, 250), 150, 10)], surf, 1.0)


def cylinder_panel(rng) -> object:
    """A cylinder section whose slope runs from 2° to 20° (radius 300-500 mm)."""
    R = rng.uniform(300.0, 500.0)
    a0, a1 = math.radians(2.0), math.radians(20.0)
    L = R * (a1 - a0)
    rot = rng.uniform(0, 2 * math.pi)
    c, s = math.cos(rot), math.sin(rot)

    def fn(uv):
        a = a0 + uv[:, 0] / R
        x, y = R * np.sin(a) - 0.5 * R * (math.sin(a0) + math.sin(a1)), uv[:, 1]
        return np.column_stack([350 + c * x - s * y, s * x + c * y, 40.0 - R * (1.0 - np.cos(a))])

    loop = rounded_rectangle(L, 150, 5, centre=(L / 2, 0))
    return build_part("cylinder", "cylinder section", [loop], ParamSurface(fn), 1.0)


def flat_then_steep(rng) -> object:
    """Flat for a third of its length, then curving up to 40-100 mm (a tall part with a flat patch)."""
    top, u0 = rng.uniform(40.0, 100.0), rng.uniform(-60.0, -20.0)
    a = top / (120.0 - u0) ** 2
    surf = _placed(lambda u, v: 30.0 + a * np.maximum(u - u0, 0.0) ** 2, rng.uniform(0, 2 * math.pi))
    return build_part("flatup", "flat, then rising", [rounded_rectangle(240, 160, 10)], surf, 1.0)


SHAPES = {"kite": kite, "near_flat_plate": near_flat_plate, "flat_plate": flat_plate,
          "cylinder_panel": cylinder_panel, "flat_then_steep": flat_then_steep}


def _kept_mask(sim, cloud) -> np.ndarray:
    """Which simulated points cleaning kept (it keeps exact coordinates without voxels)."""
    d, _ = cKDTree(np.asarray(cloud.points)).query(sim.points, distance_upper_bound=1e-9)
    return np.isfinite(d)


def _clean(sim, params=CleanParams()):
    cloud, rep = clean_scan(scan_from_arrays(sim.points), params)
    kept = _kept_mask(sim, cloud)
    good = (sim.labels == LABEL_PART) & ~sim.outlier
    return kept, good, rep


# --------------------------------------------------------------------------------------
# no table: every point of the part is kept


@pytest.mark.parametrize("seed", [11, 12])
@pytest.mark.parametrize("shape", list(SHAPES))
def test_part_without_table_is_never_taken_for_the_table(shape, seed):
    rng = np.random.default_rng(seed)
    part = SHAPES[shape](rng)
    sim = simulate_scan(part, ScanParams(spacing=SPACING, table=False, seed=seed))
    kept, good, rep = _clean(sim)
    assert kept[good].mean() >= 0.99, (shape, seed, kept[good].mean(), rep.rejected_planes)
    assert rep.table_plane is None and rep.removed_table == 0, (shape, seed, rep.table_support)
    assert not rep.remnant, rep.remnant_reasons
    # a plane through the part that was looked at and turned down says why
    for r in rep.rejected_planes:
        assert r["reason"]


# --------------------------------------------------------------------------------------
# with a table: the table goes, the part stays


@pytest.mark.parametrize("seed", [21, 22])
@pytest.mark.parametrize("shape", list(SHAPES))
def test_the_same_parts_on_a_table_lose_the_table_only(shape, seed):
    rng = np.random.default_rng(seed)
    part = SHAPES[shape](rng)
    sim = simulate_scan(part, ScanParams(spacing=SPACING, table=True, seed=seed))
    kept, good, rep = _clean(sim)
    assert rep.table_plane is not None and rep.table_tilt_deg < 0.5
    z_table = part.bounds()[0][2] - ScanParams().table_drop
    n, off = np.asarray(rep.table_plane[:3]), rep.table_plane[3]
    assert abs(-off / n[2] - z_table) < 0.5
    assert kept[good].mean() >= 0.98, (shape, seed, kept[good].mean())
    assert (sim.labels[kept] != LABEL_PART).mean() < 0.005
    assert rep.table_support["rise_fraction"] < 0.05 and not rep.remnant, (rep.table_support, rep.remnant_reasons)


@pytest.mark.parametrize("name", PART_NAMES)
def test_every_sample_part_on_its_table_keeps_the_part(name):
    sim = simulate_scan(make_part(name), ScanParams(spacing=SPACING, table=True, seed=3))
    kept, good, rep = _clean(sim)
    assert rep.table_plane is not None and rep.table_tilt_deg < 0.5
    assert kept[good].mean() > 0.99 and (sim.labels[kept] != LABEL_PART).mean() < 0.005
    assert not rep.remnant, rep.remnant_reasons
    # the fixture is not thrown away: its seen top is kept as an obstacle of the cell
    fixture = sim.points[(sim.labels == LABEL_FIXTURE) & ~sim.outlier]
    top = fixture[fixture[:, 2] > np.median(fixture[:, 2]) - 0.5]
    pieces = np.vstack(rep.removed_pieces)
    near = cKDTree(pieces).query(top, distance_upper_bound=1.5)[0]
    assert np.isfinite(near).mean() > 0.9
    assert "removed_pieces" not in rep.to_dict()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_tilted_table_is_still_found(seed):
    rng = np.random.default_rng(seed)
    part = SHAPES[["kite", "flat_plate", "cylinder_panel"][seed]](rng)
    sim = simulate_scan(part, ScanParams(spacing=SPACING, table=True, seed=seed))
    phi = rng.uniform(0, 2 * math.pi)
    axis = np.array([math.cos(phi), math.sin(phi), 0.0])
    t = math.radians(10.0)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + math.sin(t) * K + (1 - math.cos(t)) * K @ K  # Rodrigues: 10° about a level axis
    sim.points = (sim.points - [350.0, 0.0, 0.0]) @ R.T + [350.0, 0.0, 0.0]
    table = find_table(sim.points, CleanParams())
    assert table is not None and abs(table[2] - 10.0) < 0.3
    kept, good, rep = _clean(sim)
    assert abs(rep.table_tilt_deg - 10.0) < 0.3
    assert kept[good].mean() >= 0.98 and (sim.labels[kept] != LABEL_PART).mean() < 0.005


# --------------------------------------------------------------------------------------
# remnants


def _slab(rng, x0, y0, w, h, n, z=50.0):
    return np.column_stack([rng.uniform(x0, x0 + w, n), rng.uniform(y0, y0 + h, n), rng.normal(z, 0.05, n)])


def test_a_small_kept_cluster_beside_a_big_removed_one_is_a_remnant():
    rng = np.random.default_rng(4)
    big, small = _slab(rng, 0, 0, 200, 200, 8000), _slab(rng, 400, 0, 60, 60, 3000)
    scan = scan_from_arrays(np.vstack([big, small]))
    params = CleanParams(remove_table=False)
    _, rep = clean_scan(scan, params, roi=(-100, -250, 0, 960, 310, 100))  # centred on the small one
    assert rep.remnant and any("remnant of the part" in r for r in rep.remnant_reasons)
    assert any("second part" in r for r in rep.remnant_reasons)
    assert any(n.startswith("REMNANT") for n in rep.notes) and "WARNING" in rep.summary()
    # the big one kept, the small one (38 % of it) removed: not a remnant, but a second part
    _, rep2 = clean_scan(scan, params)
    assert rep2.remnant and len(rep2.remnant_reasons) == 1 and "second part" in rep2.remnant_reasons[0]
    assert "38%" in rep2.remnant_reasons[0]
    # a stray piece (10 % of the part) passes silently
    _, rep3 = clean_scan(scan_from_arrays(np.vstack([big, _slab(rng, 400, 0, 20, 40, 800)])), params)
    assert not rep3.remnant and rep3.removed_clusters == 1


def _two_plates(tmp_path):
    """Two plates side by side (the second 40 % of the first), scanned, as an XYZ file."""
    pts = []
    for name, (w, h, cy) in {"a": (120.0, 90.0, -50.0), "b": (72.0, 60.0, 60.0)}.items():
        surf = ParamSurface(lambda uv, cy=cy: np.column_stack([330.0 + uv[:, 0], cy + uv[:, 1],
                                                              np.full(len(uv), 40.0)]))
        part = build_part(name, name, [rounded_rectangle(w, h, 8)], surf, w * h)
        pts.append(simulate_scan(part, ScanParams(spacing=2.0, seed=5)).points)
    f = tmp_path / "two.xyz"
    np.savetxt(f, np.vstack(pts), fmt="%.5f")
    he = tmp_path / "he.json"
    he.write_text(json.dumps(hand_eye_to_dict(np.eye(4), units="mm")))
    return f, he


def test_plan_refuses_rapid_for_two_parts_unless_accepted(tmp_path, capsys):
    scan, he = _two_plates(tmp_path)
    common = ["--units", "mm", "--hand-eye", str(he), "--no-picture", "--no-refine", "--mesh-spacing", "0"]
    out = tmp_path / "refused"
    assert main(["plan", str(scan), "--out", str(out), *common]) == 2
    err = capsys.readouterr().err
    assert "no RAPID" in err and "--accept-remnant" in err and "second part" in err
    # a refused run leaves --out alone; what it wrote is beside it, in OUT.failed/
    failed = failed_folder(out)
    assert not out.exists() and str(failed) in err
    assert (failed / "plan.json").exists() and not (failed / "rapid").exists()
    assert json.loads((failed / "failed_run.json").read_text())["kind"] == "user error"
    report = json.loads((failed / "report.json").read_text())
    assert report["pipeline"]["clean"]["remnant"] and any(w.startswith("REMNANT") for w in report["warnings"])
    out2 = tmp_path / "accepted"
    assert main(["plan", str(scan), "--out", str(out2), *common, "--accept-remnant"]) == 0
    assert list((out2 / "rapid").glob("*.mod"))
    assert "REMNANT" in capsys.readouterr().out
    prov = json.loads((out2 / "plan.json").read_text())["provenance"]
    assert prov["options"]["accept_remnant"] is True
    # ndi-studio mesh says it loudly
    assert main(["mesh", str(scan), "--out", str(tmp_path / "m.ply"), "--units", "mm", "--hand-eye", str(he)]) == 0
    cap = capsys.readouterr()
    assert "WARNING" in cap.err and "second part" in cap.err


def test_gui_session_refuses_rapid_for_two_parts_unless_accepted(tmp_path):
    import dataclasses

    from ndi_studio.gui.session import Session

    scan, _ = _two_plates(tmp_path)
    s = Session(out_dir=tmp_path / "gui")
    assert s.run("scan", path=scan, hand_eye=np.eye(4), units="mm").ok
    r = s.run("mesh")
    assert r.ok and "WARNING" in s.log[-1].line()
    for step in ("segment", "plan"):
        assert s.run(step).ok, s.log[-1].line()
    r = s.run("export", name="Two", picture=False)
    assert not r.ok and "no RAPID" in r.error and "second part" in r.error
    failed = tmp_path / "gui.failed"   # the refused export is kept apart; nothing was there before
    assert (failed / "plan.json").exists() and not (failed / "rapid").exists() and not (tmp_path / "gui").exists()
    s.options = dataclasses.replace(s.options, accept_remnant=True)
    r = s.run("export", name="Two", picture=False)
    assert r.ok, r.error
    assert list((tmp_path / "gui" / "rapid").glob("*.mod"))


@pytest.mark.parametrize("seed", [3, 4])
def test_a_fixture_under_a_small_part_is_not_a_second_part(seed):
    """A small plate on its fixture bar: the bar's visible ends are a good share of the
    part's points, but the bar holds the part up (lower than the part, under it in plan
    view), so it is removed as a fixture and the part is not flagged."""
    rng = np.random.default_rng(seed)
    w, h = rng.uniform(50.0, 70.0), rng.uniform(35.0, 45.0)
    surf = _placed(lambda u, v: np.full(len(u), 30.0), rng.uniform(0, 2 * math.pi))
    part = build_part("small", "small plate", [rounded_rectangle(w, h, 5)], surf, 1.0)
    sim = simulate_scan(part, ScanParams(spacing=SPACING, seed=seed, table=True, table_margin=30.0))
    kept, good, rep = _clean(sim)
    assert rep.removed_support_clusters >= 1 and rep.removed_support_points > 0.25 * rep.kept_points
    assert not rep.remnant, rep.remnant_reasons
    assert kept[good].mean() >= 0.98
