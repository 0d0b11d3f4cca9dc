"""Scan direction: PCA v1, or v2 where that needs fewer passes (beyond the paper).

Units and frames: mm, robot base frame.

The paper scans along the PCA primary direction v1 (:mod:`.directions`). PCA ranks
directions by the spread of the vertices, not by the width the passes must cover: a
cell above a hole — 60 mm along v1, from 40 mm tall in the middle to 65 mm at its
sides — has its widest station across v1 at 65 mm, three passes of a 32 mm probe for
a mean width of about 50 mm, where two passes along v2 would cover its 60 mm. As
Fields2Cover chooses the swath angle that minimises the number of swaths, mode
``"fewest_passes"`` counts the passes both ways (``ceil(widest station / w)``, the
count :mod:`.pass_count` gives the planner) and turns the frame only when v2 saves
at least ``min_saving`` of them (default a quarter: 3 → 2 turns, 7 → 6 does not);
otherwise the paper's v1 stays. (On the sample nosecone, 7 → 6 passes along v2 cut
redundancy from 24.9 to 22.9 % but edge coverage from 99.6 to 97.8 %: a small saving
is not worth leaving the part's long axis.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..surface.directions import ScanAxes, turned
from .pass_count import pass_count, slice_widths

MODES = ("pca", "fewest_passes", "v1", "v2")


@dataclass(frozen=True)
class DirectionChoice:
    """axes: the frame to plan in; passes_v1 / passes_v2: passes needed scanning along
    PCA v1 / v2 (None when not evaluated); turned: the frame is turned (v1' = ±v2)."""

    axes: ScanAxes
    mode: str
    passes_v1: int | None
    passes_v2: int | None
    turned: bool

    def to_dict(self) -> dict[str, Any]:
        return {"mode": self.mode, "passes_along_pca_v1": self.passes_v1, "passes_along_pca_v2": self.passes_v2,
                "turned": self.turned}


def choose_direction(vertices: np.ndarray, triangles: np.ndarray, axes: ScanAxes, scan_width: float,
                     mode: str = "fewest_passes", station_mm: float = 2.0,
                     min_saving: float = 0.25) -> DirectionChoice:
    """The scan frame for a segment (vertices mm, triangles) given its PCA ``axes``:
    turned when scanning along v2 needs at least ``min_saving`` (a fraction) fewer
    passes than along v1. Modes "v1" (= "pca") and "v2" are the operator's choice of
    primary edges: scan along PCA v1, or always along v2 (the frame turned)."""
    if mode in ("pca", "v1"):
        return DirectionChoice(axes, mode, None, None, False)
    if mode == "v2":
        return DirectionChoice(turned(axes), mode, None, None, True)
    alt = turned(axes)
    n = []
    for a in (axes, alt):
        prof = slice_widths(vertices, triangles, a.origin, a.v1, a.v2, station_mm)
        n.append(pass_count(prof.max_width, scan_width))
    turn = n[1] < n[0] and (n[0] - n[1]) >= min_saving * n[0] - 1e-9
    return DirectionChoice(alt if turn else axes, mode, n[0], n[1], bool(turn))
