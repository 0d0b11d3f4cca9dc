"""The red patches of a segment (beyond the paper): what the plan leaves uncovered, split
into connected patches, each with its area, centroid, normal and long axis; and the
context the coverage fill works in (surface, atlas, probe). Units mm, mm², robot base
frame."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..coverage import ModelConstants, SurfaceModel, point_segment_distance
from ..surface.poses import SurfaceQuery, travel_directions
from ..geometry import normalize, unique_rows
from ..types import ProbeSpec


@dataclass
class Patch:
    """A red patch: triangle ids, area mm², centroid, unit normal (towards the probe),
    principal tangent directions e1 (long) and e2, bounding box."""

    tris: np.ndarray
    area: float
    centroid: np.ndarray
    normal: np.ndarray
    e1: np.ndarray
    e2: np.ndarray


class FillContext:
    """What the fill needs about one segment: the judge's surface, the ray-casting
    query, oriented triangle normals, and the boundary for distances to the edge.

    runnable: None, or a function pass → the pass as the cell's robot runs it safely
    (as given, reversed or tilted) or None — then every supplementary pass the fill
    considers must be one the robot runs (reach, limits, wrist, collisions). around:
    closed loops around obstacles the probe must keep clear of, as (origin, e1, e2, e3,
    (K, 2) loop in the e1/e2 plane, mm): the fill also tries passes along them (see
    :func:`~.fill_candidates.candidates`). pattern: the segment's passes as they stand;
    a supplementary pass then runs along the nearest pass or the nearest edge
    (:meth:`directions`), never across the pattern at an angle."""

    def __init__(self, model: SurfaceModel, query: SurfaceQuery, probe: ProbeSpec,
                 constants: ModelConstants | None = None, runnable=None, around=(), pattern=()):
        self.model = model
        self.query = query
        self.probe = probe
        self.constants = constants or ModelConstants()
        self.runnable = runnable
        self.around = list(around)
        n = model.normals.copy()
        n[n @ query.v3 < 0] *= -1.0
        self.normals = n
        seg = model.boundary_segments
        self._seg = seg
        self._seg_tree = cKDTree(seg.mean(axis=1)) if len(seg) else None
        pts, dirs = [], []
        for p in pattern:
            if len(p) >= 2:
                pts.append(np.asarray(p.points, dtype=float))
                dirs.append(travel_directions(np.asarray(p.points, dtype=float)))
        self._pat = (np.concatenate(pts), np.concatenate(dirs)) if pts else None
        self._pat_tree = cKDTree(self._pat[0]) if pts else None

    def directions(self, centroid: np.ndarray, normal: np.ndarray) -> list[tuple[str, np.ndarray]]:
        """The directions a supplementary pass for a patch at ``centroid`` may run in,
        in its tangent plane (normal ``normal``): along the nearest pass point's travel
        ("pass") and along the nearest boundary edge ("edge", when it differs from the
        first by over 10°). Empty without passes or boundary: the patch's own axes."""
        out: list[tuple[str, np.ndarray]] = []

        def tangent(u):
            u = np.asarray(u, dtype=float) - (np.asarray(u, dtype=float) @ normal) * normal
            nu = float(np.linalg.norm(u))
            if nu < 1e-9:
                return None
            u = u / nu
            big = int(np.argmax(np.abs(u)))
            return -u if u[big] < 0 else u      # deterministic sign

        if self._pat_tree is not None:
            u = tangent(self._pat[1][int(self._pat_tree.query(centroid)[1])])
            if u is not None:
                out.append(("pass", u))
        if self._seg_tree is not None:
            j = int(self.nearest_edge(centroid)[1][0])
            u = tangent(self._seg[j, 1] - self._seg[j, 0])
            if u is not None and all(abs(float(u @ v)) < math.cos(math.radians(10.0)) for _, v in out):
                out.append(("edge", u))
        return out

    def nearest_edge(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """((P,) 3-D distance to the nearest boundary edge, (P,) its index in the
        boundary segments); inf and −1 without a boundary."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if self._seg_tree is None or len(points) == 0:
            return np.full(len(points), np.inf), np.full(len(points), -1, dtype=np.int64)
        k = int(min(8, len(self._seg)))
        _, idx = self._seg_tree.query(points, k=k, workers=-1)
        idx = np.asarray(idx).reshape(len(points), k)
        a = self._seg[idx.ravel(), 0]
        b = self._seg[idx.ravel(), 1]
        d = point_segment_distance(np.repeat(points, k, axis=0), a, b).reshape(len(points), k)
        j = np.argmin(d, axis=1)
        rows = np.arange(len(points))
        return d[rows, j], idx[rows, j]

    def edge_distance(self, points: np.ndarray) -> np.ndarray:
        """(P,) 3-D distance to the nearest boundary edge (inf without a boundary)."""
        return self.nearest_edge(points)[0]


def red_patches(ctx: FillContext, red: np.ndarray, link_mm: float) -> list[Patch]:
    """Red triangles (mask (T,)) grouped into patches, largest area first."""
    m = ctx.model
    ids = np.flatnonzero(red & (m.areas > 0))
    if len(ids) == 0:
        return []
    cen = m.centroids[ids]
    # link representatives (one per voxel of link/4) instead of every triangle: the
    # pair count stays small for long link distances; grouping error < a voxel diagonal
    vox = max(link_mm / 4.0, 0.25)
    cell = np.floor(cen / vox).astype(np.int64)
    _, rep_first, rep_of = unique_rows(cell, return_index=True, return_inverse=True)
    rep_of = rep_of.reshape(-1)
    reps = cen[rep_first]
    pairs = cKDTree(reps).query_pairs(link_mm, output_type="ndarray")
    n = len(reps)
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) \
        else coo_matrix((n, n))
    nc, lab_rep = connected_components(g, directed=False)
    lab = lab_rep[rep_of]
    out = []
    order = np.argsort(lab, kind="stable")
    cuts = np.searchsorted(lab[order], np.arange(1, nc))
    for grp in np.split(order, cuts):
        tris = ids[grp]
        out.append(make_patch(ctx, tris))
    out.sort(key=lambda p: (-p.area, int(p.tris[0])))
    return out


def make_patch(ctx: FillContext, tris: np.ndarray) -> Patch:
    m = ctx.model
    a = m.areas[tris]
    A = float(a.sum())
    c = (m.centroids[tris] * a[:, None]).sum(axis=0) / A
    n = normalize((ctx.normals[tris] * a[:, None]).sum(axis=0))
    if not np.all(np.isfinite(n)) or np.linalg.norm(n) < 0.5:
        n = ctx.query.v3.copy()
    d = m.centroids[tris] - c
    d = d - np.outer(d @ n, n)
    C = (d * a[:, None]).T @ d / A
    lam, vec = np.linalg.eigh(C)
    e1 = vec[:, 2] - (vec[:, 2] @ n) * n
    if np.linalg.norm(e1) < 1e-9:
        e1 = np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0.0, 0.0])
    e1 = normalize(e1)
    big = int(np.argmax(np.abs(e1)))
    if e1[big] < 0:                      # deterministic sign
        e1 = -e1
    e2 = normalize(np.cross(n, e1))
    return Patch(tris, A, c, n, e1, e2)


def uncovered_entry(ctx: FillContext, patch, reason: str, detail: str) -> dict[str, Any]:
    """The ``uncovered`` entry of a red ``patch`` that stays red (area mm², centroid and
    bounding box mm in the robot base frame, distance to the segment's edge mm), with
    its ``reason`` (a short code) and ``detail`` (a sentence for the operator)."""
    m = ctx.model
    pts = m.vertices[m.triangles[patch.tris]].reshape(-1, 3)
    return {
        "area_mm2": round(patch.area, 3),
        "centroid": [round(float(x), 3) for x in patch.centroid],
        "bbox": [[round(float(x), 3) for x in pts.min(axis=0)], [round(float(x), 3) for x in pts.max(axis=0)]],
        "distance_to_edge_mm": round(float(ctx.edge_distance(m.centroids[patch.tris]).min()), 3),
        "reason": reason,
        "detail": detail,
    }
