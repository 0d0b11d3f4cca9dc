"""Cleaning: from an as-fixtured capture to the part alone.

Paper, Sec. III-A: the scan is "an as-manufactured, as-fixtured point cloud"; before
meshing and planning the part must be separated from what it sits on. Input: a
:class:`~ndi_studio.scan.importer.Scan` (mm, robot base frame). Steps, each
reported in :class:`CleanReport`:

1. **Region of interest** — keep what lies inside an axis-aligned box of the base
   frame, ``(xmin, ymin, zmin, xmax, ymax, zmax)`` mm (from ``--roi`` or the cell's
   ``[roi] box``); a mesh keeps the faces whose three vertices are inside.
2. **Statistical outliers** (point clouds) — a point whose mean distance to its
   ``outlier_neighbors`` nearest neighbours exceeds both ``mean + outlier_std_ratio x
   std`` and ``outlier_spacing_factor x median`` of that figure over the scan is
   dropped (the second bound keeps outline and steep-face points of a clean scan).
3. **Voxel downsampling** (point clouds, optional) — to ``target_spacing`` mm, by
   averaging the points of each voxel (deterministic: voxels in key order).
4. **Table** — the table is the dominant plane *under* the part, with the part clear
   above it: a seeded RANSAC plane (numpy, vectorised) is accepted only if it is within
   ``table_max_tilt_deg`` of horizontal (``up`` = +z of the base), holds at least
   ``table_min_fraction`` of the points, nearly everything off it lies above it, and
   the surface above does not rise continuously out of it (:func:`plane_support`):
   the *band* is what lies between ``table_tolerance`` and the clear height
   (``table_clear_height``, default 4 x tolerance = 10 mm) above the plane; band points
   joined to the plane's inliers by single linkage at the cluster gap are *linked*.
   A real table meets the part only through walls, veils and fixture sides (steep, a
   sliver in plan) or not at all (the part sits on a fixture, a gap away); a plane
   through a flat or gently curved part meets the rest of the part as one continuous,
   shallow surface. So the plane is turned down, as cutting through the part, if the
   linked points cover ``table_max_rise_fraction`` (0.2) or more of the plan-view area
   of everything above it (a flat or gently curved part: most of what is above is the
   same surface, just off the plane), or if a linked surface climbs through the whole
   band at 45° or less (locally, and from the nearest inlier) over at least
   ``table_max_climb_area`` (50) spacings² in plan in both halves of the band above
   2 x tolerance (a tall part with a flat patch). Then the next plane is tried (up to
   four). Points within ``table_tolerance`` of the accepted plane, or below it, are
   removed (for a mesh: those vertices and every face touching them). Planes turned
   down are listed in the report (``rejected_planes``), the accepted one's measures in
   ``table_support``. The rule is shape- and rotation-free: it uses only heights above
   the plane, plan-view areas in the plane's frame and connectivity.
5. **Steep faces** — surfaces within ``90 - max_slope_deg`` degrees of the viewing
   direction (+z) are dropped: on range scans they are mostly veils (the skirts a
   scanner stretches between a part's edge and the background) and fixture sides, and
   the probe cannot hold its water column on them from above anyway. Sample parts
   have slopes of at most 60 degrees.
6. **Part selection** — clusters by connectivity (point clouds: single linkage at
   ``cluster_gap``, default 2.5 point spacings, on a voxel grid; meshes: edge-connected
   components). The part is the cluster at the ROI centre (the nearest, in plan view,
   whose footprint box contains the centre), else the largest above the table (by
   point count; by area for meshes). Everything else (fixture, stray pieces) is
   reported as removed.
7. **Remnant guard** — the kept part is flagged (``remnant``, with a ``REMNANT:`` note
   per reason and ``WARNING:`` lines in the summary) if (a) it is smaller than
   ``remnant_fraction`` (1/2) of the other clusters removed, (b) the table plane
   removed more points than were kept and is a weak table (its rise fraction or climb
   area at least half the limits of step 4), or (c) the largest other removed cluster
   is at least ``second_part_fraction`` (1/4) of the kept part: two parts in one scan,
   or the part split in two (sizes: points; area for a mesh). Fixtures do not count
   in (a) and (c): a cluster wholly lower than the part's lowest point whose plan-view
   box meets the part's (grown by two cluster gaps) holds the part up; it is counted
   in ``removed_support_clusters``. ``ndi-studio plan`` then writes the plan but no
   RAPID unless ``--accept-remnant``; ``ndi-studio mesh`` warns.

All of it is deterministic (fixed seeds, sorted keys); errors (an ROI that removes
everything, nothing left of the part) raise :class:`~ndi_studio.errors.NdiError`.
"""

from __future__ import annotations

import logging
import math
from typing import Any, Sequence

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from ..config import parse_roi
from ..errors import NdiError
from ..geometry import unique_rows
from .clean_params import CleanParams, CleanReport
from .clusters import bounds_of, cluster_points, record_planes, record_removed, record_removed_clusters, select_part
from .importer import MIN_POINTS, Scan
from .meshing import local_planes, measure_spacing, planes_from_neighbors
from .table import find_table, plane_cuts_part
from ..surface.topology import Topology, compact, triangle_areas

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------
# parameters and report


# --------------------------------------------------------------------------------------
# helpers


def _voxel_average(points: np.ndarray, size: float) -> np.ndarray:
    keys = np.floor(points / size).astype(np.int64)
    _, inv = unique_rows(keys, return_inverse=True)
    inv = inv.ravel()
    cnt = np.bincount(inv)
    return np.column_stack([np.bincount(inv, weights=points[:, a]) / cnt for a in range(3)])


# --------------------------------------------------------------------------------------
# the two paths


def _roi_mask(points: np.ndarray, roi) -> np.ndarray:
    lo, hi = np.asarray(roi[:3]), np.asarray(roi[3:])
    return np.all((points >= lo) & (points <= hi), axis=1)


def _roi_error(points: np.ndarray, roi) -> NdiError:
    lo, hi = points.min(axis=0), points.max(axis=0)
    return NdiError(f"the ROI {list(roi)} removes the whole scan, which spans "
                    f"[{lo[0]:.0f}, {lo[1]:.0f}, {lo[2]:.0f}] to [{hi[0]:.0f}, {hi[1]:.0f}, {hi[2]:.0f}] mm",
                    "check the ROI (mm, robot base frame), the units (--units) and the hand-eye calibration")


#: points per k-nearest-neighbour query batch: bounds the memory of a dense scan's
#: neighbourhoods (a 3,000,000-point scan in 12 batches, not one of 0.8 GB)
NEIGHBOUR_BATCH = 250_000


def _neighbours(tree: cKDTree, pts: np.ndarray, rows: np.ndarray, k: int) -> np.ndarray:
    """(len(rows), k) indices into ``pts`` of the k nearest points of ``pts[rows]`` (itself first)."""
    k = int(min(k, len(pts)))
    return tree.query(pts[rows], k=k, workers=-1)[1].reshape(len(rows), k)


def _mean_neighbour_distance(tree: cKDTree, pts: np.ndarray, k: int) -> np.ndarray:
    """(N,) mean distance, mm, of every point to its ``k`` nearest other points (in batches)."""
    kk = int(min(k + 1, len(pts)))
    out = np.empty(len(pts))
    for a in range(0, len(pts), NEIGHBOUR_BATCH):
        d = tree.query(pts[a:a + NEIGHBOUR_BATCH], k=kk, workers=-1)[0].reshape(-1, kk)
        out[a:a + NEIGHBOUR_BATCH] = d[:, 1:].mean(axis=1)
    return out


def _normals(tree: cKDTree, pts: np.ndarray, rows: np.ndarray, k: int) -> np.ndarray:
    """(len(rows), 3) unit normals of the planes of the k nearest points of ``pts[rows]``."""
    out = np.empty((len(rows), 3))
    for a in range(0, len(rows), NEIGHBOUR_BATCH):
        r = rows[a:a + NEIGHBOUR_BATCH]
        out[a:a + len(r)] = planes_from_neighbors(pts, _neighbours(tree, pts, r, k))[1]
    return out


def _check_sheet(pts: np.ndarray, idx: np.ndarray, params: CleanParams) -> None:
    """Refuse a cloud whose points do not lie on sheets (a noise-only or volumetric
    scan): the median surface variation λ3 / (λ1 + λ2 + λ3) of the neighbourhoods ``idx``
    (k = slope_neighbors + 1, of a deterministic sample of about 4000 points) is near 0 on a
    scanned surface, even a noisy or curved one (measured: at most 0.035, for 0.1 mm
    noise at 0.3 mm spacing), and about 0.16 in a uniform cloud (k = 12)."""
    if params.max_surface_variation is None or len(pts) < 50:
        return
    nb = pts[np.clip(idx, 0, len(pts) - 1)]
    c = nb - nb.mean(axis=1, keepdims=True)
    ev = np.linalg.eigvalsh(np.einsum("nki,nkj->nij", c, c))
    var = ev[:, 0] / np.maximum(ev.sum(axis=1), 1e-300)
    med = float(np.median(var))
    if med > params.max_surface_variation:
        raise NdiError(f"the scan's points do not lie on a surface (median local surface variation {med:.2f}; a "
                       f"scanned sheet gives under {params.max_surface_variation:g}): noise only, or not a scan",
                       "check the scan file, its units and the ROI")


def _clean_points(scan: Scan, params: CleanParams, roi, rep: CleanReport) -> o3d.geometry.PointCloud:
    pts = scan.points
    up = np.asarray(params.up, dtype=float)
    if roi is not None:
        m = _roi_mask(pts, roi)
        rep.removed_by_roi = int((~m).sum())
        if not m.any():
            raise _roi_error(pts, roi)
        pts = pts[m]
        if len(pts) < MIN_POINTS:
            raise NdiError(f"only {len(pts)} points are inside the ROI {list(roi)}; at least {MIN_POINTS} needed",
                           "enlarge the ROI or check units and calibration")
    # statistical outliers; the same neighbourhoods (in the whole scan) give the
    # sheet check and, where the scan is not thinned, the normals for the slope test
    tree = cKDTree(pts)
    md = _mean_neighbour_distance(tree, pts, params.outlier_neighbors)
    thr = max(md.mean() + params.outlier_std_ratio * md.std(), params.outlier_spacing_factor * np.median(md))
    keep = md <= thr
    rep.removed_outliers = int((~keep).sum())
    slope = params.max_slope_deg is not None and params.max_slope_deg < 90
    kept = np.flatnonzero(keep)
    rep.spacing = measure_spacing(pts[kept])
    thin = bool(params.target_spacing and rep.spacing < params.target_spacing)
    if not thin:   # a denser scan is judged at the spacing the chain works at, once thinned
        _check_sheet(pts, _neighbours(tree, pts, kept[::max(1, len(pts) // 4000)], params.slope_neighbors + 1),
                     params)
    nrm = _normals(tree, pts, kept, params.slope_neighbors) if slope and not thin else None
    pts = pts[kept]
    del tree
    if thin:
        n0 = len(pts)
        pts = _voxel_average(pts, params.target_spacing)
        rep.voxel_size = float(params.target_spacing)
        rep.removed_by_voxel = n0 - len(pts)
        rep.spacing = measure_spacing(pts)
        t2 = cKDTree(pts)
        _check_sheet(pts, _neighbours(t2, pts, np.arange(0, len(pts), max(1, len(pts) // 4000)),
                                      params.slope_neighbors + 1), params)
        del t2
        nrm = local_planes(pts, params.slope_neighbors)[1] if slope else None
    pts, nrm, table = _remove_table(pts, nrm, params, rep)
    if len(pts) < MIN_POINTS:
        raise too_few_left(rep, len(pts), params, "after removing the table plane")
    # steep faces
    if nrm is not None:
        steep = np.abs(nrm @ up) < math.cos(math.radians(params.max_slope_deg))
        rep.removed_steep = int(steep.sum())
        pts = pts[~steep]
    if len(pts) < MIN_POINTS:
        raise too_few_left(rep, len(pts), params, "after cleaning")
    # clusters
    gap = params.cluster_gap if params.cluster_gap else params.cluster_gap_factor * rep.spacing
    labels = cluster_points(pts, gap)
    rep.clusters = int(labels.max()) + 1
    w = np.ones(len(pts))
    best = select_part(pts, labels, w, roi, table, params, rep)
    record_removed(pts, labels, best, w, rep)
    record_removed_clusters(rep, pts, labels, best, w, lambda k: pts[labels == k], params, 2.0 * gap)
    order = np.argsort(labels, kind="stable")
    groups = np.split(pts[order], np.flatnonzero(np.diff(labels[order])) + 1)
    rep.keep_pieces([g for g, k in zip(groups, np.unique(labels)) if k != best])
    pts = pts[labels == best]
    if len(pts) < MIN_POINTS:
        raise NdiError(f"the part is only {len(pts)} points after cleaning; at least {MIN_POINTS} are needed",
                       "check the ROI, the units and that the part is in the scan")
    rep.kept_points = int(len(pts))
    rep.kept_bounds = bounds_of(pts)
    check_remnant(rep, params, float(rep.kept_points))
    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))


def too_few_left(rep: CleanReport, left: int, params: CleanParams, when: str) -> NdiError:
    """The error for a point cloud that cleaning left with fewer than MIN_POINTS points:
    what removed how many (the counts of ``rep`` so far), and what to do about the
    step that removed the most."""
    steps = {"roi": ("the ROI", rep.removed_by_roi), "outliers": ("outliers", rep.removed_outliers),
             "voxel": ("thinning merged", rep.removed_by_voxel),
             "table": ("the table plane", rep.removed_table + rep.removed_below_table),
             "steep": (f"steep faces (slope > {params.max_slope_deg:g}°)" if params.max_slope_deg is not None
                       else "steep faces", rep.removed_steep)}
    top = max(steps, key=lambda k: steps[k][1])
    hints = {"steep": "most of the scan is steeper than the slope limit as seen from +z of the robot base: the part "
                      "stands on edge or is seen from the side; lay it flat under the scanner, or check the frame "
                      "(units, hand-eye calibration: +z of the base points up)",
             "table": "the scan may hold only the table; check the ROI and that the part is in the scan",
             "roi": "enlarge the ROI (mm, robot base frame) or check the units and the calibration",
             "outliers": "the scan is too sparse or noisy for its neighbourhoods; check the scan file and its units",
             "voxel": "the scan is coarser than it looks to thinning: give a smaller --mesh-spacing"}
    removed = ", ".join(f"{name} {n}" for name, n in steps.values() if n)
    return NdiError(f"only {left} points are left {when}: of the {rep.input_points} points of the scan, "
                    f"{removed or 'nothing was removed'}; most went to {steps[top][0]}", hints[top])


def _remove_table(pts: np.ndarray, nrm: np.ndarray | None, params: CleanParams, rep: CleanReport):
    """The table plane found (with ``params.remove_table``) and the points on it or below
    it dropped, with their normals; the plane, its tilt and the counts in ``rep``.
    Returns (points (N, 3) mm, normals or None, the table (normal, offset mm, tilt °) or
    None)."""
    info: dict[str, Any] = {}
    table = find_table(pts, params, rep.spacing, info) if params.remove_table else None
    record_planes(rep, info)
    if table is not None:
        n, off, tilt = table
        dist = pts @ n + off
        on = np.abs(dist) <= params.table_tolerance
        below = dist < -params.table_tolerance
        rep.table_plane = [float(x) for x in n] + [float(off)]
        rep.table_tilt_deg = float(tilt)
        rep.removed_table, rep.removed_below_table = int(on.sum()), int(below.sum())
        pts = pts[~(on | below)]
        nrm = nrm[~(on | below)] if nrm is not None else None
    return pts, nrm, table


def _clean_mesh(scan: Scan, params: CleanParams, roi, rep: CleanReport) -> o3d.geometry.TriangleMesh:
    v, tri = scan.points, scan.triangles.astype(np.int64)
    up = np.asarray(params.up, dtype=float)
    rep.input_triangles = int(len(tri))
    alive = np.ones(len(v), dtype=bool)
    if roi is not None:
        alive = _roi_mask(v, roi)
        rep.removed_by_roi = int((~alive).sum())
        if not alive.any():
            raise _roi_error(v, roi)
    tri = tri[alive[tri].all(axis=1)]
    if len(tri) == 0:
        raise NdiError(f"no face of the mesh lies inside the ROI {list(roi)}", "enlarge the ROI")
    used = np.zeros(len(v), dtype=bool)
    used[tri.ravel()] = True
    rep.spacing = float(np.median(np.linalg.norm(v[tri[:, 0]] - v[tri[:, 1]], axis=1)))
    info: dict[str, Any] = {}
    table = find_table(v[used], params, rep.spacing, info) if params.remove_table else None
    record_planes(rep, info)
    if table is not None:
        n, off, tilt = table
        dist = v @ n + off
        on = used & (np.abs(dist) <= params.table_tolerance)
        below = used & (dist < -params.table_tolerance)
        rep.table_plane = [float(x) for x in n] + [float(off)]
        rep.table_tilt_deg = float(tilt)
        rep.removed_table, rep.removed_below_table = int(on.sum()), int(below.sum())
        gone = on | below
        tri = tri[~gone[tri].any(axis=1)]
    if len(tri) == 0:
        raise NdiError("nothing of the mesh is left after removing the table plane", "check the ROI")
    if params.max_slope_deg is not None and params.max_slope_deg < 90:
        p = v[tri]
        fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        ln = np.linalg.norm(fn, axis=1)
        steep = np.abs(fn @ up) < math.cos(math.radians(params.max_slope_deg)) * np.maximum(ln, 1e-300)
        before = np.zeros(len(v), dtype=bool)
        before[tri.ravel()] = True
        tri = tri[~steep]
        after = np.zeros(len(v), dtype=bool)
        after[tri.ravel()] = True
        rep.removed_steep = int((before & ~after).sum())
        rep.notes.append(f"{int(steep.sum())} steep faces (slope > {params.max_slope_deg:g}°) removed")
    if len(tri) == 0:
        raise NdiError("nothing of the mesh is left after removing steep faces",
                       "the mesh may be seen edge-on; check the frame (hand-eye) or raise max_slope_deg")
    v2, tri2 = compact(v, tri)
    n_comp, labels = Topology(tri2, len(v2)).components()
    rep.clusters = n_comp
    area = triangle_areas(v2, tri2)
    cen = v2[tri2].mean(axis=1)
    best = select_part(cen, labels, area, roi, table, params, rep)
    other = labels != best
    rep.removed_clusters = int(len(np.unique(labels[other])))
    keep_v = np.zeros(len(v2), dtype=bool)
    keep_v[tri2[~other].ravel()] = True
    drop_v = np.zeros(len(v2), dtype=bool)
    drop_v[tri2[other].ravel()] = True
    rep.removed_cluster_points = int((drop_v & ~keep_v).sum())
    if rep.removed_clusters:
        size = np.bincount(labels[other], weights=area[other], minlength=n_comp)
        big = int(np.argmax(size))
        sel = np.unique(tri2[labels == big].ravel())
        rep.largest_removed_cluster = {"points": int(len(sel)), "area": float(size[big]),
                                       "bounds": bounds_of(v2[sel])}
    if rep.removed_clusters:
        record_removed_clusters(rep, cen, labels, best, area, lambda k: v2[np.unique(tri2[labels == k].ravel())], params,
                          5.0 * rep.spacing)
    rep.keep_pieces([v2[np.unique(tri2[labels == k].ravel())] for k in np.unique(labels[other])])
    v3, tri3 = compact(v2, tri2[~other])
    rep.kept_points, rep.kept_triangles = int(len(v3)), int(len(tri3))
    rep.kept_area = float(area[~other].sum())
    rep.kept_bounds = bounds_of(v3)
    check_remnant(rep, params, rep.kept_area)
    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v3), o3d.utility.Vector3iVector(tri3.astype(np.int32)))


def clean_scan(scan: Scan, params: CleanParams = CleanParams(), roi=None):
    """Clean an imported scan; returns (PointCloud or TriangleMesh, :class:`CleanReport`).

    ``roi``: None (no crop), a 6-sequence or a "xmin,...,zmax" string (mm, base frame).
    """
    roi = parse_roi(roi)
    rep = CleanReport(kind="mesh" if scan.is_mesh else "point_cloud", input_points=scan.n_points,
                      roi=None if roi is None else [float(x) for x in roi])
    out = _clean_mesh(scan, params, roi, rep) if scan.is_mesh else _clean_points(scan, params, roi, rep)
    log.info(rep.summary())
    return out, rep


def check_remnant(rep: CleanReport, params: CleanParams, kept_size: float) -> None:
    """Flag a kept part that is only a remnant of what was removed (step 7)."""
    unit = "mm²" if rep.kind == "mesh" else "points"
    reasons = []
    if kept_size < params.remnant_fraction * rep.removed_other_size:
        reasons.append(f"the part kept ({kept_size:.0f} {unit}) is less than {params.remnant_fraction:g} of the "
                       f"other clusters removed ({rep.removed_other_size:.0f} {unit}, fixtures under the part not "
                       f"counted): it may be a remnant of the part")
    sup = rep.table_support
    if (sup is not None and rep.removed_table > rep.kept_points
            and plane_cuts_part(sup, rep.spacing, params, scale=0.5)):
        reasons.append(f"the table plane removed {rep.removed_table} points, more than the {rep.kept_points} kept, and "
                       f"it is a weak table (rise {sup['rise_fraction']:.2f}, climb {sup['climb_area']:.0f} mm²): it "
                       f"may run through the part")
    big = rep.second_cluster
    if big is not None:
        size = float(big["size"])
        if kept_size and size >= params.second_part_fraction * kept_size:
            lo, hi = big["bounds"]
            reasons.append(f"a second part? a removed cluster of {size:.0f} {unit} is {size / kept_size:.0%} "
                           f"of the kept "
                           f"part ({kept_size:.0f} {unit}); it spans [{lo[0]:.0f}, {lo[1]:.0f}, {lo[2]:.0f}] to "
                           f"[{hi[0]:.0f}, {hi[1]:.0f}, {hi[2]:.0f}] mm")
    if reasons:
        rep.remnant = True
        rep.remnant_reasons = reasons
        for r in reasons:
            rep.notes.append(f"REMNANT: {r}")
            log.warning("REMNANT: %s", r)
