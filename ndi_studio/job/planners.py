"""The planning methods by name: the paper's edge-fit planner and its two baselines.

Every entry takes ``(meshes, probe=None, params=None)`` — segment meshes in mm in the
robot base frame, a :class:`~ndi_studio.types.ProbeSpec`, the method's parameter
dataclass — and returns a :class:`~ndi_studio.types.Plan` (segment ids = positions in
``meshes``), so the same judge and the same refinement (:func:`.refine.refine_plan`)
apply to all of them.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any, Callable, Mapping, Sequence

from ..baselines.propagate import PropagateParams, plan_propagate
from ..baselines.raster import RasterParams, plan_raster
from ..edgefit.planner import EdgeFitParams, plan_segments
from ..errors import NdiError
from ..types import Plan, ProbeSpec


def plan_edgefit(meshes: Sequence, probe: ProbeSpec | None = None, params: EdgeFitParams | None = None) -> Plan:
    """The paper's method (:func:`.edgefit.plan_segments`)."""
    return plan_segments(meshes, probe, params)


#: method name → planner(meshes, probe=None, params=None) -> Plan
METHODS: Mapping[str, Callable[..., Plan]] = MappingProxyType({
    "edgefit": plan_edgefit,
    "raster": plan_raster,
    "propagate": plan_propagate,
})

#: method name → its parameter dataclass (each has a ``spacing`` field, mm)
PARAMS: Mapping[str, type] = MappingProxyType({
    "edgefit": EdgeFitParams,
    "raster": RasterParams,
    "propagate": PropagateParams,
})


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
