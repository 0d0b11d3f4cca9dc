"""Segmentation: a Morse-style decomposition into surfaces the planner can take.

Paper, Sec. III-A: each segment must have **no interior holes** and a **one-to-one
projection onto its primary-secondary (PCA v1-v2) plane**; the decomposition "sweeps
across the part along the principal axis, identifying critical points where the
continuity of the sweep line changes due to interior holes or part geometry. At the
critical points, new segments are formed."

Units mm, robot base frame. Per connected component of the mesh:

0. **Notch cuts** (beyond the paper, :mod:`.notch_cuts`) — the sweep never splits
   an L-, T- or U-shaped outline (the sweep line's piece count does not change), so
   the component is first cut at the reflex corners of its outline, along the
   continuation of one of the corner's edges; each piece is swept on its own.
1. **Sweep** — PCA of the component's vertices (paper Eq. 1-2); stations every
   ``station_step`` mm along v1. At each station the mesh is sliced: every edge the
   station plane crosses gives a cut point, every crossing triangle joins its two cut
   points, and the connected pieces of that graph (all stations at once, one sparse
   connected-components call) are the pieces of the cut. Pieces shorter than
   ``min_piece_length`` are not counted, and a change of the count that lasts less
   than ``min_feature`` mm of sweep is flicker of a ragged outline, not a feature.
2. **Critical stations** — where the count of pieces changes between neighbouring
   stations (a hole, a notch, a concave outline starts or ends). The mesh is split
   exactly along a plane half-way between the two stations (triangles cut in three,
   new vertices shared), and the cells are the edge-connected pieces of each slab
   between critical planes.
3. **Reeb reduction** — across a critical plane, a cell whose only neighbour on that
   side is a cell whose only neighbour back is it (the sweep line's piece just
   continues) is merged with it: splits happen only where pieces branch or join.
4. **Small cells** — a cell of area below ``min_cell_area`` (default
   ``min_cell_area_factor x scan_width²``, 2 x 32² = 2048 mm²: a cell that cannot take
   two passes of the probe is not worth planning alone) is merged into the neighbour
   with which it shares the longest border, provided the union is still a disc and
   still projects one-to-one; 3 is then repeated.
5. **Preconditions** (:func:`check_segment`), checked on every output segment:
   one edge-connected piece, consistently oriented, exactly one boundary loop with
   Euler characteristic 1 (a disc: no holes), no triangle whose projection onto the
   segment's own PCA v1-v2 plane is flipped (fold-over) beyond ``max_flip_fraction``
   of the projected area, and a projected outline whose distant parts do not cross
   (an overlap; a local twist at a noisy sliver is measured by the flips).
6. **Re-split** (:func:`_resplit_failures`) — a segment that fails is split further:
   into its pieces, or by a sweep along its own PCA v2; what still fails is returned
   with ``ok = False``, the reason and, unless it is closed, ``fallback`` (the plan job
   plans it with the raster baseline). ``split`` says why a segment was re-split.
7. **No sliver alone** (:func:`_absorb_slivers`) — a segment under one probe
   footprint (``scan_width x breadth``, 320 mm²) is merged into the neighbour
   sharing the longest seam (if the union still passes, or the neighbour failed
   already), else dropped and listed in ``SegmentReport.dropped``.

Everything is vectorised (numpy / scipy.sparse); merges are decided by Euler
characteristic bookkeeping and dot products, not by rebuilding meshes.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import open3d as o3d
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..errors import NdiError
from ..geometry import jsonable, pca_axes
from ..scan.mesh_params import MeshParams
from ..scan.repair import repair_mesh
from ..surface.topology import Topology, compact, triangle_areas
from ..types import DEFAULT_BREADTH, DEFAULT_SCAN_WIDTH
from .cells import Cells, merge_small, reeb_merge
from .notch_cuts import NotchParams, notch_cuts, piece_frame
from .preconditions import check_segment
from .sweep import cut_counts, drop_short_runs, split_along

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SegmentParams:
    """Segmentation parameters (mm); see the module docstring."""

    station_step: float = 1.0
    max_stations: int = 4000
    min_piece_length: float = 2.0
    min_feature: float = 3.0
    scan_width: float = DEFAULT_SCAN_WIDTH
    breadth: float = DEFAULT_BREADTH
    min_cell_area_factor: float = 2.0
    min_cell_area: float | None = None
    max_flip_fraction: float = 1e-3
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    notch_cuts: bool = True
    notch_min_turn_deg: float = 50.0

    def footprint_area(self) -> float:
        """One probe footprint, w x b (mm²): no segment smaller is emitted on its own."""
        return float(self.scan_width * self.breadth)

    def cell_area_threshold(self) -> float:
        if self.min_cell_area is not None:
            return float(self.min_cell_area)
        return float(self.min_cell_area_factor * self.scan_width ** 2)

    def notch_params(self) -> NotchParams:
        """The notch cuts' parameters (:mod:`.notch_cuts`): pieces at least as large as a cell."""
        return NotchParams(enabled=self.notch_cuts, min_turn_deg=self.notch_min_turn_deg,
                           min_piece_area=self.cell_area_threshold(), scan_width=self.scan_width,
                           max_flip_fraction=self.max_flip_fraction)


@dataclass
class Segment:
    """One surface segment for the planner (mm, base frame).

    ``axes`` rows are the PCA directions v1 (primary, scan), v2 (secondary, index),
    v3 (normal side, towards the probe), right-handed; ``eigenvalues`` λ1 ≥ λ2 ≥ λ3
    (mm², covariance of the vertices, paper Eq. 2); ``extent`` the segment's size
    along v1, v2, v3. ``ok`` is True when every precondition holds; otherwise
    ``reason`` says which failed. ``checks`` holds the measured figures.

    ``split``: why this segment came out of a re-split of a failing one (None: the
    first decomposition's). ``fallback``: for a segment that still fails but can be
    planned by a baseline, ``{"planner", "reason"}`` (the plan job plans it so).
    ``merged_slivers``: the slivers (under one probe footprint) merged into it.
    """

    id: int
    mesh: o3d.geometry.TriangleMesh
    area: float
    boundary_length: float
    centroid: np.ndarray
    axes: np.ndarray
    eigenvalues: np.ndarray
    extent: np.ndarray
    boundary_loops: int
    ok: bool
    reason: str | None
    checks: dict[str, Any] = field(default_factory=dict)
    component: int = 0
    split: str | None = None
    fallback: dict[str, Any] | None = None
    merged_slivers: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": int(self.id),
            "component": int(self.component),
            "ok": bool(self.ok),
            "reason": self.reason,
            "split": self.split,
            "fallback": self.fallback,
            "merged_slivers": jsonable(self.merged_slivers),
            "area_mm2": round(float(self.area), 6),
            "boundary_length_mm": round(float(self.boundary_length), 6),
            "boundary_loops": int(self.boundary_loops),
            "vertices": int(len(self.mesh.vertices)),
            "triangles": int(len(self.mesh.triangles)),
            "centroid": [round(float(x), 6) for x in self.centroid],
            "pca": {
                "axes": [[round(float(x), 9) for x in row] for row in self.axes],
                "eigenvalues": [round(float(x), 6) for x in self.eigenvalues],
                "extent_mm": [round(float(x), 6) for x in self.extent],
            },
            "checks": jsonable(self.checks),
        }


@dataclass
class SegmentReport:
    """How the decomposition went, per mesh component."""

    components: list[dict[str, Any]] = field(default_factory=list)
    segments: int = 0
    failed: int = 0
    min_cell_area: float = 0.0
    min_segment_area: float = 0.0
    repair: dict[str, Any] = field(default_factory=dict)
    split: list[dict[str, Any]] = field(default_factory=list)
    dropped: list[dict[str, Any]] = field(default_factory=list)
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return jsonable({"components": self.components, "segments": self.segments, "failed": self.failed,
                          "min_cell_area_mm2": self.min_cell_area, "min_segment_area_mm2": self.min_segment_area,
                          "repair": self.repair, "split": self.split, "dropped": self.dropped,
                          "seconds": self.seconds})


# --------------------------------------------------------------------------------------
# cells and merging


def _place_planes(v, tri, topo: Topology, h, stations, counts, change, params: SegmentParams) -> list[float]:
    """Exact cut positions for the count changes between stations k and k + 1.

    A change happens at a vertex: for a hole, a notch or a concave outline, at a
    boundary vertex. Every boundary vertex between the two stations is tested (the cut
    counted just before and just after it); the first whose before/after counts match
    the change is the critical point, and the plane is put a hair (``delta``) past it
    on the side with more pieces, so that the pieces do not touch within a slab. If no
    boundary vertex fits (an interior event), the plane goes half-way between the
    stations.
    """
    if not len(change):
        return []
    step = float(stations[1] - stations[0]) if len(stations) > 1 else params.station_step
    delta = 1e-3 * step
    bhe = topo.boundary_he()
    bv = np.unique(bhe.ravel()) if len(bhe) else np.zeros(0, dtype=np.int64)
    bh = np.sort(h[bv])
    cands = []
    for k in change:
        lo, hi = np.searchsorted(bh, [stations[k], stations[k + 1]])
        cands.append(bh[lo:hi])
    allc = np.concatenate(cands) if cands else np.zeros(0)
    tests = np.unique(np.concatenate([allc - delta, allc + delta])) if len(allc) else np.zeros(0)
    tc = cut_counts(v, tri, topo, h, tests, params.min_piece_length) if len(tests) else np.zeros(0, dtype=np.int64)
    planes = []
    for k, cand in zip(change, cands):
        before, after = counts[k], counts[k + 1]
        q = 0.5 * (stations[k] + stations[k + 1])
        for hc in cand:
            cb = tc[np.searchsorted(tests, hc - delta)]
            ca = tc[np.searchsorted(tests, hc + delta)]
            if cb == before and ca == after:
                q = hc + delta if after > before else hc - delta
                break
        planes.append(float(q))
    return planes


def _decompose_component(v, tri, params: SegmentParams, info: dict[str, Any], topo: Topology | None = None,
                         axis: int = 0):
    """Cells (list of triangle-index arrays into the returned (v, tri)) of one component,
    swept along its PCA axis ``axis`` (0: v1, the paper's; 1: v2, for a re-split)."""
    used = np.unique(tri.ravel())
    p = v[tri]
    av = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    c, axes, w = pca_axes(v[used], av.sum(axis=0))
    h = (v - c) @ axes[axis]
    h_lo, h_hi = float(h[used].min()), float(h[used].max())
    span = h_hi - h_lo
    step = max(params.station_step, span / params.max_stations)
    n_st = max(1, int(np.ceil(span / step)))
    stations = h_lo + (np.arange(n_st) + 0.5) * (span / n_st)
    topo = topo if topo is not None else Topology(tri, len(v))
    raw = cut_counts(v, tri, topo, h, stations, params.min_piece_length)
    counts = drop_short_runs(raw, int(round(params.min_feature / (span / n_st))) if span > 0 else 1)
    nz = np.flatnonzero(counts > 0)
    info.update(axis=[float(x) for x in axes[axis]], stations=int(n_st), station_step=float(span / n_st),
                max_pieces=int(counts.max()) if len(counts) else 0, max_raw_pieces=int(raw.max()) if len(raw) else 0)
    planes = []
    if len(nz):
        inner = counts[nz[0]:nz[-1] + 1]
        change = np.flatnonzero(inner[1:] != inner[:-1]) + nz[0]
        planes = _place_planes(v, tri, topo, h, stations, counts, change, params)
    info["critical_positions_mm"] = [float(x) for x in planes]
    if not planes:
        info.update(cells=1, reeb_merges=0, small_merges=0)
        return v, tri, [np.arange(len(tri))]
    planes = sorted(planes)
    for q in planes:
        v, tri, h = split_along(v, tri, h, q)
    planes_a = np.asarray(planes)
    hc = h[tri].mean(axis=1)
    slab = np.searchsorted(planes_a, hc)
    topo = Topology(tri, len(v))
    hp, e_ids = topo.manifold_pairs()
    fp = hp // 3
    same = slab[fp[:, 0]] == slab[fp[:, 1]]
    g = coo_matrix((np.ones(int(same.sum())), (fp[same, 0], fp[same, 1])), shape=(len(tri), len(tri)))
    n_cells, cell = connected_components(g, directed=False)
    # deterministic cell numbering: by first triangle
    _, first = np.unique(cell, return_index=True)
    remap = np.empty(n_cells, dtype=np.int64)
    remap[np.argsort(first, kind="stable")] = np.arange(n_cells)
    cell = remap[cell]
    cell_slab = np.zeros(n_cells, dtype=np.int64)
    cell_slab[cell] = slab
    # borders across planes
    bp = fp[~same]
    be = topo.edges[e_ids[~same]]
    blen = np.linalg.norm(v[be[:, 0]] - v[be[:, 1]], axis=1)
    c1, c2 = cell[bp[:, 0]], cell[bp[:, 1]]
    lo_c, hi_c = np.minimum(c1, c2), np.maximum(c1, c2)
    key = lo_c * n_cells + hi_c
    uk, inv = np.unique(key, return_inverse=True)
    lens = np.bincount(inv, weights=blen)
    border = {(int(k // n_cells), int(k % n_cells)): float(L) for k, L in zip(uk, lens)}
    info["cells"] = int(n_cells)
    cells = Cells(v, tri, cell, n_cells, params.max_flip_fraction)
    reeb = reeb_merge(cells, cell_slab, border)
    small = merge_small(cells, border, params.cell_area_threshold())
    if small:
        reeb += reeb_merge(cells, cell_slab, border)
    info.update(reeb_merges=reeb, small_merges=small)
    grp = cells.groups()
    out = []
    for gid in np.unique(grp):
        out.append(np.flatnonzero(grp[cell] == gid))
    return v, tri, out


# --------------------------------------------------------------------------------------
# entry points


def _segment_from(vv, tt, sid, comp, params: SegmentParams, topo: Topology | None = None) -> Segment:
    """A :class:`Segment` of the compact mesh (vv, tt), with its preconditions checked."""
    chk = check_segment(vv, tt, params.max_flip_fraction, topo)
    p = vv[tt]
    av = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    c, axes, w = pca_axes(vv, av.sum(axis=0))
    local = (vv - c) @ axes.T
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vv), o3d.utility.Vector3iVector(tt.astype(np.int32)))
    m.compute_triangle_normals()
    m.compute_vertex_normals()
    extra = ("ok", "reason", "boundary_length", "area")
    return Segment(id=sid, mesh=m, area=float(chk.get("area", 0.0)), boundary_length=float(chk.get("boundary_length", 0.0)),
                   centroid=c, axes=axes, eigenvalues=w, extent=np.ptp(local, axis=0),
                   boundary_loops=int(chk.get("boundary_loops", 0)), ok=bool(chk["ok"]), reason=chk["reason"],
                   checks={k: val for k, val in chk.items() if k not in extra}, component=comp)


def _prepare(mesh: o3d.geometry.TriangleMesh, up) -> tuple[np.ndarray, np.ndarray, Topology, dict[str, Any]]:
    """(v, tri, topology, repair stats) of a manifold, consistently oriented copy of ``mesh``.

    A mesh that already is (as ``ndi-studio mesh`` writes them) is only turned to face
    ``up`` per component; any other goes through :func:`repair_mesh` (duplicates merged,
    defects removed, oriented), keeping every component and every hole.
    """
    v = np.asarray(mesh.vertices, dtype=float)
    tri = np.asarray(mesh.triangles, dtype=np.int64)
    if len(tri) and tri.min() >= 0 and tri.max() < len(v):
        used = np.zeros(len(v), dtype=bool)
        used[tri.ravel()] = True
        if used.all():
            topo = Topology(tri, len(v))
            bhe = topo.boundary_he()
            deg = np.bincount(bhe.ravel(), minlength=len(v)) if len(bhe) else np.zeros(len(v), dtype=np.int64)
            if np.all(topo.counts <= 2) and np.all(topo.consistent_pairs()) and not np.any(deg > 2):
                n_comp, labels = topo.components()
                score = np.bincount(labels, weights=(np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
                                                     @ np.asarray(up, dtype=float)), minlength=n_comp)
                down = (score < 0)[labels]
                if down.any():
                    tri = tri.copy()
                    tri[down] = tri[down][:, [0, 2, 1]]
                    topo = Topology(tri, len(v))
                return v, tri, topo, {"repaired": False, "triangles_flipped": int(down.sum())}
    fixed, st = repair_mesh(mesh, MeshParams(min_component_fraction=0.0, fill_gaps=False, up=up))
    v = np.asarray(fixed.vertices, dtype=float)
    tri = np.asarray(fixed.triangles, dtype=np.int64)
    d = st.to_dict()
    d["repaired"] = True
    return v, tri, Topology(tri, len(v)), d


def decompose(mesh: o3d.geometry.TriangleMesh, params: SegmentParams = SegmentParams()
              ) -> tuple[list[Segment], SegmentReport]:
    """Split a surface mesh (mm, base frame) into segments; see the module docstring."""
    t0 = time.perf_counter()
    if mesh is None or len(mesh.triangles) == 0:
        raise NdiError("the mesh has no faces: nothing to segment", "give a triangle mesh (`ndi-studio mesh` makes one)")
    v0 = np.asarray(mesh.vertices, dtype=float)
    if not np.isfinite(v0).all():
        raise NdiError("the mesh has NaN or infinite vertex coordinates", "re-export or re-mesh it")
    v, tri, topo, repair = _prepare(mesh, params.up)
    rep = SegmentReport(min_cell_area=params.cell_area_threshold(), min_segment_area=params.footprint_area(),
                        repair=repair)
    n_comp, labels = topo.components()
    segs: list[Segment] = []
    for comp in range(n_comp):
        if n_comp == 1:
            vc, tc, tp = v, tri, topo
        else:
            vc, tc = compact(v, tri[labels == comp])
            tp = Topology(tc, len(vc))
        info: dict[str, Any] = {"component": comp, "triangles": int(len(tc)),
                                "area_mm2": float(triangle_areas(vc, tc).sum())}
        pieces, notches = notch_cuts(vc, tc, params.notch_params())
        made = []
        if len(pieces) == 1:
            vs, ts, cells = _decompose_component(vc, tc, params, info, tp)
            if len(cells) == 1 and len(cells[0]) == len(ts) and ts is tc:
                made = [_segment_from(vc, tc, 0, comp, params, tp)]
            else:
                made = [_segment_from(*compact(vs, ts[cl]), 0, comp, params) for cl in cells]
        else:
            info["notch_cuts"] = notches
            info["pieces"] = []
            for pv, pt in pieces:
                sub: dict[str, Any] = {"triangles": int(len(pt)), "area_mm2": float(triangle_areas(pv, pt).sum())}
                vs, ts, cells = _decompose_component(pv, pt, params, sub)
                made += [_segment_from(*compact(vs, ts[cl]), 0, comp, params) for cl in cells]
                info["pieces"].append(sub)
            info.update(axis=[float(x) for x in piece_frame(vc, tc)[1][0]], cells=sum(x["cells"] for x in info["pieces"]),
                        critical_positions_mm=[x for sub in info["pieces"] for x in sub["critical_positions_mm"]])
        made = _resplit_failures(made, comp, params, rep)
        made = _absorb_slivers(made, comp, params, rep)
        # order along the component's sweep axis, then across
        ax = np.asarray(info["axis"])
        made.sort(key=lambda s: (round(float(s.centroid @ ax), 6), round(float(s.centroid[1]), 6),
                                 round(float(s.centroid[0]), 6)))
        info["segments"] = len(made)
        rep.components.append(info)
        segs.extend(made)
    for i, s in enumerate(segs):
        s.id = i
    rep.segments = len(segs)
    rep.failed = sum(not s.ok for s in segs)
    rep.seconds = time.perf_counter() - t0
    for s in segs:
        if not s.ok:
            log.warning("segment %d fails the planner's preconditions: %s", s.id, s.reason)
    return segs, rep


FALLBACK_PLANNER = "raster"


def _arrays(seg: Segment) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(seg.mesh.vertices, dtype=float), np.asarray(seg.mesh.triangles, dtype=np.int64)


def _resplit_failures(made: list[Segment], comp: int, params: SegmentParams, rep: SegmentReport) -> list[Segment]:
    """Split every segment that fails the preconditions further; what still fails (and
    is not closed) is marked for the fallback planner.

    A segment in several pieces is split into them; one with a hole, a fold-over or
    several loops is re-swept along its own PCA v2 (the first sweep ran along v1). The
    re-split is kept when it leaves less failing area than before.
    """
    out: list[Segment] = []
    for seg in made:
        if seg.ok:
            out.append(seg)
            continue
        why = seg.reason
        v, t = _arrays(seg)
        if seg.checks.get("components", 1) > 1:
            n, lab = Topology(t, len(v)).components()
            how = f"split into its {n} pieces"
            parts = [_segment_from(*compact(v, t[lab == k]), 0, comp, params) for k in range(n)]
        else:
            info: dict[str, Any] = {}
            vs, ts, cells = _decompose_component(v, t, params, info, axis=1)
            how = f"re-swept along its PCA v2 into {len(cells)} cell(s)"
            parts = [_segment_from(*compact(vs, ts[cl]), 0, comp, params) for cl in cells] if len(cells) > 1 else []
        bad_before = seg.area
        bad_after = sum(p.area for p in parts if not p.ok)
        entry = {"area_mm2": round(seg.area, 3), "centroid": [round(float(x), 3) for x in seg.centroid],
                 "reason": why, "how": how, "kept": bool(parts) and bad_after < bad_before - 1e-9}
        rep.split.append(entry)
        if not entry["kept"]:
            parts = [seg]
            entry["how"] = how + ": no better, not split"
        for p in parts:
            if p is not seg:
                p.split = f"{how}, because {why}"
            if not p.ok and p.checks.get("boundary_loops", 0) > 0:
                p.fallback = {"planner": FALLBACK_PLANNER, "reason": p.reason}
        out.extend(parts)
    return out


def _merge_pair(a: Segment, b: Segment, comp: int, params: SegmentParams) -> Segment:
    """The union of two segments sharing a seam (seam vertices coincide exactly)."""
    va, ta = _arrays(a)
    vb, tb = _arrays(b)
    allv = np.vstack([va, vb])
    uv, inv = np.unique(allv, axis=0, return_inverse=True)
    inv = inv.ravel()
    tt = np.vstack([inv[ta], inv[len(va) + tb]])
    return _segment_from(*compact(uv, tt), 0, comp, params)


def _seam_lengths(sl: Segment, others: list[Segment]) -> np.ndarray:
    """Length (mm) of the boundary of ``sl`` each of ``others`` shares."""
    v, t = _arrays(sl)
    bhe = Topology(t, len(v)).boundary_he()
    out = np.zeros(len(others))
    if not len(bhe):
        return out
    for i, o in enumerate(others):
        vo = _arrays(o)[0]
        lo, hi = vo.min(axis=0) - 1e-9, vo.max(axis=0) + 1e-9
        if np.any(v.min(axis=0) > hi) or np.any(v.max(axis=0) < lo):
            continue
        d, _ = cKDTree(vo).query(v, distance_upper_bound=1e-9)
        shared = np.isfinite(d)
        on = shared[bhe[:, 0]] & shared[bhe[:, 1]]
        out[i] = float(np.linalg.norm(v[bhe[on, 0]] - v[bhe[on, 1]], axis=1).sum())
    return out


def _absorb_slivers(made: list[Segment], comp: int, params: SegmentParams, rep: SegmentReport) -> list[Segment]:
    """No segment under one probe footprint (w x b) alone: each (smallest first) is
    merged into the neighbour sharing the longest seam, if the union still passes (or
    that neighbour failed already); else into the next; else it is dropped with a note.
    A component's only segment is kept whatever its size."""
    min_area = params.footprint_area()
    segs = list(made)
    while len(segs) > 1:
        small = sorted((s.area, i) for i, s in enumerate(segs) if s.area < min_area)
        if not small:
            break
        _, i = small[0]
        sl = segs[i]
        others = [s for j, s in enumerate(segs) if j != i]
        seam = _seam_lengths(sl, others)
        note = {"area_mm2": round(sl.area, 3), "centroid": [round(float(x), 3) for x in sl.centroid],
                "seam_mm": 0.0}
        target = None
        for j in np.lexsort((np.arange(len(others)), -seam)):
            if seam[j] <= 0:
                break
            merged = _merge_pair(others[j], sl, comp, params)
            if merged.ok or not others[j].ok:
                target, note["seam_mm"] = j, round(float(seam[j]), 3)
                break
        if target is None:
            note["reason"] = (f"sliver under one probe footprint ({params.scan_width:g} x {params.breadth:g} = "
                              f"{min_area:g} mm²) with no neighbour it can join: dropped")
            rep.dropped.append(note)
            log.warning("segment of %.0f mm² at %s dropped: %s", sl.area, note["centroid"], note["reason"])
            segs = others
            continue
        nb = others[target]
        merged.split, merged.fallback = nb.split, (None if merged.ok else nb.fallback)
        if not merged.ok and merged.fallback is None and merged.checks.get("boundary_loops", 0) > 0 and \
                (nb.fallback is not None or sl.fallback is not None):
            merged.fallback = {"planner": FALLBACK_PLANNER, "reason": merged.reason}
        merged.merged_slivers = nb.merged_slivers + sl.merged_slivers + [note]
        others[target] = merged
        segs = others
    return segs


def segment_mesh(mesh: o3d.geometry.TriangleMesh, params: SegmentParams = SegmentParams()) -> list[Segment]:
    """The segments of ``mesh`` (see :func:`decompose` for the report too)."""
    return decompose(mesh, params)[0]
