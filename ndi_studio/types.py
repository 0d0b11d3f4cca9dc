"""Plain data passed between stages (noether's vocabulary).

A *waypoint* is a pose on the part surface, a :class:`Pass` is an ordered list of
waypoints the probe runs in one go, a :class:`SegmentPlan` is the passes of one
surface segment, and a :class:`Plan` is every segment in the order the robot runs it.

Frames and units (see ``shared/coverage-model.md``): everything is in the robot base
frame of the IRB-120, in millimetres. A waypoint's origin lies **on the part
surface**; its x axis is the direction of travel, z the surface normal pointing out of
the part towards the probe, y = z × x. Quaternions are unit, **w first**.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: the default probe (mm): the one source of the defaults of every parameter that
#: depends on it (the cell file sets the real one)
DEFAULT_SCAN_WIDTH = 32.0
#: the spacing a scan is thinned to before meshing, mm (ndi-studio plan --mesh-spacing)
DEFAULT_MESH_SPACING = 0.5
DEFAULT_BREADTH = 10.0
DEFAULT_STANDOFF = 10.0


@dataclass(frozen=True)
class ProbeSpec:
    """A linear phased-array probe with a water column.

    scan_width: functional width of the inspected strip across the pass, mm.
    breadth: footprint length along the pass, mm.
    standoff: water-column height between probe face and part, mm.
    """

    scan_width: float = DEFAULT_SCAN_WIDTH
    breadth: float = DEFAULT_BREADTH
    standoff: float = DEFAULT_STANDOFF

    def to_dict(self) -> dict[str, float]:
        return {"scan_width": float(self.scan_width), "breadth": float(self.breadth), "standoff": float(self.standoff)}

    def point_spacing(self, spacing: float | None) -> float:
        """The pass point spacing d, mm (None: the breadth), checked 0 < d ≤ breadth (a
        wider step would leave a gap between consecutive footprints)."""
        from .errors import NdiError

        d = float(self.breadth if spacing is None else spacing)
        if not (d > 0 and math.isfinite(d)):
            raise NdiError(f"the pass point spacing must be a positive length, got {d}", "give --spacing in mm, e.g. 10")
        if d > self.breadth + 1e-9:
            raise NdiError(f"the pass point spacing {d:g} mm is larger than the probe breadth {self.breadth:g} mm",
                           "use a spacing no greater than the breadth (the default is the breadth)")
        return d


#: what made a pass (:attr:`Pass.kind`; plan.json's per-pass ``kind``)
PASS_KINDS = ("planned", "supplementary")


@dataclass
class Pass:
    """One pass: N on-surface poses in travel order.

    points: (N, 3) float, mm, base frame. quats: (N, 4) float, unit, w first.
    scan: (N,) bool; a move inspects only if both its end points have scan True.
    kind: what made it — ``"planned"`` (the planner's passes and edge passes) or
    ``"supplementary"`` (a fill pass for an area the plan left uncovered, or a loop
    around an obstacle); every pass derived from it (cut, reversed, tilted) keeps it.
    """

    points: np.ndarray
    quats: np.ndarray
    scan: np.ndarray
    kind: str = "planned"

    def __post_init__(self) -> None:
        self.points = np.asarray(self.points, dtype=float).reshape(-1, 3)
        self.quats = np.asarray(self.quats, dtype=float).reshape(-1, 4)
        self.scan = np.asarray(self.scan, dtype=bool).reshape(-1)
        if not (len(self.points) == len(self.quats) == len(self.scan)):
            raise ValueError(
                f"pass arrays differ in length: points {len(self.points)}, quats {len(self.quats)}, scan {len(self.scan)}"
            )

    def __len__(self) -> int:
        return len(self.points)

    def copy(self) -> "Pass":
        return Pass(self.points.copy(), self.quats.copy(), self.scan.copy(), self.kind)

    def like(self, points, quats, scan) -> "Pass":
        """A pass derived from this one (same kind)."""
        return Pass(points, quats, scan, self.kind)

    def rotations(self) -> np.ndarray:
        """(N, 3, 3) rotation matrices whose columns are the pose's x, y, z axes."""
        from .geometry import quat_to_matrix

        return quat_to_matrix(self.quats)


@dataclass
class SegmentPlan:
    """The passes of one surface segment, in run order, plus free-form diagnostics."""

    id: int
    passes: list[Pass] = field(default_factory=list)
    diagnostics: dict[str, Any] = field(default_factory=dict)


@dataclass
class Plan:
    """A whole inspection plan: probe and segments in the order the robot runs them.

    ``extras`` holds additional top-level plan.json keys (metrics, parameters,
    provenance); they are written and read back unchanged.
    """

    probe: ProbeSpec
    segments: list[SegmentPlan] = field(default_factory=list)
    extras: dict[str, Any] = field(default_factory=dict)

    def passes(self) -> list[Pass]:
        """All passes in run order."""
        return [p for s in self.segments for p in s.passes]

    @property
    def n_points(self) -> int:
        return sum(len(p) for p in self.passes())
