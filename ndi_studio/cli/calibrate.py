"""`ndi-studio calibrate`: hand-eye calibration of the scanner from ChArUco captures,
refined on every corner, checked view by view, with a verdict."""

from __future__ import annotations

import json
import sys

from ..calibration import SOLVERS as METHODS
from ..config import HAND_EYE_PATH as DEFAULT_PATH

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
    from ..job.calibration import calibrate_captures  # OpenCV and SciPy load only when the command runs

    cal, path, kept = calibrate_captures(args.captures, args.out, mode=args.mode, method=args.method,
                                         min_corners=args.min_corners, accept_poor=args.accept_poor,
                                         force=args.force,
                                         before_write=lambda c: print(c.summary(), file=sys.stderr))
    out = {"out": str(path), **cal.to_dict()}
    if kept is not None:
        out["previous_kept"] = str(kept)
    print(json.dumps(out))
    return 0
