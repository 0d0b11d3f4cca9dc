"""The simulated scanner's settings (:class:`ScanParams`) and the point labels it
writes, apart from the scanner itself so the command line can show the defaults
without loading the ray caster. Units: mm."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import NdiError

LABEL_PART, LABEL_FIXTURE, LABEL_TABLE = 0, 1, 2


@dataclass(frozen=True)
class ScanParams:
    """Scanner settings (mm). ``spacing``: ray grid pitch at the part's mid height;
    ``noise``: Gaussian sigma per axis; ``outlier_fraction``: share of points with a
    wrong depth; ``seed``: RNG seed; ``table``: add table and fixture.

    Artefacts (defaults off): ``dropouts``: discs of missing points ``(x, y, diameter)``
    mm, base frame; ``n_random_dropouts`` further discs of diameters uniform in
    ``dropout_diameters`` (mm) centred on random hits; ``steep_angle`` (degrees, 90 =
    off) and ``steep_keep`` (probability in [0, 1], 1 = off): thinning of part hits whose
    normal is steeper than ``steep_angle``."""

    spacing: float = 0.5
    noise: float = 0.05
    outlier_fraction: float = 0.001
    seed: int = 0
    table: bool = False
    #: further fixtures in the cell (clamps, locating posts): boxes (x0, y0, z0, x1, y1, z1) mm
    fixtures: tuple[tuple[float, float, float, float, float, float], ...] = ()
    camera_height: float = 1000.0
    table_margin: float = 90.0
    table_drop: float = 60.0
    part_thickness: float = 3.0
    max_rays: int = 20_000_000
    dropouts: tuple[tuple[float, float, float], ...] = ()
    n_random_dropouts: int = 0
    dropout_diameters: tuple[float, float] = (1.0, 10.0)
    steep_angle: float = 90.0
    steep_keep: float = 1.0

    def __post_init__(self) -> None:
        def bad(name, value, want):
            raise NdiError(f"scan parameter {name} = {value!r} is invalid", f"give {want}")

        for name in ("spacing", "noise", "outlier_fraction", "camera_height", "table_margin", "table_drop",
                     "part_thickness"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                bad(name, v, "a finite number")
        if self.spacing < 0.01:
            bad("spacing", self.spacing, "a spacing of at least 0.01 mm (0.5 is typical)")
        if self.noise < 0:
            bad("noise", self.noise, "a sigma of 0 mm or more (0.05 is typical)")
        if not 0.0 <= self.outlier_fraction <= 0.5:
            bad("outlier_fraction", self.outlier_fraction, "a fraction between 0 and 0.5 (0.001 is typical)")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            bad("seed", self.seed, "a non-negative integer")
        if self.camera_height < 100.0:
            bad("camera_height", self.camera_height, "at least 100 mm above the part")
        if self.table_margin < 0 or self.part_thickness < 0:
            bad("table_margin/part_thickness", (self.table_margin, self.part_thickness), "values of 0 mm or more")
        if self.table_drop <= self.part_thickness + 1.0:
            bad("table_drop", self.table_drop, "a drop more than part_thickness + 1 mm")
        drops = np.asarray(self.dropouts, dtype=float).reshape(-1, 3) if len(self.dropouts) else np.zeros((0, 3))
        if not np.all(np.isfinite(drops)) or np.any(drops[:, 2] <= 0):
            bad("dropouts", self.dropouts, "(x, y, diameter) triples, finite, diameter > 0 mm")
        if isinstance(self.n_random_dropouts, bool) or not isinstance(self.n_random_dropouts, (int, np.integer)) \
                or self.n_random_dropouts < 0:
            bad("n_random_dropouts", self.n_random_dropouts, "a non-negative integer")
        d = self.dropout_diameters
        if len(d) != 2 or not all(math.isfinite(x) for x in d) or not 0 < d[0] <= d[1]:
            bad("dropout_diameters", d, "(min, max) with 0 < min <= max, mm")
        if not math.isfinite(self.steep_angle) or not 0.0 <= self.steep_angle <= 90.0:
            bad("steep_angle", self.steep_angle, "an angle between 0 and 90 degrees (90 = off)")
        if not math.isfinite(self.steep_keep) or not 0.0 <= self.steep_keep <= 1.0:
            bad("steep_keep", self.steep_keep, "a probability between 0 and 1 (1 = off)")
