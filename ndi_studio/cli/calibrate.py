"""`ndi-studio calibrate`: hand-eye calibration of the scanner from ChArUco captures."""

from __future__ import annotations

import json
from pathlib import Path

from ..atomic import write_text
from ..calibration.hand_eye import METHODS, HandEyeParams, calibrate_folder, load_captures
from ..scan.handeye_frame import DEFAULT_PATH, hand_eye_to_dict

NAME = "calibrate"
HELP = "hand-eye calibration (OpenCV calibrateHandEye) from a folder of ChArUco captures"
EXAMPLE = "ndi-studio calibrate captures/ --out calibration/hand_eye.json"


def add_arguments(p) -> None:
    p.add_argument("captures", help="folder with captures.json (camera, board, flange poses) and the images")
    p.add_argument("--out", default=str(DEFAULT_PATH), help=f"hand-eye file to write (default {DEFAULT_PATH})")
    p.add_argument("--mode", choices=("eye_to_hand", "eye_in_hand"), help="default: as captures.json says")
    p.add_argument("--method", choices=sorted(METHODS), default="park", help="AX=XB solver (default park)")
    p.add_argument("--min-corners", type=int, default=8, help="drop views with fewer corners (default 8)")


def run(args) -> int:
    doc, _, _ = load_captures(args.captures)
    params = HandEyeParams(mode=args.mode or doc.get("mode", "eye_to_hand"), method=args.method,
                           min_corners=args.min_corners)
    res = calibrate_folder(args.captures, params)
    if res.mode == "eye_to_hand":
        out = hand_eye_to_dict(res.transform, "mm", method=res.method, quality=res.to_dict(),
                               captures=str(Path(args.captures)))
        write_text(args.out, json.dumps(out, indent=1) + "\n")
    else:
        out = {"schema": "ndi-studio/hand_eye_flange@1", "T_flange_camera": res.transform.tolist(),
               "units": "mm", "quality": res.to_dict()}
        write_text(args.out, json.dumps(out, indent=1) + "\n")
    print(json.dumps({"out": str(args.out), **res.to_dict()}))
    return 0
