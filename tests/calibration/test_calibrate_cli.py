"""`ndi-studio calibrate` on rendered captures: the verdict, what is written and what
is refused, and how mesh / plan treat the file."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from ndi_studio.calibration.camera import Camera
from ndi_studio.calibration.hand_eye import synthesize_captures
from ndi_studio.cli import main
from ndi_studio.errors import NdiError
from ndi_studio.scan.handeye_frame import hand_eye_verdict, read_hand_eye
from tests.helpers.cells import charuco_cell


@pytest.fixture(scope="module")
def captures(tmp_path_factory):
    T_bc, T_fb, poses = charuco_cell(n_views=12, seed=2)
    folder = tmp_path_factory.mktemp("caps") / "good"
    synthesize_captures(folder, T_bc, T_fb, poses, Camera(1400, 1400, 640, 480), (1280, 960), noise_px=1.0)
    return folder, T_bc


def _copy(captures, tmp_path, edit=None):
    folder = tmp_path / "caps"
    shutil.copytree(captures[0], folder)
    if edit:
        doc = json.loads((folder / "captures.json").read_text())
        edit(doc)
        (folder / "captures.json").write_text(json.dumps(doc))
    return folder


def test_a_good_calibration_says_what_it_is(captures, tmp_path, capsys):
    out = tmp_path / "calibration" / "hand_eye.json"
    assert main(["calibrate", str(captures[0]), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "GOOD" in err and "view_11.png" in err
    doc = json.loads(out.read_text())
    assert doc["verdict"] == "good" and doc["quality"]["views_used"] == 12
    assert doc["quality"]["reprojection_px"] < 0.5 and doc["quality"]["std_mm"] < 0.5
    assert len(doc["views"]) == 12 and doc["board"]["square_mm"] == 20.0 and doc["camera"]["fx"] == 1400.0
    assert set(doc["checksums"]) == {"captures.json", *[f"view_{i:02d}.png" for i in range(12)]}
    assert doc["date"] and doc["software"].startswith("ndi-studio")
    assert np.abs(read_hand_eye(out)[:3, 3] - captures[1][:3, 3]).max() < 0.5
    assert hand_eye_verdict(out).startswith("hand-eye calibration hand_eye.json: good")
    # mesh and plan name it among the import's notes
    from ndi_studio.scan.importer import scan_from_arrays

    pts = np.random.default_rng(0).uniform(-50, 50, (500, 3)) * [1, 1, 0.01] + [0, 0, 700]
    notes = scan_from_arrays(pts, units="mm", hand_eye=str(out)).notes
    assert any(n.startswith("hand-eye calibration hand_eye.json: good") for n in notes)


@pytest.mark.parametrize("case, edit, args, words", [
    ("square size", lambda d: d["board"].update(square_mm=16.6, marker_mm=8.3), (), "square size looks wrong"),
    ("setup", None, ("--mode", "eye_in_hand"), "fit far better as eye_to_hand"),
    ("three views", lambda d: d.update(views=d["views"][:3]), (), "views used 3"),
    ("intrinsics fx 20 % off", lambda d: d["camera"].update(fx=d["camera"]["fx"] * 1.2), (),
     "check the camera intrinsics"),
    ("swapped poses that cannot be told apart", lambda d: _swap(d, (0, 1), (2, 3), (4, 5)), (),
     "chain position difference (mean over the views)"),
])
def test_poor_calibrations_write_nothing_and_say_why(captures, tmp_path, capsys, case, edit, args, words):
    folder = _copy(captures, tmp_path, edit)
    out = tmp_path / "hand_eye.json"
    assert main(["calibrate", str(folder), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert "poor, nothing written" in err and words in err, err
    assert not out.exists()
    assert main(["calibrate", str(folder), "--out", str(out), "--accept-poor", *args]) == 0
    assert json.loads(out.read_text())["verdict"] == "poor"
    with pytest.raises(NdiError, match="poor hand-eye calibration|hand_eye_flange"):
        read_hand_eye(out)                                  # mesh and plan refuse it


def _swap(doc, *pairs):
    """The recorded flange poses of each pair of views swapped."""
    for a, b in pairs:
        va, vb = doc["views"][a], doc["views"][b]
        for key in ("flange_xyz", "flange_quat"):
            va[key], vb[key] = vb[key], va[key]


def test_every_view_blurred_writes_nothing(captures, tmp_path, capsys):
    import cv2

    folder = _copy(captures, tmp_path)
    for png in folder.glob("*.png"):
        cv2.imwrite(str(png), cv2.GaussianBlur(cv2.imread(str(png), cv2.IMREAD_UNCHANGED), (0, 0), 5.0))
    out = tmp_path / "hand_eye.json"
    assert main(["calibrate", str(folder), "--out", str(out), "--accept-poor"]) == 2
    err = capsys.readouterr().err
    assert "views are usable" in err and "Traceback" not in err, err
    assert not out.exists()


def test_a_good_file_is_not_replaced_by_a_worse_one(captures, tmp_path, capsys):
    out = tmp_path / "hand_eye.json"
    assert main(["calibrate", str(captures[0]), "--out", str(out)]) == 0
    good = out.read_bytes()
    few = _copy(captures, tmp_path, lambda d: d.update(views=d["views"][:7]))     # marginal: 7 views
    assert main(["calibrate", str(few), "--out", str(out)]) == 2
    assert "holds a good calibration and this one is marginal" in capsys.readouterr().err
    assert out.read_bytes() == good
    assert main(["calibrate", str(few), "--out", str(out), "--force"]) == 0
    assert json.loads(out.read_text())["verdict"] == "marginal"
    assert (tmp_path / "hand_eye.previous.json").read_bytes() == good


@pytest.mark.parametrize("edit, words", [
    (lambda d: d.update(width=1920, height=1080), "but the intrinsics are for 1920 × 1080"),
    (lambda d: [v.update(flange_xyz=[x / 1000 for x in v["flange_xyz"]]) for v in d["views"]], "look like metres"),
    (lambda d: d["views"][2].update(image="missing.png"), "missing.png not found"),
    (lambda d: d["views"][0].update(flange_quat=[1.0, 0.2, 0.0, 0.0]), "unit quaternion"),
    (lambda d: d["camera"].update(fx=-5), "focal lengths"),
])
def test_bad_captures_are_refused_clearly(captures, tmp_path, capsys, edit, words):
    folder = _copy(captures, tmp_path, edit)
    assert main(["calibrate", str(folder), "--out", str(tmp_path / "he.json")]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err, err
    assert not (tmp_path / "he.json").exists()


def test_rendered_bad_views_are_found_and_the_good_ones_kept(tmp_path):
    """16 rendered views: one robot pose 39 mm off, one image of the board moved 10 mm
    on the flange, one badly blurred image. Exactly those three are left out, and the
    result lies within 1.5 mm / 0.1° of the reprojection optimum of the 13 good views."""
    import cv2

    from ndi_studio.calibration.calibrate import _best_fit, calibrate
    from ndi_studio.calibration.hand_eye import make_transform

    T_bc, T_fb, poses = charuco_cell(n_views=16, seed=8)
    cam = Camera(1400, 1400, 640, 480)
    good = synthesize_captures(tmp_path / "good", T_bc, T_fb, poses, cam, (1280, 960), noise_px=1.0)
    moved = synthesize_captures(tmp_path / "moved", T_bc, T_fb @ make_transform(np.eye(3), [10.0, 0.0, 0.0]),
                                poses, cam, (1280, 960), noise_px=1.0)
    doc = json.loads((good / "captures.json").read_text())
    names = [v["image"] for v in doc["views"]]
    shutil.copyfile(moved / names[6], good / names[6])                 # the board slipped for view 6
    img = cv2.imread(str(good / names[4]), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(good / names[4]), cv2.GaussianBlur(img, (0, 0), 5.0))   # view 4 out of focus
    doc["views"][9]["flange_xyz"][0] += 39.0                          # a wrong robot pose
    (good / "captures.json").write_text(json.dumps(doc))
    cal = calibrate(good)
    assert sorted(v.name for v in cal.views if not v.used) == sorted(names[k] for k in (4, 6, 9)), \
        [(v.name, v.reason) for v in cal.views if not v.used]
    from ndi_studio.calibration.calibrate import CalibrationParams, _detect_views
    from ndi_studio.calibration.hand_eye import load_captures

    d, c, spec = load_captures(good)
    views, obs, pnp = _detect_views(good, d, c, spec, CalibrationParams())
    keep = [k for k, o in enumerate(obs) if o.name not in {names[4], names[6], names[9]}]
    ref, _, _ = _best_fit("eye_to_hand", [obs[k] for k in keep], [pnp[k] for k in keep], c)
    D = cal.transform[:3, :3].T @ ref.X[:3, :3]
    assert np.linalg.norm(cal.transform[:3, 3] - ref.X[:3, 3]) < 1.5
    assert np.degrees(np.linalg.norm(cv2.Rodrigues(np.ascontiguousarray(D))[0])) < 0.1
