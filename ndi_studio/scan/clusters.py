"""The clusters of a cleaned scan: single-linkage clustering, the choice of the part, the
fixtures under it, the other pieces reported, and the remnant guard (a kept part that
is only a remnant of what was removed, or a second part of comparable size). Units mm,
mm²."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..errors import NdiError
from ..geometry import plane_frame, unique_rows
from .clean_params import CleanParams, CleanReport
from .importer import MIN_POINTS

log = logging.getLogger(__name__)


def cluster_points(points: np.ndarray, gap: float) -> np.ndarray:
    """Single-linkage clusters at distance ~``gap`` (voxels of gap/2 joined within gap);
    labels (N,) numbered by first point."""
    h = gap / 2.0
    keys = np.floor(points / h).astype(np.int64)
    _, first, inv = unique_rows(keys, return_index=True, return_inverse=True)
    inv = inv.ravel()
    cnt = np.bincount(inv)
    reps = np.column_stack([np.bincount(inv, weights=points[:, a]) / cnt for a in range(3)])
    pairs = cKDTree(reps).query_pairs(gap, output_type="ndarray")
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(reps), len(reps)))
    _, lab = connected_components(g, directed=False)
    lab = lab[inv]
    uniq, firsts = np.unique(lab, return_index=True)
    remap = np.empty(len(uniq), dtype=np.int64)
    remap[np.argsort(firsts, kind="stable")] = np.arange(len(uniq))
    return remap[np.searchsorted(uniq, lab)]


def bounds_of(p: np.ndarray) -> list[list[float]]:
    return [[float(x) for x in p.min(axis=0)], [float(x) for x in p.max(axis=0)]]


def select_part(points: np.ndarray, labels: np.ndarray, weights: np.ndarray, roi, table, params: CleanParams,
            rep: CleanReport) -> int:
    """Label of the part cluster (see the module docstring)."""
    n_cl = int(labels.max()) + 1
    size = np.bincount(labels, weights=weights, minlength=n_cl)
    count = np.bincount(labels, minlength=n_cl)
    cand = count >= min(MIN_POINTS, count.max())
    if table is not None:
        n, off, _ = table
        height = np.bincount(labels, weights=points @ n + off, minlength=n_cl) / np.maximum(count, 1)
        cand &= height > params.table_tolerance
    if not cand.any():
        raise NdiError("no cluster of the scan is large enough and above the table to be the part",
                       "check the ROI and that the part is in the scan")
    if params.part_at is not None:
        at = np.asarray(params.part_at, dtype=float)
        sel_pts = np.flatnonzero(cand[labels])
        d, j = cKDTree(points[sel_pts]).query(at)
        rep.selection = (f"the cluster at ({at[0]:.0f}, {at[1]:.0f}, {at[2]:.0f}) mm "
                         f"(its nearest point {d:.1f} mm away)")
        return int(labels[sel_pts[j]])
    if roi is not None:
        c = 0.5 * (np.asarray(roi[:2]) + np.asarray(roi[3:5]))
        lo = np.full((n_cl, 2), np.inf)
        hi = np.full((n_cl, 2), -np.inf)
        np.minimum.at(lo, labels, points[:, :2])
        np.maximum.at(hi, labels, points[:, :2])
        inside = cand & np.all((lo <= c) & (c <= hi), axis=1)
        if inside.any():
            sel_pts = np.flatnonzero(inside[labels])
            _, j = cKDTree(points[sel_pts, :2]).query(c)
            best = int(labels[sel_pts[j]])
            rep.selection = f"the cluster at the ROI centre ({c[0]:.0f}, {c[1]:.0f})"
            return best
    best = int(np.argmax(np.where(cand, size, -np.inf)))
    rep.selection = "the largest cluster above the table" if table is not None else "the largest cluster"
    return best


def record_removed(points: np.ndarray, labels: np.ndarray, keep: int, weights: np.ndarray, rep: CleanReport):
    other = labels != keep
    rep.removed_clusters = int(len(np.unique(labels[other])))
    rep.removed_cluster_points = int(other.sum())
    if rep.removed_clusters:
        size = np.bincount(labels[other], weights=weights[other], minlength=int(labels.max()) + 1)
        big = int(np.argmax(size))
        sel = labels == big
        rep.largest_removed_cluster = {"points": int(sel.sum()), "bounds": bounds_of(points[sel])}


def record_planes(rep: CleanReport, info: dict[str, Any]) -> None:
    rep.rejected_planes = list(info.get("rejected", []))
    sup = info.get("support")
    rep.table_support = None if sup is None else {k: (round(v, 4) if isinstance(v, float) else v)
                                                  for k, v in sup.items()}
    for r in rep.rejected_planes:
        if "rise_fraction" in r:
            rep.notes.append(f"a plane (tilt {r['tilt_deg']:.1f}°, {r['on']} points on it) was not taken for the "
                             f"table: the surface above it rises continuously out of it "
                             f"(rise {r['rise_fraction']:.2f}, "
                             f"climb {r['climb_area']:.0f} mm²), so it cuts through the part")


def supports(points: np.ndarray, labels: np.ndarray, keep: int, up: np.ndarray, margin: float,
              tol: float) -> np.ndarray:
    """(n_clusters,) bool: the clusters that hold the part up (a fixture): wholly lower
    than the kept part's lowest point (along ``up``, within ``tol``) and, in plan view,
    overlapping the kept part's box grown by ``margin``. A second part lying beside the
    part, or standing as high, is not one."""
    n_cl = int(labels.max()) + 1
    h = points @ up
    top = np.full(n_cl, -np.inf)
    np.maximum.at(top, labels, h)
    frame = plane_frame(up)
    xy = points @ frame
    lo = np.full((n_cl, 2), np.inf)
    hi = np.full((n_cl, 2), -np.inf)
    np.minimum.at(lo, labels, xy)
    np.maximum.at(hi, labels, xy)
    kept = labels == keep
    low = float(h[kept].min())
    overlap = np.all((lo <= hi[keep] + margin) & (hi >= lo[keep] - margin), axis=1)
    out = (top <= low + tol) & overlap
    out[keep] = False
    return out


def record_removed_clusters(rep: CleanReport, points: np.ndarray, labels: np.ndarray, keep: int, weights: np.ndarray,
                      vertex_sets, params: CleanParams, margin: float) -> None:
    """Record the fixture (support) clusters removed and the largest other one, the
    candidate second part the remnant guard weighs (``second_cluster``)."""
    up = np.asarray(params.up, float) / np.linalg.norm(params.up)
    sup = supports(points, labels, keep, up, margin, params.table_tolerance)
    n_cl = len(sup)
    size = np.bincount(labels, weights=weights, minlength=n_cl)
    count = np.bincount(labels, minlength=n_cl)
    rep.removed_support_clusters = int(sup.sum())
    rep.removed_support_points = int(count[sup].sum())
    other = np.ones(n_cl, dtype=bool)
    other[keep] = False
    other &= ~sup
    area = size if rep.kind == "mesh" else size * float(rep.spacing) ** 2
    big_piece = other & (area >= params.report_cluster_mm2)
    weighed = other & ~big_piece if params.separate_parts else other  # pieces planned apart are not remnants
    rep.removed_other_points = int(count[weighed].sum())
    rep.removed_other_size = float(size[weighed].sum())
    if weighed.any():
        big = int(np.argmax(np.where(weighed, size, -np.inf)))
        sel = vertex_sets(big)
        rep.second_cluster = {"points": int(len(sel)), "size": float(size[big]), "bounds": bounds_of(sel)}
    listed = np.flatnonzero(big_piece)
    rep.dropped_clusters = []
    for k in listed[np.argsort(-area[listed], kind="stable")][:20]:
        sel = vertex_sets(int(k))
        b = bounds_of(sel)
        centre = np.mean(sel, axis=0)
        at = sel[int(np.argmin(np.linalg.norm(sel - centre, axis=1)))]  # on the piece, unlike a ring's centre
        rep.dropped_clusters.append({"points": int(len(sel)), "area_mm2": round(float(area[k]), 1),
                                     "centre": [round(float(x), 1) for x in centre],
                                     "at": [float(x) for x in at], "bounds": b})


