"""The cells of the decomposition and their merging (paper Sec. III-A, steps 3-4): the
Reeb reduction across critical planes and the merge of small cells, decided by Euler
characteristic bookkeeping and projected-area sums, never by rebuilding meshes.
Units mm, mm².
"""

from __future__ import annotations

import numpy as np


class Cells:
    """Union-find over cells; a union is accepted only if it is a disc that projects one-to-one.

    The Euler characteristic of a union is exact and cheap: the cells' own V - E + F,
    less the vertices and edges they share (only those on the cut planes can be
    shared). The union's PCA comes from per-cell vertex moments.
    """

    def __init__(self, v, tri, cell, n_cells, max_flip):
        self.v, self.tri, self.cell = v, tri, cell
        self.n = n_cells
        self.parent = np.arange(n_cells)
        self.max_flip = max_flip
        p = v[tri]
        self.av = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        self.area = np.bincount(cell, weights=0.5 * np.linalg.norm(self.av, axis=1), minlength=n_cells)
        faces = np.bincount(cell, minlength=n_cells)
        corner_cell = np.repeat(cell, 3)
        vc = np.unique(tri.ravel() * n_cells + corner_cell)
        vc_v, vc_c = vc // n_cells, vc % n_cells
        he = tri[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        ek = np.minimum(he[:, 0], he[:, 1]) * len(v) + np.maximum(he[:, 0], he[:, 1])
        ec = np.unique(ek * n_cells + corner_cell)
        ec_e, ec_c = ec // n_cells, ec % n_cells
        self.chi = np.bincount(vc_c, minlength=n_cells) - np.bincount(ec_c, minlength=n_cells) + faces
        # incidences of shared vertices / edges (in more than one cell); vc / ec are sorted by element
        sv = np.flatnonzero(np.bincount(vc_v) > 1)
        m = np.isin(vc_v, sv)
        self.sv_id, self.sv_c = np.searchsorted(sv, vc_v[m]), vc_c[m]
        self.n_sv = len(sv)
        ue, cnt = np.unique(ec_e, return_counts=True)
        se = ue[cnt > 1]
        m = np.isin(ec_e, se)
        self.se_id, self.se_c = np.searchsorted(se, ec_e[m]), ec_c[m]
        self.n_se = len(se)
        # vertex moments per cell (for the union's PCA)
        pv = v[vc_v]
        self.m0 = np.bincount(vc_c, minlength=n_cells).astype(float)
        self.m1 = np.column_stack([np.bincount(vc_c, weights=pv[:, a], minlength=n_cells) for a in range(3)])
        self.m2 = np.zeros((n_cells, 3, 3))
        for a in range(3):
            for b in range(a, 3):
                self.m2[:, a, b] = self.m2[:, b, a] = np.bincount(vc_c, weights=pv[:, a] * pv[:, b], minlength=n_cells)
        self.tri_order = np.argsort(cell, kind="stable")
        self.tri_start = np.searchsorted(cell[self.tri_order], np.arange(n_cells + 1))

    def find(self, c: int) -> int:
        while self.parent[c] != c:
            self.parent[c] = self.parent[self.parent[c]]
            c = self.parent[c]
        return int(c)

    def groups(self) -> np.ndarray:
        return np.array([self.find(c) for c in range(self.n)], dtype=np.int64)

    def _members(self, groups: tuple[int, ...]) -> np.ndarray:
        return np.flatnonzero(np.isin(self.groups(), groups))

    def euler(self, members: np.ndarray) -> int:
        inm = np.zeros(self.n, dtype=bool)
        inm[members] = True
        mv = np.bincount(self.sv_id[inm[self.sv_c]], minlength=self.n_sv)
        me = np.bincount(self.se_id[inm[self.se_c]], minlength=self.n_se)
        return int(self.chi[members].sum() - np.maximum(mv - 1, 0).sum() + np.maximum(me - 1, 0).sum())

    def flip_fraction(self, members: np.ndarray) -> float:
        n0 = self.m0[members].sum()
        mean = self.m1[members].sum(axis=0) / n0
        cov = self.m2[members].sum(axis=0) / n0 - np.outer(mean, mean)
        tris = np.concatenate([self.tri_order[self.tri_start[m]:self.tri_start[m + 1]] for m in members])
        av = self.av[tris]
        w, vec = np.linalg.eigh(cov)
        n3 = vec[:, 0]
        proj = av @ n3
        if proj.sum() < 0:
            proj = -proj
        total = float(np.abs(proj).sum())
        return float(-proj[proj < 0].sum()) / total if total > 0 else 1.0

    def union_ok(self, g1: int, g2: int, topology_only: bool = False) -> bool:
        """Would the union of groups g1 and g2 be a disc (Euler 1) that projects one-to-one?

        ``topology_only``: check the disc only (used to absorb slivers).
        """
        members = self._members((g1, g2))
        if self.euler(members) != 1:
            return False
        return topology_only or self.flip_fraction(members) <= self.max_flip

    def union(self, g1: int, g2: int) -> None:
        a, b = sorted((self.find(g1), self.find(g2)))
        self.parent[b] = a


def reeb_merge(cells: Cells, cell_slab: np.ndarray, border: dict) -> int:
    """Merge groups that just continue each other across a critical plane."""
    merges = 0
    while True:
        grp = cells.groups()
        # neighbours across each plane j: left cell in slab j, right in slab j + 1
        right: dict[tuple[int, int], set] = {}
        left: dict[tuple[int, int], set] = {}
        for (a, b) in sorted(border):
            if cell_slab[a] > cell_slab[b]:
                a, b = b, a
            j = int(cell_slab[a])
            ga, gb = int(grp[a]), int(grp[b])
            if ga == gb:
                continue
            right.setdefault((ga, j), set()).add(gb)
            left.setdefault((gb, j), set()).add(ga)
        done = False
        for (ga, j) in sorted(right):
            rs = right[(ga, j)]
            if len(rs) != 1:
                continue
            gb = next(iter(rs))
            if left.get((gb, j)) != {ga}:
                continue
            if cells.union_ok(ga, gb):
                cells.union(ga, gb)
                merges += 1
                done = True
                break
        if not done:
            return merges


def merge_small(cells: Cells, border: dict, min_area: float, sliver_fraction: float = 0.1) -> int:
    """Merge groups below ``min_area`` into the neighbour sharing the longest border.

    The union must be a disc that projects one-to-one; a sliver (below
    ``sliver_fraction x min_area``, typically cut off in a folded or ragged region) that
    fits nowhere so is absorbed by the longest-border neighbour that already folds over
    and whose union with it is still a disc (a sliver cannot be planned alone, and a
    good segment is never spoilt by one).
    """
    merges = 0
    failed: set[int] = set()
    while True:
        grp = cells.groups()
        g_area: dict[int, float] = {}
        for c, a in enumerate(cells.area):
            g_area[int(grp[c])] = g_area.get(int(grp[c]), 0.0) + float(a)
        small = sorted((a, g) for g, a in g_area.items() if a < min_area and g not in failed)
        if not small:
            return merges
        area, g = small[0]
        nb: dict[int, float] = {}
        for (a, b), L in border.items():
            ga, gb = int(grp[a]), int(grp[b])
            if ga == gb:
                continue
            if ga == g:
                nb[gb] = nb.get(gb, 0.0) + L
            elif gb == g:
                nb[ga] = nb.get(ga, 0.0) + L
        order = [o for o, _L in sorted(nb.items(), key=lambda kv: (-kv[1], kv[0]))]
        target = next((o for o in order if cells.union_ok(g, o)), None)
        if target is None and area < sliver_fraction * min_area:
            # only into a neighbour that folds already: never spoil a good segment
            target = next((o for o in order if cells.flip_fraction(cells._members((o,))) > cells.max_flip
                           and cells.union_ok(g, o, topology_only=True)), None)
        if target is None:
            failed.add(g)
            continue
        cells.union(g, target)
        merges += 1
