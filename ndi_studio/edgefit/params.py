"""The edge-fit planner's parameters, one dataclass per step (lengths mm, angles
degrees): the Bézier edge fits (:class:`BezierFitParams`), corners and primary edges
(:class:`CornerParams`), and the whole (:class:`EdgeFitParams`: the pass layout of
:mod:`.passes`, the headlands of :mod:`.headlands`, the scan direction of
:mod:`.scan_direction`), with the flat keys plan.json holds."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import NdiError
from ..types import ProbeSpec
from .headlands import HeadlandParams
from .passes import PassParams
from .scan_direction import MODES as SCAN_DIRECTION_MODES

Override = int | tuple[float, float, float]


@dataclass(frozen=True)
class BezierFitParams:
    """The Bézier fits of the primary edges (:mod:`.bezier`), mm.

    orders: orders tried for each edge; the lowest whose RMS residual is within
      ``rel_tol`` of the best (or below ``rms_target_mm``) is kept.
    tolerance_mm / max_order: an edge whose best fit of ``orders`` leaves a residual
      over the tolerance (a wavy or S-shaped edge with several inflections) is fitted
      with higher orders, up to ``max_order``, until it is within it (or the fit stops
      improving); ``within_tolerance`` in the diagnostics.
    sample_mm: spacing of the edge points used in the fit (the paper's t_j).
    min_forward: the fits run forward along +v1, advancing at least this fraction of
      their mean rate (0: an edge's rounded ends may run across v1, a fallback split).
    """

    orders: tuple[int, ...] = (3, 4, 5, 6, 7)
    sample_mm: float = 1.0
    rms_target_mm: float = 0.05
    rel_tol: float = 0.05
    tolerance_mm: float = 1.0
    max_order: int = 16
    min_forward: float = 0.0


@dataclass(frozen=True)
class CornerParams:
    """Corners and primary edges on the boundary (:mod:`.corners`, :mod:`.primary_edges`),
    mm and degrees.

    window_mm: arc length on each side of a boundary vertex over which its turning angle
      is measured; min_turn_deg: turn that makes a corner.
    overrides: operator corners — vertex ids of the input mesh, or base-frame points
      (x, y, z) snapped to the boundary within ``snap_mm``.
    trim_mm: the stretch of E1/E2 this close to a corner (where a rounded corner turns
      the edge) is not used to place the shifted edge passes; they continue smoothly
      there and are trimmed by the footprint test.
    edge_max_angle_deg: an edge "runs along v1" if its chord is within this of ±v1 (also
      the pass step's ``max_angle_deg``).
    """

    window_mm: float = 10.0
    min_turn_deg: float = 30.0
    overrides: tuple[Override, ...] = ()
    snap_mm: float = 10.0
    trim_mm: float = 5.0
    edge_max_angle_deg: float = 45.0


def _default_passes() -> PassParams:
    # the planner's pass layout: neighbouring passes 1 mm into each other's footprint
    return PassParams(pass_overlap_mm=1.0)


@dataclass(frozen=True)
class EdgeFitParams:
    """Parameters of the edge-fit planner, one group per step (lengths mm, angles
    degrees).

    spacing: d, arc length between pass points; None → the probe breadth (d ≤ b).
    fit: the Bézier edge fits (:class:`BezierFitParams`); corners: corners and primary
      edges (:class:`CornerParams`); passes: the passes between the edges and their
      sampling (:class:`~.passes.PassParams`; its ``spacing_mm`` and ``max_angle_deg``
      are set from ``spacing`` and ``corners.edge_max_angle_deg``: :meth:`pass_params`);
      headlands: a pass along each end edge (:class:`~.headlands.HeadlandParams`).
    width_station_mm: spacing of the slicing planes for the curvilinear width.
    normal_radius_mm: the pose z is the area-weighted normal of the triangles within
      this radius of the on-surface point (0: the hit triangle's 1-ring only).
    up: the side the probe comes from (segments face up), base frame.
    isotropy_tol: (λ1 − λ2)/λ1 below which v1 is set along base +x.
    direction: "fewest_passes" (default: scan along PCA v2 instead of v1 where that
      needs a quarter fewer passes or more, :mod:`.scan_direction`), "pca" or "v1"
      (the paper: v1) or "v2" (always along v2: the operator chose the other pair of
      primary edges).

    ``to_dict`` writes the flat keys plan.json has always held (``bezier_orders``,
    ``corner_window_mm``, ``pass_overlap_mm``, ``headland_overhang_mm``, …).
    """

    spacing: float | None = None
    fit: BezierFitParams = field(default_factory=BezierFitParams)
    corners: CornerParams = field(default_factory=CornerParams)
    passes: PassParams = field(default_factory=_default_passes)
    headlands: HeadlandParams = field(default_factory=HeadlandParams)
    width_station_mm: float = 2.0
    normal_radius_mm: float = 2.5
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    isotropy_tol: float = 0.05
    direction: str = "fewest_passes"

    def pass_params(self, d: float) -> PassParams:
        """The pass step's parameters (:mod:`.passes`) for the arc-length spacing ``d``, mm."""
        return replace(self.passes, spacing_mm=d, max_angle_deg=self.corners.edge_max_angle_deg)

    def spacing_for(self, probe: ProbeSpec) -> float:
        """The arc-length step d for this probe, checked against d ≤ b."""
        return probe.point_spacing(self.spacing)

    def check(self, probe: ProbeSpec) -> None:
        """Raise NdiError on values that make no sense."""
        if not (probe.scan_width > 0 and probe.breadth > 0):
            raise NdiError(f"the probe needs a positive scan width and breadth, got w = {probe.scan_width}, "
                           f"b = {probe.breadth}", "fix [probe] in the cell file or --scan-width/--breadth")
        self.spacing_for(probe)
        fit, cor, pas = self.fit, self.corners, self.passes
        if not fit.orders or min(fit.orders) < 2:
            raise NdiError(f"Bézier orders must be integers ≥ 2, got {fit.orders}", "use e.g. (3, 4, 5, 6, 7)")
        for name, v in (("corners.window_mm", cor.window_mm), ("width_station_mm", self.width_station_mm),
                        ("passes.shift_step_mm", pas.shift_step_mm), ("passes.cross_step_mm", pas.cross_step_mm),
                        ("fit.sample_mm", fit.sample_mm)):
            if not (v > 0 and math.isfinite(v)):
                raise NdiError(f"planner parameter {name} must be positive, got {v}", "use the default")
        if not (isinstance(fit.max_order, int) and fit.max_order >= max(fit.orders)):
            raise NdiError(f"fit.max_order must be an integer ≥ the largest of fit.orders, got "
                           f"{fit.max_order}", "use the default (16)")
        for name, v in (("corners.trim_mm", cor.trim_mm), ("passes.end_margin_mm", pas.end_margin_mm),
                        ("passes.min_pass_mm", pas.min_pass_mm), ("fit.rms_target_mm", fit.rms_target_mm),
                        ("fit.rel_tol", fit.rel_tol), ("normal_radius_mm", self.normal_radius_mm),
                        ("fit.tolerance_mm", fit.tolerance_mm)):
            if not (v >= 0 and math.isfinite(v)):
                raise NdiError(f"planner parameter {name} must be zero or positive, got {v}", "use the default")
        for name, v in (("fit.min_forward", fit.min_forward), ("passes.min_forward", pas.min_forward)):
            if not (0 <= v < 1):
                raise NdiError(f"planner parameter {name} must be in [0, 1), got {v}", "use the default")
        r = pas.min_turn_radius_mm
        if r is not None and not (r > 0 and math.isfinite(r)):
            raise NdiError(f"passes.min_turn_radius_mm must be a positive length, got {r}",
                           "use the default (None: the scan width)")
        if pas.extend_mm is not None and not (pas.extend_mm >= 0 and math.isfinite(pas.extend_mm)):
            raise NdiError(f"planner parameter passes.extend_mm must be zero or positive, got {pas.extend_mm}",
                           "use the default (None)")
        self.headlands.check(probe)
        w = probe.scan_width        # the limits are fractions of the probe's width
        if not (0 <= pas.edge_overhang_mm < 0.05 * w and math.isfinite(pas.edge_overhang_mm)):
            raise NdiError(f"planner parameter passes.edge_overhang_mm must be in [0, 0.05 w) = [0, {0.05 * w:g}) mm, "
                           f"got {pas.edge_overhang_mm}",
                           "use 0-1 mm: more than 5 % of the footprint off the part loses the column")
        v = pas.pass_overlap_mm
        if v is not None and not (0 <= v < 0.5 * w and math.isfinite(v)):
            raise NdiError(f"planner parameter passes.pass_overlap_mm must be in [0, w/2) = [0, {0.5 * w:g}) mm, "
                           f"got {v}", "use the default (1 mm) or None for evenly split spacing")
        if pas.spacing_mode not in ("auto", "offset", "middle", "edges", "fraction"):
            raise NdiError(f"spacing_mode must be 'auto', 'offset', 'middle', 'edges' or 'fraction', got "
                           f"{pas.spacing_mode!r}", "use 'auto' (the default), 'middle', 'offset', 'edges' or 'fraction'")
        if self.direction not in SCAN_DIRECTION_MODES:
            raise NdiError(f"direction must be one of {', '.join(SCAN_DIRECTION_MODES)}, got {self.direction!r}",
                           "use 'fewest_passes' (the default) or 'pca' (the paper's v1)")
        if not 0 < cor.min_turn_deg < 180:
            raise NdiError(f"corners.min_turn_deg must be between 0 and 180, got {cor.min_turn_deg}",
                           "use e.g. 30")

    def to_dict(self) -> dict[str, Any]:
        """The flat keys (and their order) plan.json has always held (:data:`_FLAT`)."""
        out: dict[str, Any] = {}
        for key, (group, name) in _FLAT.items():
            v = getattr(getattr(self, group) if group else self, name)
            if name == "overrides":
                v = [o if isinstance(o, (int, np.integer)) else list(map(float, o)) for o in v]
            elif name in ("orders", "up"):
                v = list(v)
            out[key] = v
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "EdgeFitParams":
        """The parameters from any subset of the flat keys :meth:`to_dict` writes (a
        plan.json's, or a caller's ``{"headlands": False, "bend_ends": False}``); the
        others keep their defaults. TypeError names an unknown key."""
        unknown = set(d) - set(_FLAT)
        if unknown:
            raise TypeError(f"unknown edge-fit parameter(s): {', '.join(sorted(unknown))}")
        base = cls()
        groups: dict[str, dict[str, Any]] = {"": {}, "fit": {}, "corners": {}, "passes": {}, "headlands": {}}
        for key, value in d.items():
            group, name = _FLAT[key]
            if name in ("orders", "overrides", "up"):
                value = tuple(tuple(v) if isinstance(v, list) else v for v in value) if name == "overrides" \
                    else tuple(value)
            groups[group][name] = value
        sub = {g: replace(getattr(base, g), **kw) for g, kw in groups.items() if g and kw}
        return replace(base, **groups[""], **sub)

    def with_segment(self, overrides: tuple[Override, ...], direction: str) -> "EdgeFitParams":
        """These parameters for one segment: its operator corners and scan direction."""
        return replace(self, corners=replace(self.corners, overrides=tuple(overrides)), direction=direction)


#: flat key (plan.json, :meth:`EdgeFitParams.to_dict`, in its order) → (group, field)
_FLAT: dict[str, tuple[str, str]] = {
    "spacing": ("", "spacing"), "bezier_orders": ("fit", "orders"), "fit_sample_mm": ("fit", "sample_mm"),
    "fit_rms_target_mm": ("fit", "rms_target_mm"), "fit_rel_tol": ("fit", "rel_tol"),
    "edge_tolerance_mm": ("fit", "tolerance_mm"), "max_bezier_order": ("fit", "max_order"),
    "corner_window_mm": ("corners", "window_mm"), "corner_min_turn_deg": ("corners", "min_turn_deg"),
    "corner_overrides": ("corners", "overrides"), "corner_snap_mm": ("corners", "snap_mm"),
    "corner_trim_mm": ("corners", "trim_mm"), "edge_max_angle_deg": ("corners", "edge_max_angle_deg"),
    "width_station_mm": ("", "width_station_mm"), "shift_step_mm": ("passes", "shift_step_mm"),
    "cross_step_mm": ("passes", "cross_step_mm"), "surface_spacing": ("passes", "surface_spacing"),
    "extend_mm": ("passes", "extend_mm"), "end_margin_mm": ("passes", "end_margin_mm"),
    "min_pass_mm": ("passes", "min_pass_mm"), "normal_radius_mm": ("", "normal_radius_mm"), "up": ("", "up"),
    "isotropy_tol": ("", "isotropy_tol"), "edge_min_forward": ("fit", "min_forward"),
    "pass_min_forward": ("passes", "min_forward"), "min_turn_radius_mm": ("passes", "min_turn_radius_mm"),
    "bend_ends": ("passes", "bend_ends"), "spacing_mode": ("passes", "spacing_mode"),
    "pass_overlap_mm": ("passes", "pass_overlap_mm"), "edge_overhang_mm": ("passes", "edge_overhang_mm"),
    "headlands": ("headlands", "enabled"), "headland_overhang_mm": ("headlands", "overhang_mm"),
    "headland_overlap_mm": ("headlands", "overlap_mm"), "direction": ("", "direction"),
}
