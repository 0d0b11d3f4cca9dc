"""The coverage judge: a plan on a surface → the figures of shared/coverage-model.md.

``judge(surface, plan, speeds)`` sweeps every pass (see :mod:`.sweep`), tests the
water column at each sweep position and collects the inspected triangles (see
:mod:`.footprint`), then computes, area-weighted over the triangles:

- coverage = inspected area / total area;
- edge_coverage = the same within the edge band (centroids within w/2, 3-D, of a
  boundary edge; ``None`` if the surface has no boundary);
- redundant = area inspected by two or more *different* passes / total area;
- scan_length_mm = length of the inspecting moves (both ends scan True), whether or
  not the column holds on them; transit_length_mm = every other move within a pass
  plus the straight line from each pass's last point to the next pass's first point,
  in plan order, across segments;
- efficiency = inspected area / (w × scan_length) (0 without scan length);
- inspection_time_s = scan_length / speeds.scan + transit_length / speeds.transit
  + passes × speeds.pass_start_s;
- lower_bound_scan_length_mm = area / w, scan_length_over_bound = scan_length / bound.

Units mm, mm², s; frame: that of the surface and the plan (robot base frame).

For refinement, judge passes one by one with :func:`judge_pass` on a prebuilt
:class:`SurfaceModel`, keep the :class:`PassCoverage` of passes that did not move,
and combine with :func:`summarize`; the result is identical to :func:`judge`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import open3d as o3d

from ..config import SpeedConfig, default_cell
from ..types import Pass, Plan, ProbeSpec
from .footprint import HoldResult, ModelConstants, column_holds, inspected_by
from .surface import SurfaceModel
from .sweep import Sweep, sweep_positions


@dataclass
class PassCoverage:
    """What one pass does: inspected (T,) bool per triangle; its sweep positions and
    the water-column test at each (``holds``); scan and in-pass transit lengths, mm."""

    inspected: np.ndarray
    sweep: Sweep
    holds: HoldResult

    @property
    def scan_length_mm(self) -> float:
        return self.sweep.scan_length_mm

    @property
    def transit_length_mm(self) -> float:
        return self.sweep.transit_length_mm


def as_surface(surface: o3d.geometry.TriangleMesh | SurfaceModel) -> SurfaceModel:
    """A SurfaceModel for a mesh (built) or a SurfaceModel (returned as is)."""
    return surface if isinstance(surface, SurfaceModel) else SurfaceModel.from_mesh(surface)


def judge_pass(surface: SurfaceModel, p: Pass, probe: ProbeSpec,
               constants: ModelConstants | None = None, merge: bool = False) -> PassCoverage:
    """Sweep one pass: positions, water-column test at each, inspected triangles.
    ``merge``: positions of moves shorter than the step merged (:func:`.sweep.sweep_positions`:
    the judge's figures; the planner's own checks sweep every move)."""
    c = constants or ModelConstants()
    sw = sweep_positions(p, c.sample_step_mm, merge=merge)
    hold = column_holds(surface, sw.points, sw.rotations, probe, c)
    mask = inspected_by(surface, sw.points[hold.holds], sw.rotations[hold.holds], probe, c)
    return PassCoverage(mask, sw, hold)


def pass_inspected(surface: SurfaceModel, p: Pass, probe: ProbeSpec,
                   constants: ModelConstants | None = None) -> np.ndarray:
    """(T,) bool: triangles one pass inspects (the mask of :func:`judge_pass`)."""
    return judge_pass(surface, p, probe, constants).inspected


def point_holds(surface: SurfaceModel, p: Pass, probe: ProbeSpec,
                constants: ModelConstants | None = None) -> HoldResult:
    """Water-column test at each of a pass's own points (N,), regardless of ``scan``."""
    return column_holds(surface, p.points, p.rotations(), probe, constants)


@dataclass
class CoverageResult:
    """The figures of a plan on a surface, plus per-triangle and per-position detail.

    Figures: see the module docstring (mm, mm², s). Per triangle (T, mesh order):
    tri_area, tri_centroid, tri_pass_count (distinct passes that inspected it),
    edge_band (bool). Per sweep position (P, all passes in run order): sweep_points,
    sweep_pass (pass index in run order), sweep_holds, sweep_fraction,
    sweep_axis_angle_deg. per_pass: the PassCoverage of every pass, in run order.
    """

    coverage: float
    edge_coverage: float | None
    redundant: float
    scan_length_mm: float
    transit_length_mm: float
    efficiency: float
    inspection_time_s: float
    passes: int
    area_mm2: float
    inspected_area_mm2: float
    edge_area_mm2: float
    lower_bound_scan_length_mm: float
    scan_length_over_bound: float | None
    sweep_positions: int
    holding_positions: int
    rays_cast: int
    tri_area: np.ndarray = field(repr=False)
    tri_centroid: np.ndarray = field(repr=False)
    tri_pass_count: np.ndarray = field(repr=False)
    edge_band: np.ndarray = field(repr=False)
    sweep_points: np.ndarray = field(repr=False)
    sweep_pass: np.ndarray = field(repr=False)
    sweep_holds: np.ndarray = field(repr=False)
    sweep_fraction: np.ndarray = field(repr=False)
    sweep_axis_angle_deg: np.ndarray = field(repr=False)
    per_pass: list[PassCoverage] = field(repr=False, default_factory=list)

    @property
    def tri_inspected(self) -> np.ndarray:
        """(T,) bool: inspected by at least one pass."""
        return self.tri_pass_count > 0

    def to_dict(self) -> dict[str, Any]:
        """The figures as a JSON-ready dict, fixed key order, rounded (ratios to 1e-6,
        lengths and areas to 1e-3 mm / mm², times to 1e-3 s)."""
        r6 = lambda v: None if v is None else round(float(v), 6)  # noqa: E731
        r3 = lambda v: None if v is None else round(float(v), 3)  # noqa: E731
        return {
            "coverage": r6(self.coverage),
            "edge_coverage": r6(self.edge_coverage),
            "redundant": r6(self.redundant),
            "scan_length_mm": r3(self.scan_length_mm),
            "transit_length_mm": r3(self.transit_length_mm),
            "efficiency": r6(self.efficiency),
            "inspection_time_s": r3(self.inspection_time_s),
            "passes": int(self.passes),
            "area_mm2": r3(self.area_mm2),
            "inspected_area_mm2": r3(self.inspected_area_mm2),
            "edge_area_mm2": r3(self.edge_area_mm2),
            "lower_bound_scan_length_mm": r3(self.lower_bound_scan_length_mm),
            "scan_length_over_bound": r6(self.scan_length_over_bound),
            "sweep_positions": int(self.sweep_positions),
            "holding_positions": int(self.holding_positions),
        }


def between_pass_transit(passes: list[Pass]) -> float:
    """Sum of straight lines from each pass's last point to the next pass's first, mm."""
    total = 0.0
    for a, b in zip(passes[:-1], passes[1:]):
        if len(a) and len(b):
            total += float(np.linalg.norm(b.points[0] - a.points[-1]))
    return total


def summarize(surface: SurfaceModel, plan: Plan, per_pass: list[PassCoverage],
              speeds: SpeedConfig | None = None) -> CoverageResult:
    """Combine per-pass results (``per_pass[i]`` for ``plan.passes()[i]``) into figures."""
    passes = plan.passes()
    if len(per_pass) != len(passes):
        raise ValueError(f"per_pass has {len(per_pass)} entries for {len(passes)} passes")
    sp = speeds or default_cell().speeds
    w = float(plan.probe.scan_width)
    T = surface.n_triangles
    count = np.zeros(T, dtype=np.int32)
    for pc in per_pass:
        count += pc.inspected
    area = surface.areas
    A = surface.total_area
    inspected_area = float(area[count > 0].sum())
    band = surface.edge_band(w / 2)
    band_area = float(area[band].sum())
    edge_cov = float(area[band & (count > 0)].sum()) / band_area if band_area > 0 else None
    scan = float(sum(pc.scan_length_mm for pc in per_pass))
    transit = float(sum(pc.transit_length_mm for pc in per_pass)) + between_pass_transit(passes)
    n = len(passes)
    bound = A / w
    cat = lambda f, dt: np.concatenate([f(pc) for pc in per_pass]) if per_pass else np.zeros(0, dt)  # noqa: E731
    sweep_pass = (np.concatenate([np.full(len(pc.sweep), i, np.int64) for i, pc in enumerate(per_pass)])
                  if per_pass else np.zeros(0, np.int64))
    holds = cat(lambda pc: pc.holds.holds, bool)
    return CoverageResult(
        coverage=inspected_area / A,
        edge_coverage=edge_cov,
        redundant=float(area[count >= 2].sum()) / A,
        scan_length_mm=scan,
        transit_length_mm=transit,
        efficiency=inspected_area / (w * scan) if scan > 0 else 0.0,
        inspection_time_s=scan / sp.scan + transit / sp.transit + n * sp.pass_start_s,
        passes=n,
        area_mm2=A,
        inspected_area_mm2=inspected_area,
        edge_area_mm2=band_area,
        lower_bound_scan_length_mm=bound,
        scan_length_over_bound=scan / bound if bound > 0 and math.isfinite(bound) else None,
        sweep_positions=int(len(holds)),
        holding_positions=int(holds.sum()),
        rays_cast=int(sum(pc.holds.rays for pc in per_pass)),
        tri_area=area,
        tri_centroid=surface.centroids,
        tri_pass_count=count,
        edge_band=band,
        sweep_points=cat(lambda pc: pc.sweep.points, float).reshape(-1, 3),
        sweep_pass=sweep_pass,
        sweep_holds=holds,
        sweep_fraction=cat(lambda pc: pc.holds.fraction, float),
        sweep_axis_angle_deg=cat(lambda pc: pc.holds.axis_angle_deg, float),
        per_pass=list(per_pass),
    )


def judge(surface: o3d.geometry.TriangleMesh | SurfaceModel, plan: Plan,
          speeds: SpeedConfig | None = None,
          constants: ModelConstants | None = None) -> CoverageResult:
    """Judge ``plan`` on ``surface`` with the coverage model (the project's one yardstick).

    ``surface``: the true surface of a synthetic part, else the scanned mesh (mm, same
    frame as the plan), or a prebuilt SurfaceModel. ``speeds``: from the cell config;
    the embedded default cell if None. The probe is the plan's.
    """
    sm = as_surface(surface)
    per_pass = [judge_pass(sm, p, plan.probe, constants, merge=True) for p in plan.passes()]
    return summarize(sm, plan, per_pass, speeds)
