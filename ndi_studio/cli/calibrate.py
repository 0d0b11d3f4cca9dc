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


def run(args) -> int:
    doc, _, _ = load_captures(args.captures)
    params = CalibrationParams(mode=args.mode or doc.get("mode", "eye_to_hand"), min_corners=args.min_corners,
                               methods=(args.method,) if args.method else tuple(METHODS))
    cal = calibrate(args.captures, params)
    print(cal.summary(), file=sys.stderr)
    path, kept = write_calibration(cal, args.captures, args.out, accept_poor=args.accept_poor, force=args.force)
    out = {"out": str(path), **cal.to_dict()}
    if kept is not None:
        out["previous_kept"] = str(kept)
    print(json.dumps(out))
    return 0
