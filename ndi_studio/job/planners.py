"""The planning methods by name: the paper's edge-fit planner and its two baselines.

Every entry takes ``(meshes, probe=None, params=None)`` — segment meshes in mm in the
robot base frame, a :class:`~ndi_studio.types.ProbeSpec`, the method's parameter
dataclass — and returns a :class:`~ndi_studio.types.Plan` (segment ids = positions in
``meshes``), so the same judge and the same refinement (:func:`~ndi_studio.refine.chain.refine_plan`)
apply to all of them. What a method offers beyond that is said by its entry
(:class:`Planner`: worker processes, headlands, the operator's decisions, a
one-pass-fewer alternative), so the job (:mod:`.steps`) never names a method.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Mapping, Sequence

from ..baselines.propagate import PropagateParams, plan_propagate
from ..baselines.raster import RasterParams, plan_raster
from ..edgefit.pass_count import fewer_pass_count
from ..edgefit.planner import EdgeFitParams, plan_segments
from ..errors import NdiError
from ..types import Plan, ProbeSpec


@dataclass(frozen=True)
class Decisions:
    """What was decided for some segments, by position in ``meshes``: ``corners``, the
    corners the operator picked (points (x, y, z) mm, base frame); ``directions``, the
    primary edges chosen ("v1" | "v2"); ``pass_counts``, a pass count to use — with it
    only those segments are planned (the job's one-pass-fewer alternative)."""

    corners: Mapping[int, Sequence] = field(default_factory=dict)
    directions: Mapping[int, str] = field(default_factory=dict)
    pass_counts: Mapping[int, int] | None = None


def plan_edgefit(meshes: Sequence, probe: ProbeSpec | None = None, params: EdgeFitParams | None = None,
                 pool=None, decisions: Decisions | None = None) -> Plan:
    """The paper's method (:func:`~ndi_studio.edgefit.planner.plan_segments`); ``pool``:
    worker processes that plan some segments meanwhile (:mod:`ndi_studio.workers`);
    ``decisions``: picked corners, chosen primary edges, pass counts."""
    if decisions is None:
        return plan_segments(meshes, probe, params, pool=pool)
    counts = decisions.pass_counts
    return plan_segments(meshes, probe, params, corner_overrides=decisions.corners, directions=decisions.directions,
                         pass_counts=counts, only=sorted(counts) if counts else None, pool=pool)


def edgefit_fewer_passes(diagnostics: Mapping[str, Any], scan_width: float) -> int | None:
    """The pass count one fewer for a segment the edge-fit planner planned whose widest
    station is a little wider than a whole number of passes of width ``scan_width``
    (mm; :func:`~ndi_studio.edgefit.pass_count.fewer_pass_count`); None otherwise."""
    if diagnostics.get("method") != "edgefit":
        return None
    n = int(diagnostics.get("n_passes", 0))
    m = fewer_pass_count(float(diagnostics.get("curvilinear_width_mm", 0.0)), scan_width)
    return m if m is not None and m == n - 1 else None


@dataclass(frozen=True)
class Planner:
    """One planning method: its ``name`` (``--method``), ``plan(meshes, probe=None,
    params=None) -> Plan`` and its parameter dataclass ``params`` (with a ``spacing``
    field, mm). Adding a planner is adding one entry to :data:`PLANNERS`: the job reads
    what the method offers from the entry's fields, never from its name."""

    name: str
    plan: Callable[..., Plan]
    params: type
    #: whether ``plan`` takes ``pool=`` (worker processes, :mod:`ndi_studio.workers`)
    parallel: bool = False
    #: whether the method lays passes along the end edges that ``--no-headlands`` leaves
    #: out (its parameters then take ``headlands=False``)
    headlands: bool = False
    #: whether ``plan`` takes ``decisions=`` (:class:`Decisions`: picked corners, chosen
    #: primary edges, pass counts per segment)
    decides: bool = False
    #: (a segment's diagnostics, the scan width w mm) → the pass count one fewer to plan
    #: it with as well, or None: the refinement then keeps the faster of the two at equal
    #: coverage (:mod:`ndi_studio.refine.pass_choice`). None: no such alternative.
    #: Needs ``decides`` (the job plans the alternative with ``Decisions.pass_counts``).
    fewer_passes: Callable[[Mapping[str, Any], float], int | None] | None = None

    def __post_init__(self):
        if self.fewer_passes is not None and not self.decides:
            raise ValueError(f"planner {self.name!r}: fewer_passes needs decides (pass counts)")


#: the registry: every method ``ndi-studio plan --method`` accepts
PLANNERS: tuple[Planner, ...] = (
    Planner("edgefit", plan_edgefit, EdgeFitParams, parallel=True, headlands=True, decides=True,
            fewer_passes=edgefit_fewer_passes),
    Planner("raster", plan_raster, RasterParams),
    Planner("propagate", plan_propagate, PropagateParams),
)


def planner_named(method: str) -> Planner:
    """The registry's entry for ``method`` (NdiError naming the methods there are)."""
    for p in PLANNERS:
        if p.name == method:
            return p
    raise NdiError(f"unknown planning method {method!r}", f"use one of {', '.join(p.name for p in PLANNERS)}")


def planners_offering(what: str) -> list[str]:
    """The names of the methods whose entry's field ``what`` is set (``"headlands"``,
    ``"decides"``, ``"fewer_passes"``, ``"parallel"``), in the registry's order."""
    return [p.name for p in PLANNERS if getattr(p, what)]


class RegistryView(Mapping):
    """method name → one field of its :class:`Planner` entry, read from :data:`PLANNERS`
    at each look-up (so a new entry is seen everywhere)."""

    def __init__(self, attr: str):
        self.attr = attr

    def __getitem__(self, method: str):
        for p in PLANNERS:
            if p.name == method:
                return getattr(p, self.attr)
        raise KeyError(method)

    def __iter__(self) -> Iterator[str]:
        return iter([p.name for p in PLANNERS])

    def __len__(self) -> int:
        return len(PLANNERS)


#: method name → planner(meshes, probe=None, params=None) -> Plan
METHODS: Mapping[str, Callable[..., Plan]] = RegistryView("plan")

#: method name → its parameter dataclass (each has a ``spacing`` field, mm)
PARAMS: Mapping[str, type] = RegistryView("params")


def plan_with(method: str, meshes: Sequence, probe: ProbeSpec | None = None, spacing: float | None = None,
              pool=None, decisions: Decisions | None = None, **params: Any) -> Plan:
    """Plan with the method named ``method`` (its default parameters, with ``spacing``
    and any other field given as a keyword); ``pool``: worker processes for a method
    that can use them (``Planner.parallel``); ``decisions``: for a method that takes
    them (``Planner.decides``; NdiError for one that does not)."""
    entry = planner_named(method)
    try:
        cls = entry.params
        prm = cls.from_dict({"spacing": spacing, **params}) if hasattr(cls, "from_dict") \
            else cls(spacing=spacing, **params)
    except TypeError as e:
        raise NdiError(f"bad parameter for method {method!r}: {e}", "see the method's parameter dataclass") from None
    kw: dict[str, Any] = {}
    if pool is not None and entry.parallel:
        kw["pool"] = pool
    if decisions is not None:
        if not entry.decides:
            raise NdiError(f"the {method} method takes no picked corners, primary edges or pass counts",
                           f"plan with one that does: {', '.join(planners_offering('decides'))}")
        kw["decisions"] = decisions
    return entry.plan(meshes, probe, prm, **kw)


def edges_from_picks(mesh, points):
    """The primary-edge choice two operator picks on a segment's outline make (mm, base
    frame): :func:`~ndi_studio.edgefit.primary_edges.choice_from_picked_edges` on the
    segment mesh (edge-fit only)."""
    from ..edgefit.primary_edges import choice_from_picked_edges
    from ..surface.topology import mesh_arrays

    V, T = mesh_arrays(mesh)
    return choice_from_picked_edges(V, T, points)


def edge_fit_decisions(plan: Plan, samples: int = 120) -> list[tuple]:
    """What the edge-fit planner decided for each segment it planned, from the plan's
    diagnostics: (corners (K, 3), the Bézier edges sampled at ``samples`` points each,
    their control points), mm, base frame; segments planned otherwise are left out."""
    import numpy as np

    from ..edgefit.bezier import evaluate
    from ..edgefit.diagnostics import EdgeFitDiagnostics

    out = []
    for seg in plan.segments:
        d = EdgeFitDiagnostics.from_dict(seg.diagnostics)
        if d is None:
            continue
        ctrls = list(d.bezier_control_points().values())
        out.append((d.corners.array, [evaluate(c, np.linspace(0.0, 1.0, samples)) for c in ctrls], ctrls))
    return out
