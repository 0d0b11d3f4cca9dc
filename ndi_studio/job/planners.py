"""The planning methods by name: the paper's edge-fit planner and its two baselines.

Every entry takes ``(meshes, probe=None, params=None)`` — segment meshes in mm in the
robot base frame, a :class:`~ndi_studio.types.ProbeSpec`, the method's parameter
dataclass — and returns a :class:`~ndi_studio.types.Plan` (segment ids = positions in
``meshes``), so the same judge and the same refinement (:func:`~ndi_studio.refine.chain.refine_plan`)
apply to all of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Callable, Mapping, Sequence

from ..baselines.propagate import PropagateParams, plan_propagate
from ..baselines.raster import RasterParams, plan_raster
from ..edgefit.planner import EdgeFitParams, plan_segments
from ..errors import NdiError
from ..types import Plan, ProbeSpec


def plan_edgefit(meshes: Sequence, probe: ProbeSpec | None = None, params: EdgeFitParams | None = None,
                 pool=None) -> Plan:
    """The paper's method (:func:`~ndi_studio.edgefit.planner.plan_segments`); ``pool``:
    worker processes that plan some segments meanwhile (:mod:`ndi_studio.workers`)."""
    return plan_segments(meshes, probe, params, pool=pool)


@dataclass(frozen=True)
class Planner:
    """One planning method: its ``name`` (``--method``), ``plan(meshes, probe=None,
    params=None) -> Plan`` and its parameter dataclass ``params`` (with a ``spacing``
    field, mm). Adding a planner is adding one entry to :data:`PLANNERS`."""

    name: str
    plan: Callable[..., Plan]
    params: type
    #: whether ``plan`` takes ``pool=`` (worker processes, :mod:`ndi_studio.workers`)
    parallel: bool = False


#: the registry: every method ``ndi-studio plan --method`` accepts
PLANNERS: tuple[Planner, ...] = (
    Planner("edgefit", plan_edgefit, EdgeFitParams, parallel=True),
    Planner("raster", plan_raster, RasterParams),
    Planner("propagate", plan_propagate, PropagateParams),
)

#: method name → planner(meshes, probe=None, params=None) -> Plan
METHODS: Mapping[str, Callable[..., Plan]] = MappingProxyType({p.name: p.plan for p in PLANNERS})

#: method name → its parameter dataclass (each has a ``spacing`` field, mm)
PARAMS: Mapping[str, type] = MappingProxyType({p.name: p.params for p in PLANNERS})


def plan_with(method: str, meshes: Sequence, probe: ProbeSpec | None = None, spacing: float | None = None,
              pool=None, **params: Any) -> Plan:
    """Plan with the method named ``method`` (its default parameters, with ``spacing``
    and any other field given as a keyword); ``pool``: worker processes for a method
    that can use them (``Planner.parallel``)."""
    if method not in METHODS:
        raise NdiError(f"unknown planning method {method!r}", f"use one of {', '.join(METHODS)}")
    try:
        cls = PARAMS[method]
        prm = cls.from_dict({"spacing": spacing, **params}) if hasattr(cls, "from_dict") \
            else cls(spacing=spacing, **params)
    except TypeError as e:
        raise NdiError(f"bad parameter for method {method!r}: {e}", "see the method's parameter dataclass") from None
    if pool is not None and next(p for p in PLANNERS if p.name == method).parallel:
        return METHODS[method](meshes, probe, prm, pool=pool)
    return METHODS[method](meshes, probe, prm)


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
