"""Writing ``hand_eye.json``: the calibration, what it was made from, and its verdict.

The document (eye-to-hand: schema ``ndi-studio/hand_eye@1`` with ``T_base_camera``, read
by the import step; eye-in-hand: ``ndi-studio/hand_eye_flange@1`` with
``T_flange_camera``) also holds ``verdict``, ``quality`` (the figures, reasons and
advice), ``T_board`` (the other unknown), the board, the intrinsics, the per-view
table, the closed-form solvers' figures, the date, the software version and the
sha256 of captures.json and of every image.

Rules: a ``poor`` calibration is refused (nothing written) unless ``accept_poor``; an
existing file whose verdict is better is not replaced unless ``force``; a replaced
file is kept beside the new one as ``hand_eye.previous.json``.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import shutil
from dataclasses import asdict
from pathlib import Path
from typing import Any

from .. import __version__
from ..atomic import write_text
from ..errors import NdiError
from ..scan.handeye_frame import hand_eye_to_dict
from .calibrate import Calibration

RANK = {"good": 2, "marginal": 1, "poor": 0}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def calibration_document(cal: Calibration, captures: str | Path) -> dict[str, Any]:
    """The JSON document of a calibration made from the folder ``captures``."""
    folder = Path(captures)
    extra = {
        "verdict": cal.verdict.quality,
        "quality": cal.to_dict(),
        "T_board": cal.board.tolist(),
        "T_board_is": "T_flange_board" if cal.mode == "eye_to_hand" else "T_base_board",
        "board": asdict(cal.spec),
        "camera": {**asdict(cal.camera), "dist": list(cal.camera.dist)},
        "views": [v.to_dict() for v in cal.views],
        "captures": str(folder),
        "checksums": {"captures.json": _sha256(folder / "captures.json"),
                      **{v.name: _sha256(folder / v.name) for v in cal.views if (folder / v.name).is_file()}},
        "date": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "software": f"ndi-studio {__version__}",
    }
    if cal.mode == "eye_to_hand":
        return hand_eye_to_dict(cal.transform, "mm", method=extra["quality"]["method"], **extra)
    return {"schema": "ndi-studio/hand_eye_flange@1", "T_flange_camera": cal.transform.tolist(), "units": "mm",
            **extra}


def existing_verdict(path: Path) -> str | None:
    """The verdict of the file at ``path`` ("unknown" for one without a verdict), None if absent."""
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return "unknown"
    v = doc.get("verdict") if isinstance(doc, dict) else None
    return v if v in RANK else "unknown"


def write_calibration(cal: Calibration, captures: str | Path, path: str | Path, *, accept_poor: bool = False,
                      force: bool = False) -> tuple[Path, Path | None]:
    """Write the calibration to ``path`` by the rules of the module; returns (path, the
    previous file kept beside it or None). Raises NdiError when refused."""
    path = Path(path)
    q = cal.verdict.quality
    if q == "poor" and not accept_poor:
        raise NdiError("the calibration is poor, nothing written:\n  " + "\n  ".join(cal.verdict.reasons)
                       + ("\nwhat to do:\n  " + "\n  ".join(cal.verdict.advice) if cal.verdict.advice else ""),
                       "fix the captures and calibrate again (--accept-poor writes it anyway, for a look at its "
                       "figures; mesh and plan refuse a poor calibration)")
    old = existing_verdict(path)
    if old is not None and old != "unknown" and RANK[old] > RANK[q] and not force:
        raise NdiError(f"{path} holds a {old} calibration and this one is {q}: not replaced",
                       "pass --force to replace it (it is kept as hand_eye.previous.json), or --out another file")
    kept = None
    if old is not None:
        kept = path.with_name(path.stem + ".previous" + path.suffix)
        shutil.copy2(path, kept)
    write_text(path, json.dumps(calibration_document(cal, captures), indent=1) + "\n")
    return path, kept
