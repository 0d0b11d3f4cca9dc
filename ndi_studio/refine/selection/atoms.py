"""Atoms: the triangles of a segment grouped by the set of moves that inspect them.

Two triangles inspected by exactly the same candidate moves are covered or not
together under every selection, so the selector needs one coverage variable per
group ("atom"), not per triangle. The grouping is exact (no hashing): start from one
group and split every group, move by move, into the triangles the move inspects and
the rest — a relabelling of the move's own triangles, so the work is the number of
(triangle, move) incidences, not triangles × moves.

Units: mm² (areas). The triangles are those of the segment's
:class:`~ndi_studio.coverage.SurfaceModel`; the moves are numbered in the order the
caller lists them (the selection problem's columns).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass
class Atoms:
    """The atoms of a segment (A atoms with at least one move, M moves, T triangles).

    area (A,) mm²; edge_area (A,) mm²: the part of it in the judge's edge band;
    moves: (A, M) sparse CSR bool, row a = the moves that inspect atom a (sorted);
    label (T,) int64: the atom of each triangle, −1 for triangles no move inspects;
    idle_area / idle_edge_area: mm² no move inspects (constant uncovered area);
    total_area / total_edge_area: the segment's, mm² (the targets' denominators).
    Atoms are numbered by their lowest triangle id (deterministic).
    """

    area: np.ndarray
    edge_area: np.ndarray
    moves: sp.csr_matrix
    label: np.ndarray
    idle_area: float
    idle_edge_area: float
    total_area: float
    total_edge_area: float

    def __len__(self) -> int:
        return len(self.area)


def incidence(move_tris: list[np.ndarray], n_triangles: int) -> sp.csc_matrix:
    """(T, M) CSC bool matrix: entry (t, j) when move j inspects triangle t;
    ``move_tris[j]``: the triangle ids of move j (any order, duplicates allowed)."""
    lens = np.fromiter((len(m) for m in move_tris), dtype=np.int64, count=len(move_tris))
    cols = np.repeat(np.arange(len(move_tris), dtype=np.int64), lens)
    rows = (np.concatenate([np.asarray(m, dtype=np.int64) for m in move_tris])
            if lens.sum() else np.zeros(0, dtype=np.int64))
    mat = sp.csc_matrix((np.ones(len(rows), dtype=bool), (rows, cols)), shape=(n_triangles, len(move_tris)))
    mat.sum_duplicates()
    mat.sort_indices()
    return mat


def split_labels(inc: sp.csc_matrix) -> np.ndarray:
    """(T,) int64 group label of each triangle: equal labels ⇔ equal move sets (rows of
    ``inc``); label 0 is the group of triangles no move inspects (if any). Labels are
    arbitrary integers; :func:`group_atoms` renumbers them."""
    T = inc.shape[0]
    label = np.zeros(T, dtype=np.int64)
    nxt = 1
    indptr, indices = inc.indptr, inc.indices
    for j in range(inc.shape[1]):            # one relabelling per move (not per triangle)
        m = indices[indptr[j]:indptr[j + 1]]
        if len(m) == 0:
            continue
        uniq, inv = np.unique(label[m], return_inverse=True)
        label[m] = nxt + inv
        nxt += len(uniq)
    return label


def group_atoms(move_tris: list[np.ndarray], areas: np.ndarray, band: np.ndarray) -> Atoms:
    """The atoms of the triangles with ``areas`` (T,) mm² and edge-band mask ``band``
    (T,) bool, for the moves whose inspected triangle ids are ``move_tris`` (M lists)."""
    areas = np.asarray(areas, dtype=float)
    band = np.asarray(band, dtype=bool)
    T = len(areas)
    inc = incidence(move_tris, T)
    raw = split_labels(inc)
    seen = np.diff(inc.tocsr().indptr) > 0
    # renumber the inspected groups by their lowest triangle id
    first = np.full(int(raw.max()) + 1, T, dtype=np.int64)
    np.minimum.at(first, raw[seen], np.flatnonzero(seen))
    used = np.flatnonzero(first < T)
    order = used[np.argsort(first[used], kind="stable")]
    remap = np.full(len(first), -1, dtype=np.int64)
    remap[order] = np.arange(len(order))
    label = np.where(seen, remap[raw], -1)
    A = len(order)
    idx = label[seen]
    area = np.bincount(idx, weights=areas[seen], minlength=A)
    edge = np.bincount(idx, weights=(areas * band)[seen], minlength=A)
    rep = first[order]                            # one triangle of each atom
    moves = inc.tocsr()[rep]
    moves.sort_indices()
    idle = ~seen
    return Atoms(area=area, edge_area=edge, moves=moves.astype(bool), label=label,
                 idle_area=float(areas[idle].sum()), idle_edge_area=float(areas[idle & band].sum()),
                 total_area=float(areas.sum()), total_edge_area=float(areas[band].sum()))
