"""The four samples planned once per test session by the edge-fit planner (part, segment plan, coverage result, pieces, headlands)."""

from __future__ import annotations

from ndi_studio.coverage import judge
from ndi_studio.edgefit.planner import EdgeFitParams, _plan_segment
from ndi_studio.samples.parts import make_part
from ndi_studio.types import Plan, ProbeSpec

PROBE = ProbeSpec()


_CACHE: dict[str, tuple] = {}


_PIECES: dict[str, list] = {}


_HEADS: dict[str, list] = {}


def planned(name: str):
    """(part, segment plan, coverage result), built once per test session."""
    if name not in _CACHE:
        part = make_part(name)
        seg, pieces, heads = _plan_segment(part.mesh, PROBE, EdgeFitParams(), 0, None)
        _CACHE[name] = (part, seg, judge(part.mesh, Plan(PROBE, [seg])))
        _PIECES[name] = pieces
        _HEADS[name] = heads
    return _CACHE[name]


def planned_heads(name: str) -> list:
    """The headlands of :func:`planned` (as planned, before the run order)."""
    planned(name)
    return _HEADS[name]


def planned_pieces(name: str) -> list:
    """The per-pass pieces of :func:`planned` (pass 1 first, all along +v1)."""
    planned(name)
    return _PIECES[name]
