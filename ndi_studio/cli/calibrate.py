"""`ndi-studio calibrate`: hand-eye calibration of the scanner from ChArUco captures,
refined on every corner, checked view by view, with a verdict."""

from __future__ import annotations

import json
import sys

from ..calibration.calibrate import CalibrationParams, calibrate
from ..calibration.hand_eye import METHODS, load_captures
from ..calibration.hand_eye_file import write_calibration
from ..scan.handeye_frame import DEFAULT_PATH

NAME = "calibrate"
HELP = "hand-eye calibration from a folder of ChArUco captures: closed forms, refinement, per-view checks, verdict"
EXAMPLE = "ndi-studio calibrate captures/ --out calibration/hand_eye.json"


def add_arguments(p) -> None:
    p.add_argument("captures", help="folder with captures.json (camera, board, flange poses) and the images")
    p.add_argument("--out", default=str(DEFAULT_PATH), help=f"hand-eye file to write (default {DEFAULT_PATH})")
    p.add_argument("--mode", choices=("eye_to_hand", "eye_in_hand"), help="default: as captures.json says")
    p.add_argument("--method", choices=sorted(METHODS),
                   help="start the refinement from this closed-form AX=XB solver only (default: all five)")
    p.add_argument("--min-corners", type=int, default=8, help="drop views with fewer corners (default 8)")
    p.add_argument("--accept-poor", action="store_true",
                   help="write a poor calibration anyway (for its figures; mesh and plan refuse it)")
    p.add_argument("--force", action="store_true", help="replace a better calibration in --out")


def summary(cal) -> str:
    """What the technician reads: the verdict, the figures, each view, what to do."""
    d = cal.to_dict()
    lines = [f"hand-eye calibration ({cal.mode}): {cal.verdict.quality.upper()}",
             f"  reprojection {d['reprojection_px']:.3f} px over {cal.views_used} views "
             f"(closed form {d['initial_reprojection_px']:.3f} px); camera position ± {d['std_mm']:.3f} mm, "
             f"± {d['std_deg']:.4f}°; rotation diversity {d['rotation_diversity_deg']:.0f}°"]
    lines += [f"  why: {r}" for r in cal.verdict.reasons]
    if cal.refined.correlations:
        lines.append("  correlated: " + ", ".join(f"{a}–{b} {c:+.2f}" for a, b, c in cal.refined.correlations))
    lines.append("  view                      corners  PnP px  calib px  chain mm  chain °")
    for v in cal.views:
        f = (lambda x, spec: "-" if x is None else format(x, spec))
        lines.append(f"  {v.name[:24]:<24} {v.corners:>8}  {f(v.pnp_px, '6.3f'):>6}  {f(v.reprojection_px, '8.3f'):>8}"
                     f"  {f(v.chain_mm, '8.3f'):>8}  {f(v.chain_deg, '7.3f'):>7}"
                     + ("" if v.used else f"  DROPPED: {v.reason}"))
    lines += [f"  to do: {a}" for a in cal.verdict.advice]
    return "\n".join(lines)


def run(args) -> int:
    doc, _, _ = load_captures(args.captures)
    params = CalibrationParams(mode=args.mode or doc.get("mode", "eye_to_hand"), min_corners=args.min_corners,
                               methods=(args.method,) if args.method else tuple(METHODS))
    cal = calibrate(args.captures, params)
    print(summary(cal), file=sys.stderr)
    path, kept = write_calibration(cal, args.captures, args.out, accept_poor=args.accept_poor, force=args.force)
    out = {"out": str(path), **cal.to_dict()}
    if kept is not None:
        out["previous_kept"] = str(kept)
    print(json.dumps(out))
    return 0
