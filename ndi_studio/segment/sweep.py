"""The sweep of the decomposition (paper Sec. III-A): slice a mesh at stations along a
height function, count the pieces of each cut, and split the mesh exactly along a
level of the height (triangles cut in three, new vertices shared). Units mm.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..surface.topology import Topology


def cut_counts(v, tri, topo: Topology, h, stations, min_len):
    """Pieces (longer than min_len) of the cut at every station; (S,) ints."""
    S = len(stations)
    edges = topo.edges
    ha, hb = h[edges[:, 0]], h[edges[:, 1]]
    lo_h, hi_h = np.minimum(ha, hb), np.maximum(ha, hb)
    k_lo = np.searchsorted(stations, lo_h, side="right")
    k_hi = np.searchsorted(stations, hi_h, side="right") - 1
    n_e = np.maximum(k_hi - k_lo + 1, 0)
    offset = np.concatenate([[0], np.cumsum(n_e)])
    n_nodes = int(offset[-1])
    if n_nodes == 0:
        return np.zeros(S, dtype=np.int64)
    node_edge = np.repeat(np.arange(len(edges)), n_e)
    node_k = k_lo[node_edge] + (np.arange(n_nodes) - offset[node_edge])
    # cut point of every node
    a, b = edges[node_edge, 0], edges[node_edge, 1]
    t = (stations[node_k] - h[a]) / (h[b] - h[a])
    pts = v[a] + t[:, None] * (v[b] - v[a])
    # crossing triangles: (triangle, station) pairs, each joining its two crossing edges
    ht = h[tri]
    t_lo = np.searchsorted(stations, ht.min(axis=1), side="right")
    t_hi = np.searchsorted(stations, ht.max(axis=1), side="right") - 1
    n_t = np.maximum(t_hi - t_lo + 1, 0)
    toff = np.concatenate([[0], np.cumsum(n_t)])
    n_links = int(toff[-1])
    link_tri = np.repeat(np.arange(len(tri)), n_t)
    link_k = t_lo[link_tri] + (np.arange(n_links) - toff[link_tri])
    te = topo.he_edge.reshape(-1, 3)[link_tri]  # (L, 3) edge ids
    crosses = (k_lo[te] <= link_k[:, None]) & (link_k[:, None] <= k_hi[te])
    # exactly two of the three edges cross (parity); take them in order
    first = np.argmax(crosses, axis=1)
    crosses2 = crosses.copy()
    crosses2[np.arange(n_links), first] = False
    second = np.argmax(crosses2, axis=1)
    e1, e2 = te[np.arange(n_links), first], te[np.arange(n_links), second]
    n1 = offset[e1] + (link_k - k_lo[e1])
    n2 = offset[e2] + (link_k - k_lo[e2])
    g = coo_matrix((np.ones(n_links), (n1, n2)), shape=(n_nodes, n_nodes))
    n_comp, lab = connected_components(g, directed=False)
    seg_len = np.linalg.norm(pts[n1] - pts[n2], axis=1)
    comp_len = np.bincount(lab[n1], weights=seg_len, minlength=n_comp)
    comp_k = np.zeros(n_comp, dtype=np.int64)
    comp_k[lab] = node_k
    keep = comp_len >= min_len
    return np.bincount(comp_k[keep], minlength=S)


def split_along(v, tri, h, q):
    """Cut every triangle crossing the plane h = q into three; new vertices shared."""
    scale = max(1.0, float(np.abs(h).max()))
    while np.any(np.abs(h - q) <= 1e-9 * scale):  # no vertex exactly on the plane
        q += 1e-7 * scale
    side = h[tri] >= q
    n_hi = side.sum(axis=1)
    cross = (n_hi == 1) | (n_hi == 2)
    if not cross.any():
        return v, tri, h
    ct = tri[cross]
    cs = side[cross]
    # the lone vertex: the one whose side differs from the other two
    lone = np.where(cs.sum(axis=1) == 1, np.argmax(cs, axis=1), np.argmax(~cs, axis=1))
    r = np.arange(len(ct))
    a = ct[r, lone]
    b = ct[r, (lone + 1) % 3]
    c = ct[r, (lone + 2) % 3]
    # new vertices on edges ab and ac, unique per undirected edge
    nv = len(v)
    e_ab = np.column_stack([np.minimum(a, b), np.maximum(a, b)])
    e_ac = np.column_stack([np.minimum(a, c), np.maximum(a, c)])
    keys = np.concatenate([e_ab[:, 0] * nv + e_ab[:, 1], e_ac[:, 0] * nv + e_ac[:, 1]])
    uk, inv = np.unique(keys, return_inverse=True)
    p0, p1 = uk // nv, uk % nv
    t = (q - h[p0]) / (h[p1] - h[p0])
    new_pts = v[p0] + t[:, None] * (v[p1] - v[p0])
    new_idx = nv + inv
    pab, pac = new_idx[: len(ct)], new_idx[len(ct):]
    add = np.vstack([np.column_stack([a, pab, pac]), np.column_stack([pab, b, c]), np.column_stack([pab, c, pac])])
    v2 = np.vstack([v, new_pts])
    h2 = np.concatenate([h, np.full(len(uk), q)])
    return v2, np.vstack([tri[~cross], add]), h2


def drop_short_runs(counts: np.ndarray, min_run: int) -> np.ndarray:
    """Counts with runs shorter than ``min_run`` stations (flicker) set to the previous run's."""
    counts = counts.copy()
    if min_run <= 1 or len(counts) == 0:
        return counts
    nz = np.flatnonzero(counts > 0)
    if not len(nz):
        return counts
    a, b = nz[0], nz[-1] + 1
    seg = counts[a:b]
    starts = np.flatnonzero(np.r_[True, seg[1:] != seg[:-1]])
    ends = np.r_[starts[1:], len(seg)]
    prev = None
    for s0, e0 in zip(starts, ends):
        if e0 - s0 < min_run:
            fill = prev if prev is not None else (seg[e0] if e0 < len(seg) else seg[s0])
            seg[s0:e0] = fill
        else:
            prev = seg[s0]
    counts[a:b] = seg
    return counts
