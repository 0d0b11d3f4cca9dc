"""Hand-eye calibration as ``ndi-studio calibrate`` and the window's Calibrate step run
it: the captures read, the closed forms and the refinement on every corner
(:func:`ndi_studio.calibration.calibrate.calibrate`), the verdict, and the file
written only when it is no worse than the one it replaces
(:func:`ndi_studio.calibration.hand_eye_file.write_calibration`)."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from ..calibration import SOLVERS
from ..calibration.calibrate import Calibration, CalibrationParams, calibrate
from ..calibration.hand_eye import load_captures
from ..calibration.hand_eye_file import write_calibration
from ..config import HAND_EYE_PATH


def calibrate_captures(captures: str | Path, out: str | Path | None = None, *, mode: str | None = None,
                       method: str | None = None, min_corners: int = 8, accept_poor: bool = False,
                       force: bool = False, before_write: Callable[[Calibration], None] | None = None
                       ) -> tuple[Calibration, Path, Path | None]:
    """Calibrate from a capture folder and write the hand-eye file ``out`` (default
    :data:`~ndi_studio.config.HAND_EYE_PATH`). ``mode``: "eye_to_hand" | "eye_in_hand" | None (as
    captures.json says); ``method``: start the refinement from this solver only (None:
    all); ``before_write``: called with the calibration once it is computed, before the
    file is written (the command prints its summary; the window stops accepting a
    cancel there). Returns (the calibration, the file written, the better previous file kept
    instead or None). NdiError on bad captures or a refused write."""
    doc, _, _ = load_captures(captures)
    params = CalibrationParams(mode=mode or doc.get("mode", "eye_to_hand"), min_corners=int(min_corners),
                               methods=(method,) if method else SOLVERS)
    cal = calibrate(captures, params)
    if before_write is not None:
        before_write(cal)
    path, kept = write_calibration(cal, captures, Path(out) if out else HAND_EYE_PATH,
                                   accept_poor=accept_poor, force=force)
    return cal, path, kept
