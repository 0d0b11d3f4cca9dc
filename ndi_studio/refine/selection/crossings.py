"""Crossing moves between the candidate passes of a segment: the pairs the selector
may not choose together.

The rule is the pattern measure's (:func:`ndi_studio.coverage.pattern.count_crossings`):
two moves cross when they cross properly in the segment's scan plane (v1, v2) — each
end strictly on either side of the other move's line — whether they belong to two
passes or are non-adjacent moves of one pass; touching ends do not count. Every move
of every candidate is tested (any may become an inspecting move), so a selection that
keeps no listed pair both inspecting has no crossing by that measure.

Units and frames: mm; points in the robot base frame, projected onto the plane of
``ScanAxes`` (:class:`~ndi_studio.surface.directions.ScanAxes`).
"""

from __future__ import annotations

import numpy as np

from ...coverage.pattern import crossing_pairs
from ...types import Pass


def moves_2d(passes: list[Pass], axes) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every move of the passes in the scan plane of ``axes``, numbered pass by pass
    (move j of pass p is column offset[p] + j): starts (M, 2) mm, ends (M, 2) mm,
    owning pass (M,), index of the move in its pass (M,)."""
    B = np.column_stack([axes.v1, axes.v2])
    a, b, own, idx = [], [], [], []
    for k, p in enumerate(passes):
        n = max(len(p) - 1, 0)
        xy = (p.points - axes.origin) @ B
        a.append(xy[:n])
        b.append(xy[1:n + 1])
        own.append(np.full(n, k, dtype=np.int64))
        idx.append(np.arange(n, dtype=np.int64))
    if not a:
        z = np.zeros((0, 2))
        return z, z, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.vstack(a), np.vstack(b), np.concatenate(own), np.concatenate(idx)


def crossing_moves(passes: list[Pass], axes) -> np.ndarray:
    """(K, 2) pairs of move columns (numbered as :func:`moves_2d`) of the candidate
    ``passes`` that cross in the scan plane of ``axes``."""
    return crossing_pairs(*moves_2d(passes, axes))


def grouped_crossing_moves(passes: list[Pass], group: list[int], axes_of: dict) -> np.ndarray:
    """(K, 2) crossing move columns (numbered over all ``passes``, as :func:`moves_2d`)
    of candidates of several segments selected together: only moves of one group
    (``group[p]``: the segment of candidate p) are compared, each group in its own
    scan frame ``axes_of[group]``."""
    counts = np.array([max(len(p) - 1, 0) for p in passes], dtype=np.int64)
    offs = np.concatenate([[0], np.cumsum(counts)])
    group = np.asarray(group)
    out = [np.zeros((0, 2), dtype=np.int64)]
    for g in sorted(set(group.tolist())):
        members = np.flatnonzero(group == g)
        local = crossing_moves([passes[k] for k in members], axes_of[g])
        cols = np.concatenate([np.arange(offs[k], offs[k + 1]) for k in members]).astype(np.int64)
        out.append(cols[local])
    pairs = np.vstack(out)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
