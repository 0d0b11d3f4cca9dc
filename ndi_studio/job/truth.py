"""``--truth``: the true surface checked against the scan before the job plans (issue 38).

The true surface is given in mm in the robot base frame. One in metres was judged
silently — "0.0 % covered, 0.046 mm²" — after a whole job. So once the scan is loaded
(:func:`check_truth`, mm, base frame) the two are compared: bounding-box diagonals a
factor near 1000 apart are a unit mistake, sizes further apart than
:attr:`TruthCheck.max_ratio` or boxes that do not overlap are the wrong file or the
wrong frame — each a user error, before any planning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import NdiError


@dataclass(frozen=True)
class TruthCheck:
    """How far the true surface may be from the scan.

    max_ratio: the largest factor between the two bounding-box diagonals (the scan
    holds the table and fixtures around the part; a --roi may keep a piece of it);
    unit_band: a factor within this many times of 1000 (or 1/1000) is named a
    mm/metre mistake; margin: the boxes may miss each other by this fraction of the
    scan's diagonal (mm/mm) and still count as overlapping.
    """

    max_ratio: float = 20.0
    unit_band: float = 3.0
    margin: float = 0.05


def _box(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(min corner, max corner, diagonal) of an (N, 3) array, its units."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    return lo, hi, float(np.linalg.norm(hi - lo))


def truth_mismatch(truth: np.ndarray, scan: np.ndarray, check: TruthCheck = TruthCheck()) -> tuple[str, str] | None:
    """(what is wrong, what to do) when the true surface's vertices ``truth`` cannot be
    the part scanned as ``scan`` (both (N, 3), mm, base frame); None when they fit."""
    tlo, thi, td = _box(truth)
    slo, shi, sd = _box(scan)
    sizes = f"the true surface is {td:.4g} mm across, the scan {sd:.4g} mm"
    if td <= 0 or sd <= 0:
        return f"{sizes}: one of them has no extent", "give the true surface of the scanned part"
    ratio = td / sd
    if abs(math.log10(ratio) + 3) <= math.log10(check.unit_band):
        return (f"{sizes}: the true surface is about 1000 times smaller, so it is most likely in metres",
                "give the true surface in mm (scale it by 1000, or export the CAD in mm)")
    if abs(math.log10(ratio) - 3) <= math.log10(check.unit_band):
        return (f"{sizes}: the true surface is about 1000 times larger (in µm, or the scan in metres read as mm?)",
                "give the true surface in mm, and check the scan's --units")
    if not 1 / check.max_ratio <= ratio <= check.max_ratio:
        return (f"{sizes}: {ratio:.3g} times the size, no true surface of this part",
                "give the true surface of the scanned part, in mm")
    gap = np.maximum(tlo - shi, slo - thi)                  # per axis: > 0 where the boxes miss each other
    if (gap > check.margin * sd).any():
        return (f"the true surface ({_span(tlo, thi)}) does not overlap the scan ({_span(slo, shi)}) in the base frame",
                "give the true surface in the robot base frame (the frame the scan is in after the hand-eye "
                "calibration)")
    return None


def _span(lo: np.ndarray, hi: np.ndarray) -> str:
    return "x {:.0f}..{:.0f}, y {:.0f}..{:.0f}, z {:.0f}..{:.0f} mm".format(*np.ravel(np.column_stack([lo, hi])))


def check_truth(job) -> None:
    """Refuse ``job.options.truth`` (NdiError) when it does not fit the loaded scan
    (:func:`truth_mismatch`); nothing when there is no truth."""
    if not job.options.truth or job.scan is None:
        return
    from ..meshio import read_triangle_mesh

    path = Path(job.options.truth)
    vertices = np.asarray(read_triangle_mesh(path).vertices)
    why = truth_mismatch(vertices, np.asarray(job.scan.points))
    if why is not None:
        raise NdiError(f"--truth {path.name}: {why[0]}", why[1])
