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


def plan_edgefit(meshes: Sequence, probe: ProbeSpec | None = None, params: EdgeFitParams | None = None) -> Plan:
    """The paper's method (:func:`~ndi_studio.edgefit.planner.plan_segments`)."""
    return plan_segments(meshes, probe, params)


@dataclass(frozen=True)
class Planner:
    """One planning method: its ``name`` (``--method``), ``plan(meshes, probe=None,
    params=None) -> Plan`` and its parameter dataclass ``params`` (with a ``spacing``
    field, mm). Adding a planner is adding one entry to :data:`PLANNERS`."""

    name: str
    plan: Callable[..., Plan]
    params: type


#: the registry: every method ``ndi-studio plan --method`` accepts
PLANNERS: tuple[Planner, ...] = (
    Planner("edgefit", plan_edgefit, EdgeFitParams),
    Planner("raster", plan_raster, RasterParams),
    Planner("propagate", plan_propagate, PropagateParams),
)

#: method name → planner(meshes, probe=None, params=None) -> Plan
METHODS: Mapping[str, Callable[..., Plan]] = MappingProxyType({p.name: p.plan for p in PLANNERS})

#: method name → its parameter dataclass (each has a ``spacing`` field, mm)
PARAMS: Mapping[str, type] = MappingProxyType({p.name: p.params for p in PLANNERS})


def plan_with(method: str, meshes: Sequence, probe: ProbeSpec | None = None, spacing: float | None = None,
              **params: Any) -> Plan:
    """Plan with the method named ``method`` (its default parameters, with ``spacing``
    and any other field given as a keyword)."""
    if method not in METHODS:
        raise NdiError(f"unknown planning method {method!r}", f"use one of {', '.join(METHODS)}")
    try:
        prm = PARAMS[method](spacing=spacing, **params)
    except TypeError as e:
        raise NdiError(f"bad parameter for method {method!r}: {e}", "see the method's parameter dataclass") from None
    return METHODS[method](meshes, probe, prm)
