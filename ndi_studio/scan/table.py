"""The table under the part: RANSAC planes, how much of the scan rests on each, and the
choice of the table plane (a plane the part rises out of continuously cuts through the
part, it is no table). Units mm, robot base frame."""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..geometry import plane_frame, unique_rows
from .clean_params import CleanParams
from .clusters import cluster_points
from .importer import MIN_POINTS
from .meshing import measure_spacing, planes_from_neighbors

log = logging.getLogger(__name__)


def ransac_plane(points: np.ndarray, threshold: float, iterations: int = 400, seed: int = 0,
                 max_sample: int = 30000) -> tuple[np.ndarray, float] | None:
    """Best plane (unit normal n, offset d: n . p + d = 0) by seeded RANSAC, refined by
    least squares on its inliers. Scoring runs on a fixed random subsample."""
    n_pts = len(points)
    if n_pts < 3:
        return None
    rng = np.random.default_rng(seed)
    sample = points[np.sort(rng.choice(n_pts, size=min(max_sample, n_pts), replace=False))]
    tri = rng.integers(0, len(sample), size=(iterations, 3))
    a, b, c = sample[tri[:, 0]], sample[tri[:, 1]], sample[tri[:, 2]]
    nrm = np.cross(b - a, c - a)
    ln = np.linalg.norm(nrm, axis=1)
    ok = ln > 1e-12
    if not ok.any():
        return None
    nrm, a = nrm[ok] / ln[ok, None], a[ok]
    d = -np.einsum("ij,ij->i", nrm, a)
    best, best_count = 0, -1
    for s in range(0, len(nrm), 64):
        cnt = (np.abs(sample @ nrm[s:s + 64].T + d[s:s + 64]) < threshold).sum(axis=0)
        j = int(np.argmax(cnt))
        if cnt[j] > best_count:
            best, best_count = s + j, int(cnt[j])
    n, off = nrm[best], d[best]
    for _ in range(3):  # least-squares refinement on all inliers
        inl = np.abs(points @ n + off) < threshold
        if inl.sum() < 3:
            break
        q = points[inl]
        c0 = q.mean(axis=0)
        _, _, vt = np.linalg.svd(q - c0, full_matrices=False)
        n = vt[2]
        off = -float(n @ c0)
    return n / np.linalg.norm(n), float(off)


def plan_area(xy: np.ndarray, cell: float) -> float:
    """Plan-view area (mm²) of the cells of size ``cell`` that hold a point of ``xy``."""
    if len(xy) == 0:
        return 0.0
    return float(len(unique_rows(np.floor(xy / cell).astype(np.int64)))) * cell * cell


def plane_support(points: np.ndarray, n: np.ndarray, off: float, spacing: float,
                  params: CleanParams) -> dict[str, float]:
    """How a candidate plane meets what lies above it (see step 4 of the module docstring).

    ``band``: the points between ``table_tolerance`` and the clear height above the
    plane; ``linked``: band points joined to the plane's inliers by single linkage at
    the cluster gap (through other band points). ``rise_fraction``: the plan-view area
    of the linked points over that of everything above the plane. ``climb_area`` (mm²):
    the plan-view area of the *climbing* points — linked, more than 2 x tolerance up, at
    least their height less the tolerance away in plan from the nearest inlier, and with
    a local plane (``slope_neighbors`` nearest) within 45° of the plane: a surface rising
    out of the plane at 45° or less, as a part does and a wall, a veil or a fixture side
    does not — taken as the smaller of the band's lower and upper halves, so only a
    surface that climbs through the whole band counts (a slightly raised patch of the
    table does not).
    """
    tol = params.table_tolerance
    clear = params.table_clear_height if params.table_clear_height else 4.0 * tol
    gap = params.cluster_gap if params.cluster_gap else params.cluster_gap_factor * spacing
    dist = points @ n + off
    on = np.abs(dist) <= tol
    above = dist > tol
    band = above & (dist <= clear)
    frame = plane_frame(n)
    cell = 2.0 * spacing
    a_above = plan_area(points[above] @ frame, cell)
    out = {"rise_fraction": 0.0, "climb_area": 0.0, "linked_points": 0, "band_points": int(band.sum()),
           "above_area": a_above, "clear_height": float(clear)}
    if not band.any() or not on.any():
        return out
    # only the inliers near a band point can link to it
    kb = np.floor(points[band] / gap).astype(np.int64)
    shifts = np.stack(np.meshgrid(*([np.arange(-1, 2)] * 3), indexing="ij"), -1).reshape(-1, 3)
    near_keys = unique_rows((kb[:, None, :] + shifts[None, :, :]).reshape(-1, 3))
    on_idx = np.flatnonzero(on)
    ko = np.floor(points[on_idx] / gap).astype(np.int64)
    lo = np.minimum(near_keys.min(axis=0), ko.min(axis=0))
    dims = np.maximum(near_keys.max(axis=0), ko.max(axis=0)) - lo + 1
    enc = lambda k: np.ravel_multi_index((k - lo).T, dims)  # noqa: E731
    on_idx = on_idx[np.isin(enc(ko), enc(near_keys))]
    if len(on_idx) == 0:
        return out
    band_idx = np.flatnonzero(band)
    sub = np.concatenate([on_idx, band_idx])
    lab = cluster_points(points[sub], gap)
    has_on = np.zeros(int(lab.max()) + 1, dtype=bool)
    has_on[lab[:len(on_idx)]] = True
    linked = band_idx[has_on[lab[len(on_idx):]]]
    out["linked_points"] = int(len(linked))
    if len(linked) == 0:
        return out
    out["rise_fraction"] = plan_area(points[linked] @ frame, cell) / max(a_above, cell * cell)
    up = linked[dist[linked] > 2.0 * tol]
    if len(up):
        d_plan, _ = cKDTree(points[on_idx] @ frame).query(points[up] @ frame, workers=-1)
        up = up[d_plan >= dist[up] - tol]
    if len(up):  # and locally no steeper than 45° (a wall next to a shadow is far from inliers too)
        k = int(min(params.slope_neighbors, len(sub)))
        _, nb = cKDTree(points[sub]).query(points[up], k=k, workers=-1)
        nrm = planes_from_neighbors(points[sub], nb.reshape(len(up), -1))[1]
        climb = up[np.abs(nrm @ n) >= math.cos(math.radians(45.0))]
        # through the whole band: the smaller of its lower and upper halves
        mid = 0.5 * (2.0 * tol + clear)
        out["climb_area"] = min(plan_area(points[climb[dist[climb] <= mid]] @ frame, cell),
                                plan_area(points[climb[dist[climb] > mid]] @ frame, cell))
    return out


def plane_cuts_part(support: dict[str, float], spacing: float, params: CleanParams, scale: float = 1.0) -> bool:
    """The plane cuts through the part (``scale`` < 1: "nearly", for a weak plane)."""
    return (support["rise_fraction"] >= scale * params.table_max_rise_fraction
            or support["climb_area"] >= scale * params.table_max_climb_area * spacing * spacing)


def find_table(points: np.ndarray, params: CleanParams, spacing: float | None = None,
               info: dict[str, Any] | None = None) -> tuple[np.ndarray, float, float] | None:
    """(unit normal pointing up, offset, tilt degrees) of the table plane, or None.

    ``spacing``: the point spacing (measured if None). ``info`` (a dict, optional)
    receives ``support`` (:func:`plane_support` of the accepted plane) and
    ``rejected`` (one record per plane tried and turned down).
    """
    up = np.asarray(params.up, dtype=float)
    up = up / np.linalg.norm(up)
    info = info if info is not None else {}
    info.setdefault("rejected", [])
    remaining = np.ones(len(points), dtype=bool)
    for attempt in range(4):
        cand = points[remaining]
        if len(cand) < max(3, params.table_min_fraction * len(points)):
            return None
        fit = ransac_plane(cand, params.table_tolerance, params.ransac_iterations, params.seed + attempt)
        if fit is None:
            return None
        n, off = fit
        if n @ up < 0:
            n, off = -n, -off
        dist = points @ n + off
        on = np.abs(dist) < params.table_tolerance
        if on.sum() < params.table_min_fraction * len(points):
            return None
        tilt = math.degrees(math.acos(min(1.0, float(n @ up))))
        above = int((dist > params.table_tolerance).sum())
        below = int((dist < -params.table_tolerance).sum())
        record = {"tilt_deg": round(tilt, 3), "on": int(on.sum()), "above": above, "below": below}
        if (tilt <= params.table_max_tilt_deg and above >= MIN_POINTS
                and below <= params.table_max_below_fraction * (above + below)):
            if spacing is None:
                spacing = measure_spacing(points)
            support = plane_support(points, n, off, spacing, params)
            if not plane_cuts_part(support, spacing, params):
                info["support"] = support
                return n, off, tilt
            record.update(reason="the surface above it rises continuously out of it: it cuts through the part",
                          **{k: support[k] for k in ("rise_fraction", "climb_area", "linked_points")})
        else:
            record["reason"] = "not a table under the part (tilt, points above, or points below)"
        info["rejected"].append(record)
        log.info("plane %d (tilt %.1f°, %d on, %d above, %d below) is not a table: %s",
                 attempt, tilt, int(on.sum()), above, below, record["reason"])
        remaining &= ~on
    return None
