"""What a saved session folder holds and where (:mod:`.session_store` writes and reads
it): the schema, the names of session.json, the inputs' and the results' files, the
steps re-run on opening, and the checks of a name saved in session.json (never a path
outside the folder)."""

from __future__ import annotations

from pathlib import Path, PurePosixPath
from typing import Any

from ..errors import NdiError

SCHEMA = "ndi-studio/session@1"
SCHEMA_PREFIX = "ndi-studio/session@"
SESSION_FILE = "session.json"
INPUTS = "inputs"
RESULTS = "results"
HAND_EYE_NAME = "hand_eye"
CELL_NAME = "cell.toml"
#: the steps re-run on opening (deterministic); plan and refine are restored from files
RERUN_STEPS = ("scan", "mesh", "segment")
RESULT_STEPS = ("scan", "mesh", "segment", "plan", "refine", "robot")
RESULT_FILES = {"plan_planned": f"{RESULTS}/plan_planned.json", "plan": f"{RESULTS}/plan.json",
                "figures": f"{RESULTS}/figures.json", "refine_report": f"{RESULTS}/refine_report.json",
                "robot_preview": f"{RESULTS}/robot_preview.json"}
#: relative tolerance on a segment's area between the saved and the re-made segmentation
AREA_RTOL = 0.01
OPEN_HINT = "open the scan anew (Scan step) and plan again"


def corrupt(folder: Path, what: str) -> NdiError:
    """The error for a session folder whose session.json is damaged (``what`` is wrong)."""
    return NdiError(f"{folder / SESSION_FILE} is corrupt: {what}", "open an earlier copy, or open the scan anew")


def inside(folder: Path, rel: Any, what: str) -> Path:
    """``folder / rel`` for a relative name saved in session.json (never outside it)."""
    p = PurePosixPath(str(rel))
    if not isinstance(rel, str) or not rel or p.is_absolute() or ".." in p.parts:
        raise corrupt(folder, f"{what} {rel!r} is not a name inside the folder")
    return folder / p
