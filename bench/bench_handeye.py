"""Hand-eye calibration against a known cell: each closed-form solver, then the refinement.

    python bench/bench_handeye.py [--out docs/bench/handeye.md]

Then the outlier test's recovery study over ``--seeds`` simulated capture sets
(false-drop rate with honest noise; bad views found).

Cases: both setups (eye-to-hand, eye-in-hand), 20 views; the corners projected
exactly with 0.2 px Gaussian noise, and (eye-to-hand) the board rendered into images
with 1 grey level of noise and detected by the project's ChArUco detector. For each of
OpenCV's five AX = XB solvers: the error of its closed form against the known
transform (mm, degrees) and its reprojection RMS; then the refinement started from it.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ndi_studio.atomic import write_text  # noqa: E402
from ndi_studio.calibration.calibrate import CalibrationParams, calibrate, solve  # noqa: E402
from ndi_studio.calibration.camera import Camera  # noqa: E402
from ndi_studio.calibration.charuco import BoardSpec  # noqa: E402
from ndi_studio.calibration.hand_eye import synthesize_captures  # noqa: E402
from tests.helpers.cells import charuco_cell, corner_views, eye_in_hand_cell  # noqa: E402

CAM = Camera(1400.0, 1400.0, 640.0, 480.0, width=1280, height=960)


def _err(T, truth):
    D = np.asarray(T)[:3, :3].T @ truth[:3, :3]
    return (float(np.linalg.norm(np.asarray(T)[:3, 3] - truth[:3, 3])),
            float(np.degrees(np.linalg.norm(cv2.Rodrigues(np.ascontiguousarray(D))[0]))))


def _rows(label, cal, truth):
    out = []
    fin = _err(cal.transform, truth)
    for r in cal.solvers:
        if "failed" in r:
            out.append(f"| {label} | {r['method']} | failed: {r['failed'][:60]} | | | | |")
            continue
        mm, deg = _err(r["transform_closed_form"], truth)
        out.append(f"| {label} | {r['method']} | {mm:.3f} | {deg:.4f} | {r['closed_form_px']:.3f} | "
                   f"{r['refined_px']:.3f} | {fin[0]:.4f} mm, {fin[1]:.5f}° |")
    return out, cal


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "bench" / "handeye.md"))
    ap.add_argument("--seeds", type=int, default=50, help="capture sets per row of the outlier study")
    a = ap.parse_args(argv)
    spec = BoardSpec()
    lines = ["# Hand-eye calibration against a known cell", "",
             "`bench/bench_handeye.py`: 20 views; error of each closed-form solver against the known transform, "
             "its reprojection RMS, and the refinement from its start (all starts reach the same minimum; "
             "the last column is the refined result's error).", "",
             "| case | solver | closed form mm | closed form ° | closed form px | refined px | refined error |",
             "| --- | --- | ---: | ---: | ---: | ---: | --- |"]
    verdicts = []
    for mode, cell in (("eye_to_hand", charuco_cell), ("eye_in_hand", eye_in_hand_cell)):
        X, Y, poses = cell(n_views=20, seed=2)
        cal = solve(*corner_views(mode, X, Y, poses, CAM, spec, noise_px=0.2, seed=7), CAM, spec,
                    CalibrationParams(mode=mode))
        rows, cal = _rows(f"{mode}, corners + 0.2 px", cal, X)
        lines += rows
        verdicts.append((f"{mode}, corners + 0.2 px", cal))
    with tempfile.TemporaryDirectory() as tmp:
        X, Y, poses = charuco_cell(n_views=20, seed=2)
        synthesize_captures(Path(tmp) / "caps", X, Y, poses, Camera(1400, 1400, 640, 480), (1280, 960), noise_px=1.0)
        cal = calibrate(Path(tmp) / "caps")
        rows, cal = _rows("eye_to_hand, rendered images", cal, X)
        lines += rows
        verdicts.append(("eye_to_hand, rendered images", cal))
    icd = ROOT.parent / "shared" / "data" / "handeye_icd"
    if (icd / "captures.json").is_file():
        verdicts.append(("industrial_calibration's 16-view set (real)", calibrate(icd)))
    lines += ["", "The verdicts (`calibration/verdict.py`): cost = √(½ Σ r² / components), the reference's measure "
              "(2-D RMS / 2); chain = mean PnP-against-chain difference; at the part = the camera pose's 1 σ "
              "(the larger of the independent-corner and the view-clustered covariance) at the views' median "
              "distance.", "",
              "| case | verdict | 2-D RMS px | cost px | chain mm / ° (mean) | at the part ± mm (distance) "
              "| camera ± mm / ° | views | reasons |",
              "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    for label, cal in verdicts:
        d, u = cal.to_dict(), cal.uncertainty
        lines.append(f"| {label} | {cal.verdict.quality} | {cal.reprojection_px:.3f} | {d['reference_cost_px']:.3f} | "
                     f"{d['chain_mm_mean']:.2f} / {d['chain_deg_mean']:.3f} | {u.part_mm:.3f} ({u.distance_mm:.0f} mm) | "
                     f"{u.camera_mm:.3f} / {u.camera_deg:.4f} | {cal.views_used} | "
                     f"{'; '.join(cal.verdict.reasons) or '-'} |")
    lines += _recovery(a.seeds)
    text = "\n".join(lines) + "\n"
    write_text(a.out, text)
    print(text)
    return 0


def _recovery(seeds: int) -> list[str]:
    """The outlier test on simulated sets (tests/helpers/handeye_recovery.py): honest
    noise only, then 0-3 bad views of the sizes the tests use, then smaller ones."""
    from tests.helpers.handeye_recovery import trial

    rows = [("honest noise only", dict(n_bad=0)),
            ("0-3 bad views: pose 10-30 mm, board 8-15 mm, blur 6-10 px", {}),
            ("0-3 bad views: pose 4-8 mm, board 3-6 mm, blur 2.5-4 px", dict(pose_mm=(4.0, 8.0), board_mm=(3.0, 6.0),
                                                                           blur_px=(2.5, 4.0)))]
    out = ["", "## The outlier test: does it keep the good views?", "",
           f"`tests/helpers/handeye_recovery.py`, {seeds} seeds per row: 20 views, eye-to-hand, honest noise drawn "
           "per set and per view (corners 0.3–1 px, robot poses 0.2–1 mm and 0.01–0.05°); bad views of the "
           "kinds named (a wrong robot pose, the board moved on the flange, a blurred image). A view is left out "
           "when its corners, predicted by the chain fitted without it, miss by over 4 σ of that fit and the fit "
           "without it is better (F-test, 1 %), or by over 10 σ; a blurred image is left out earlier, its own PnP "
           "pose fitting its corners worse than 2 px.", "",
           "| case | sets | good views | good views dropped (false-drop rate) | bad views | bad views found |",
           "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for label, kw in rows:
        good = false = bad = found = 0
        for seed in range(seeds):
            t = trial(seed, **kw)
            good += 20 - len(t.bad)
            false += len(t.false_drops)
            bad += len(t.bad)
            found += len(t.bad) - len(t.missed)
        rate = f"{false} ({100.0 * false / max(good, 1):.2f} %)"
        out.append(f"| {label} | {seeds} | {good} | {rate} | {bad} | {found} of {bad} |")
    return out


if __name__ == "__main__":
    sys.exit(main())
