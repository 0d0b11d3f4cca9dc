"""Writing segments to a folder: ``segment_NN.ply`` and ``segments.json``.

Schema ``ndi-studio/segments@1``: per segment the file, area (mm²), boundary length
(mm), PCA axes (base frame), eigenvalues (mm²) and extent (mm), whether it passed the
planner's preconditions and why not. Deterministic (no timings). Old
``segment_NN.ply`` files of an earlier run in the folder are removed.
"""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

from ..atomic import write_text
from ..errors import NdiError
from ..meshio import write_triangle_mesh
from .decomposition import SegmentParams

SCHEMA = "ndi-studio/segments@1"
_SEGMENT_FILE = re.compile(r"^segment_\d{2,}\.ply$")

log = logging.getLogger(__name__)


def segments_document(segments, report, source: str, params: SegmentParams) -> dict:
    """The segments.json document (deterministic: no timings)."""
    rep = report.to_dict() if report is not None else {}
    rep.pop("seconds", None)
    return {
        "schema": SCHEMA,
        "units": "mm",
        "frame": "robot_base",
        "source": source,
        "probe_width_mm": float(params.scan_width),
        "min_cell_area_mm2": float(params.cell_area_threshold()),
        "segments": [dict(file=f"segment_{s.id:02d}.ply", **s.to_dict()) for s in segments],
        "report": rep,
    }


def write_segments(out: str | Path, segments, report, source: str, params: SegmentParams) -> Path:
    """Write every segment mesh and segments.json into ``out``; return the JSON path."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise NdiError(f"{out} exists and is not a folder", "choose another output folder")
    out.mkdir(parents=True, exist_ok=True)
    names = set()
    for s in segments:
        name = f"segment_{s.id:02d}.ply"
        write_triangle_mesh(s.mesh, out / name)
        names.add(name)
    for old in sorted(out.iterdir()):
        if _SEGMENT_FILE.match(old.name) and old.name not in names:
            old.unlink()
            log.info("removed %s from an earlier run", old)
    doc = segments_document(segments, report, source, params)
    return write_text(out / "segments.json", json.dumps(doc, indent=1, allow_nan=False) + "\n")
