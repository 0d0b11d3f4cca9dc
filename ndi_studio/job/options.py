"""What the user chose for one job (:class:`PlanOptions`) and the cell it runs in.

The same dataclass ``ndi-studio plan`` fills from its flags, the window edits and the
batch reads from its manifest. Units mm.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ..config import CellConfig, parse_roi  # noqa: F401 (the --roi / [roi] parser, for the CLI and the window)
from ..errors import NdiError
from ..types import DEFAULT_MESH_SPACING


@dataclass(frozen=True)
class PlanOptions:
    """What the user chose for one plan job (None: take the cell's value or the default).

    method: planner name (see :func:`planners`); units: "mm" | "m" | None (guess);
    roi: (xmin, ymin, zmin, xmax, ymax, zmax) mm, base frame; hand_eye: a path or 4×4;
    scan_width / breadth: probe overrides, mm; spacing: pass point spacing d, mm;
    refine / redundancy / fill: the three tool-path modifiers; rapid: post-process;
    picture: draw scan map; name: RAPID program name; mesh_spacing: a denser point
    cloud is thinned to this spacing (mm) before meshing (None: keep every point) —
    0.5 mm keeps the rounded corners and thin edges the edge passes follow (1 mm lost
    up to 2 % of edge coverage on the samples) and keeps the job under 20 s;
    headlands: passes along the end edges (edge-fit only, :mod:`.headlands`);
    notch_cuts: split the part at the reflex corners of its outline before the
    Morse sweep (:mod:`~ndi_studio.segment.notch_cuts`); accept_remnant: write RAPID even when cleaning
    flags the kept part as a remnant or finds a second part of comparable size
    (:attr:`~.clean.CleanReport.remnant`; without it the plan is written but no RAPID);
    keep_all: every separate piece of the scan larger than a footprint is planned as a
    part of its own in ``parts/part_NN/`` (see :func:`run_plan`); part_at: plan the
    piece with a point nearest this place (mm, base frame) instead of the largest;
    truth: a true surface mesh (mm, base frame; a CAD export or a sample's truth) on
    which the plan is judged too (report.json ``figures_on_true_surface``, the report's
    true scan map).
    """

    method: str = "edgefit"
    units: str | None = None
    roi: tuple[float, ...] | None = None
    hand_eye: Any = None
    scan_width: float | None = None
    breadth: float | None = None
    spacing: float | None = None
    refine: bool = True
    redundancy: bool = True
    fill: bool = True
    rapid: bool = True
    picture: bool = True
    name: str | None = None
    mesh_spacing: float | None = DEFAULT_MESH_SPACING
    headlands: bool = True
    notch_cuts: bool = True
    accept_remnant: bool = False
    keep_all: bool = False
    part_at: tuple[float, float, float] | None = None
    truth: str | None = None


def effective_cell(cell: CellConfig, options: PlanOptions) -> CellConfig:
    """The cell with the probe overrides of ``options`` applied."""
    probe = cell.probe
    if options.scan_width is not None:
        if not (0 < options.scan_width <= 500):
            raise NdiError(f"--scan-width {options.scan_width} must be positive and finite, at most 500 mm")
        probe = dataclasses.replace(probe, scan_width=float(options.scan_width))
    if options.breadth is not None:
        if not (0 < options.breadth <= 200):
            raise NdiError(f"--breadth {options.breadth} must be positive and finite, at most 200 mm")
        probe = dataclasses.replace(probe, breadth=float(options.breadth))
    return dataclasses.replace(cell, probe=probe)
