"""The coverage guarantee: supplementary passes where the judge finds gaps, and an
honest list of what still cannot be covered (beyond the paper, see its README).

Units and frames: mm, mm², robot base frame; poses as in ``shared/coverage-model.md``.

Whether a triangle is covered is decided by the coverage judge itself, on the mesh
the planner sees (:class:`~ndi_studio.coverage.SurfaceModel`). Then:

1. **Red patches** — the measured triangles no pass inspects (a filled data gap is not
   chased), grouped into patches (centroids
   within ``link_mm``), and patches within ``group_mm`` into groups, so that one
   supplementary pass may take several (each pass start costs time).
2. **Candidates** — for the largest piece of a group: its area-weighted centroid,
   normal and principal directions in its tangent plane; short passes along the
   nearest pass's travel and along the nearest boundary edge (the pattern), and along
   its own long and short axis only where those are over 20° off the pattern (then
   scored × ``OFF_PATTERN_SCORE``); straight, or in the direction nearest its length
   following its spine (the mean of the piece across that direction, station by
   station — a pass that follows a rounded end or a curved edge), at lateral positions from "the footprint's side on the piece's far side"
   stepped in by up to 4 mm (so that near an edge the footprint stays on the part)
   to the same on the near side; along the axis, from where the footprint's back
   reaches the piece to where its front does, 4 mm further each way, with extra
   points near both ends. Points are at most d apart, dropped onto the surface along
   −v3 (:class:`~.poses.SurfaceQuery`, one batched call) with the planner's pose rule.
3. **Screening** — the model's water-column test at every candidate point
   (:func:`~ndi_studio.coverage.column_holds`, batched) and the red area inside the
   footprint boxes of the holding points; each candidate is cut to its best run of
   holding points, and ranked by red area per (scan length + ``pass_cost_mm``), so a
   short move sweeping the footprint's width along a thin strip beats a long pass
   down it. The best ``exact_candidates`` are judged exactly, per move
   (:class:`~.pass_atlas.PassAtlas`): moves that inspect nothing new are cut from the
   ends or made skip-ahead, and the best is kept if it inspects at least
   ``min_gain_mm2`` of red area. A piece no candidate covers is split (into its
   patches, else in two along its long axis — a crescent's centre is off it) and
   the parts are tried in turn.
4. **Repeat** — up to ``max_passes_per_patch`` per group and ``rounds`` rounds over
   what remains (``max_passes`` per segment).
5. **Uncovered** — every remaining patch of at least ``report_min_mm2`` is listed with
   its area, centroid, bounding box, distance to the edge and the reason, from what
   the candidates met there: ``edge`` (no footprint over it keeps 95 % on the part: a
   patch narrower than the probe, a corner sharper than the footprint, a rounded end
   or a notch), ``curvature`` (the surface leaves the ±4 mm band, or its normal turns
   more than 5°, under a flat footprint), ``angle`` (its normals are more than 20°
   from every holding probe axis), ``small`` (below the fill threshold), ``no_gain``
   (the holding footprints reach only its margin), ``low_yield`` (a pass would
   inspect it but re-scan far more than it adds, below ``min_yield``) or ``budget``
   (the pass limit was reached); ``not_measured`` for a patch mostly on a data gap the
   scan never measured (it may be a hole: the fill does not chase it). Smaller specks
   are summed.

Supplementary passes are ordinary passes; :func:`order_supplementary` runs them after
the segment's passes, nearest end first, and :func:`join_passes` links consecutive
ones by skip-ahead points where the straight way between them stays on the part.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..coverage import SurfaceModel
from ..surface.ordering import reverse_pass
from ..surface.poses import SurfaceQuery, travel_directions
from ..errors import NdiError
from ..geometry import frames_from_x_z, matrix_to_quat, normalize, quat_to_matrix
from ..types import Pass
from .fill_candidates import ALONG_PATTERN, OFF_PATTERN_SCORE, candidates, screen_candidates
from .pass_atlas import PassAtlas
from .patches import FillContext, Patch, make_patch, red_patches


@dataclass(frozen=True)
class FillParams:
    """link_mm: red triangles this close form one patch; group_mm: patches this close
    are given candidates together (one pass may take several); min_patch_mm2: smaller
    patches are not filled; report_min_mm2: smaller remaining patches are summed,
    not listed; offsets: lateral positions per candidate family; spacing_mm: point
    spacing (None: the breadth); max_passes_per_patch, max_passes (per segment),
    rounds; min_gain_mm2: red area a supplementary pass must inspect;
    exact_candidates: screened candidates judged exactly per attempt; pass_cost_mm:
    candidates are ranked by red area per (scan length + this), so a short move that
    sweeps the footprint's width along a thin strip beats a long pass down it;
    min_yield: a supplementary pass must inspect at least this many mm² of red area
    per mm of (scan length + pass_cost_mm), or it costs more than it brings (the
    patch is then listed as ``low_yield``); edge_weight: in that test, red area in the
    edge band (within w/2 of the boundary, where the flaws a missed edge hides sit)
    counts 1 + edge_weight times, so a pass closing an edge sliver is taken at a
    lower yield than one in the middle of the part (default 2: on the generated
    corpus, seeds 0–39, it lifts the parts below 97 % coverage at the cost of more
    area scanned twice; see docs/bench/corpus.md);
    join_max_mm:
    consecutive supplementary passes whose gap is at most this, over the part, are
    joined into one pass by skip-ahead points (one water-on/settle instead of two);
    max_attempts: candidate searches per segment at most (None: no limit; the refill
    around obstacles, where most candidates fail the cell, sets one)."""

    link_mm: float = 2.0
    group_mm: float = 20.0
    min_patch_mm2: float = 4.0
    report_min_mm2: float = 1.0
    offsets: int = 5
    spacing_mm: float | None = None
    max_passes_per_patch: int = 12
    max_passes: int = 60
    rounds: int = 3
    min_gain_mm2: float = 2.0
    exact_candidates: int = 2
    pass_cost_mm: float = 20.0
    min_yield: float = 1.5
    edge_weight: float = 2.0
    join_max_mm: float = 200.0
    max_attempts: int | None = None

    def to_dict(self) -> dict:
        return asdict(self)

    def check(self) -> None:
        for name in ("link_mm", "group_mm"):
            if not getattr(self, name) > 0:
                raise NdiError(f"fill parameter {name} must be positive, got {getattr(self, name)}", "use the default")
        for name in ("min_patch_mm2", "report_min_mm2", "min_gain_mm2", "pass_cost_mm", "min_yield", "join_max_mm",
                     "edge_weight"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise NdiError(f"fill parameter {name} must be zero or positive, got {v}", "use the default")
        if self.spacing_mm is not None and not self.spacing_mm > 0:
            raise NdiError(f"fill spacing must be positive, got {self.spacing_mm}", "use None (the breadth)")
        for name in ("offsets", "max_passes_per_patch", "max_passes", "rounds", "exact_candidates"):
            if int(getattr(self, name)) < 1:
                raise NdiError(f"fill parameter {name} must be at least 1, got {getattr(self, name)}", "use the default")


@dataclass
class FillReport:
    supplementary_passes: int = 0
    attempts: int = 0
    red_area_before_mm2: float = 0.0
    red_area_after_mm2: float = 0.0
    patches_before: int = 0
    uncovered: list = field(default_factory=list)
    unlisted_area_mm2: float = 0.0
    passes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"supplementary_passes": self.supplementary_passes, "attempts": self.attempts,
                "red_area_before_mm2": round(self.red_area_before_mm2, 3),
                "red_area_after_mm2": round(self.red_area_after_mm2, 3),
                "patches_before": self.patches_before, "uncovered_patches": len(self.uncovered),
                "unlisted_area_mm2": round(self.unlisted_area_mm2, 3), "passes": list(self.passes)}


# ----------------------------------------------------------------------------- patches


# ----------------------------------------------------------------------------- candidates


# ----------------------------------------------------------------------------- the fill
def _reason(ctx: FillContext, patch: Patch, info: dict | None, params: FillParams, budget_hit: bool,
            low_yield: bool = False) -> tuple[str, str]:
    w = ctx.probe.scan_width
    dist = float(ctx.edge_distance(ctx.model.centroids[patch.tris]).min())
    if patch.area < params.min_patch_mm2:
        return "small", f"below the fill threshold of {params.min_patch_mm2:g} mm²"
    if info:
        if info["reach"] and not info["reach_hold"]:
            if info["fraction_ok_axis_bad"]:
                return "curvature", ("the surface normal under the probe turns more than "
                                     f"{ctx.constants.hold_angle_deg:g}° from the probe axis at every footprint "
                                     "position over it")
            if dist <= 0.5 * w + 1.0:
                return "edge", (f"it lies {dist:.1f} mm from the edge and every footprint position over it has less "
                                f"than {100 * ctx.constants.hold_fraction:.0f} % of its area on the part (best "
                                f"{100 * info['max_fraction']:.0f} %): the part is narrower than the probe there, "
                                "or its outline turns (a corner sharper than the footprint, a rounded end, a notch)")
            return "curvature", (f"the surface under the flat footprint leaves the ±{ctx.constants.column_tol_mm:g} mm "
                                 f"water-column band (best {100 * info['max_fraction']:.0f} % of the footprint within it)")
        if info["reach_hold"] and not info["reach_hold_angle"]:
            return "angle", (f"its normals are more than {ctx.constants.inspect_angle_deg:g}° from the probe axis "
                             "wherever the water column holds (strong curvature)")
    if budget_hit:
        return "budget", "the supplementary pass limit was reached"
    if low_yield:
        return "low_yield", (f"a supplementary pass would inspect it, but less than {params.min_yield:g} mm² of red "
                             "area per mm of scan (edge-band area weighted "
                             f"{1 + params.edge_weight:g}×): it would re-scan far more than it adds")
    return "no_gain", (f"no supplementary pass inspects {params.min_gain_mm2:g} mm² of it: the footprints that hold "
                       "their water column there reach only its margin (tried short passes along the nearest pass, "
                       "the nearest edge and its own axes)")


def _key(p: Patch) -> tuple[int, int]:
    return int(p.tris.min()), int(len(p.tris))


def _split(ctx: FillContext, p: Patch, prm: FillParams) -> list[Patch]:
    """Parts of a patch: its link-distance components if there are several, else its
    two halves along its long axis (if longer than the breadth); largest first."""
    m = ctx.model
    mask = np.zeros(m.n_triangles, dtype=bool)
    mask[p.tris] = True
    parts = red_patches(ctx, mask, prm.link_mm)
    if len(parts) <= 1:
        su = (m.centroids[p.tris] - p.centroid) @ p.e1
        if float(np.ptp(su)) <= ctx.probe.breadth:
            return []
        cut = float(np.median(su))
        parts = [make_patch(ctx, p.tris[su <= cut]), make_patch(ctx, p.tris[su > cut])]
        parts = [q for q in parts if len(q.tris)]
        parts.sort(key=lambda q: (-q.area, int(q.tris[0])))
    return [q for q in parts if q.area >= prm.min_patch_mm2]


def _thin(points: np.ndarray, d: float) -> np.ndarray:
    """(M,) bool: keep the first and last point and, in between, a point whenever it is
    at least 0.9 d from the last one kept (fewer, longer moves; the judge sweeps every
    millimetre anyway)."""
    keep = np.zeros(len(points), dtype=bool)
    if len(points) == 0:
        return keep
    keep[0] = keep[-1] = True
    last = points[0]
    for i in range(1, len(points) - 1):
        if np.linalg.norm(points[i] - last) >= 0.9 * d and np.linalg.norm(points[-1] - points[i]) >= 0.3 * d:
            keep[i] = True
            last = points[i]
    return keep


def _skip_covered(p: Pass, atlas, inspected: np.ndarray) -> tuple[Pass, np.ndarray, float] | None:
    """The pass cut to its first … last move that inspects something not yet
    inspected (judge-exact, per move of its :class:`~.pass_atlas.PassAtlas`), with
    points between two such useless moves made skip-ahead; returns the pass, the
    judge's inspected mask and its scan length, or None if no move is useful."""
    useful = np.array([bool((~inspected[t]).any()) for t in atlas.move_tris], dtype=bool)
    if not useful.any():
        return None
    j0, j1 = int(np.flatnonzero(useful)[0]), int(np.flatnonzero(useful)[-1])
    use = useful[j0:j1 + 1]
    n = j1 - j0 + 2
    scan = np.ones(n, dtype=bool)
    # point i (local) touches moves i-1 and i; skip it if both are useless
    both = np.zeros(n, dtype=bool)
    both[1:-1] = ~use[:-1] & ~use[1:]
    scan[both] = False
    full = np.zeros(len(p), dtype=bool)
    full[j0:j1 + 2] = scan
    return p.like(p.points[j0:j1 + 2], p.quats[j0:j1 + 2], scan), atlas.inspected(full), atlas.scan_length(full)


def fill_segment(ctx: FillContext, inspected: np.ndarray, params: FillParams | None = None,
                 region: np.ndarray | None = None) -> tuple[list[Pass], list[np.ndarray], np.ndarray, FillReport]:
    """Supplementary passes for the red area of ``inspected`` ((T,) bool over the
    judge surface's triangles, from every pass) within ``region`` ((T,) bool: the
    segment's own triangles; None: all). Returns the passes (unordered), the judge's
    inspected mask of each, the new inspected mask and the report with the
    uncovered list (patches within the region)."""
    prm = params or FillParams()
    prm.check()
    m = ctx.model
    d = float(prm.spacing_mm if prm.spacing_mm is not None else ctx.probe.breadth)
    d = min(d, ctx.probe.breadth)
    insp = np.asarray(inspected, dtype=bool).copy()
    own = np.ones(m.n_triangles, dtype=bool) if region is None else np.asarray(region, dtype=bool)
    rep = FillReport()
    rep.red_area_before_mm2 = float(m.areas[~insp & own].sum())
    added: list[Pass] = []
    masks: list[np.ndarray] = []
    budget_hit = False
    low_yield = np.zeros(m.n_triangles, dtype=bool)   # red where a pass gained, but too little per mm
    for rnd in range(prm.rounds):
        # a gap the scan never measured is not chased: it may be a hole (listed below)
        red = ~insp & (m.areas > 0) & own & m.support
        if rnd == 0:
            rep.patches_before = len(red_patches(ctx, red, prm.link_mm))
        red_ids = np.flatnonzero(red)
        if len(red_ids) == 0:
            break
        red_model = SurfaceModel(m.vertices, m.triangles[red_ids])    # triangle order kept
        sub_area = m.areas[red_ids]
        # the yield test's weights: edge-band red area counts 1 + edge_weight times
        band = ctx.edge_distance(m.centroids[red_ids]) <= 0.5 * ctx.probe.scan_width
        yield_area = sub_area * np.where(band, 1.0 + prm.edge_weight, 1.0)
        progress = False
        # candidates are made for groups of nearby patches, so that one pass can take
        # several (each pass start costs time); covered stretches become skip-ahead
        for group in red_patches(ctx, red, prm.group_mm):
            if group.area < prm.min_patch_mm2:
                continue
            gained, budget_hit = _fill_group(ctx, group, (red_ids, red_model, sub_area, yield_area), insp, d, prm,
                                             low_yield, added, masks, rep)
            progress = progress or gained
            if budget_hit:
                break
        if not progress or budget_hit:
            break
    _report_left(ctx, insp, own, prm, rep, d, budget_hit, low_yield)
    rep.supplementary_passes = len(added)
    return added, masks, insp, rep


def _fill_group(ctx: FillContext, group: Patch, red_set: tuple, insp: np.ndarray, d: float, prm: FillParams,
                low_yield: np.ndarray, added: list[Pass], masks: list[np.ndarray],
                rep: FillReport) -> tuple[bool, bool]:
    """Supplementary passes for one group of nearby red patches: the largest piece of
    what is left of it first, a piece with no candidate tried in its parts, up to
    ``prm.max_passes_per_patch`` passes. ``red_set``: this round's red triangles (ids,
    their model, areas mm², yield weights); ``d``: pass spacing, mm. ``insp``,
    ``low_yield``, ``added``, ``masks`` and ``rep`` are updated in place. Returns
    (whether a pass was taken, whether a budget — passes or attempts — ran out)."""
    red_ids, red_model, sub_area, yield_area = red_set
    m = ctx.model
    failed: set[tuple[int, int]] = set()
    queue: list[Patch] = []
    taken = 0
    while taken < prm.max_passes_per_patch:
        if len(added) >= prm.max_passes:
            return taken > 0, True
        if not queue:
            left = np.zeros(m.n_triangles, dtype=bool)
            left[group.tris[~insp[group.tris]]] = True
            queue = [pc for pc in red_patches(ctx, left, prm.group_mm)
                     if pc.area >= prm.min_patch_mm2 and _key(pc) not in failed]
            if not queue:
                break
        sub = queue.pop(0)        # the largest piece of what is left of the group
        red_now = sub.tris[~insp[sub.tris]]
        if float(m.areas[red_now].sum()) < prm.min_patch_mm2:
            continue
        if len(red_now) != len(sub.tris):
            sub = make_patch(ctx, red_now)
        rep.attempts += 1
        if prm.max_attempts is not None and rep.attempts > prm.max_attempts:
            return taken > 0, True
        best = _best_candidate(ctx, sub, red_now, red_ids, red_model, sub_area, yield_area, insp, d, prm,
                               low_yield)
        if best is None:
            # no candidate around this piece: try its parts (a crescent or an
            # L-shaped piece has its centre off the red area)
            failed.add(_key(sub))
            queue = [pc for pc in _split(ctx, sub, prm) if _key(pc) not in failed] + queue
            continue
        queue = []
        _take(best, added, masks, insp, rep)
        taken += 1
    return taken > 0, False


def _take(best: tuple, added: list[Pass], masks: list[np.ndarray], insp: np.ndarray, rep: FillReport) -> None:
    """Add the chosen pass (see :func:`_best_candidate`): its mask joins ``insp`` in place."""
    added.append(best[1])
    masks.append(best[2])
    insp |= best[2]
    rep.passes.append({"kind": best[3], "red_area_mm2": round(best[4], 3), "scan_mm": round(best[5], 3),
                       "points": int(len(best[1]))})


def _best_candidate(ctx: FillContext, sub: Patch, red_now: np.ndarray, red_ids: np.ndarray, red_model: SurfaceModel,
                    sub_area: np.ndarray, yield_area: np.ndarray, insp: np.ndarray, d: float, prm: FillParams,
                    low_yield: np.ndarray):
    """The best supplementary pass for the red piece ``sub`` — (score, pass, its inspected
    mask, family, red area gained mm², scan length mm) — or None. Candidates are
    screened, the best few judged exactly, the winner cut to its useful moves; one that
    gains area but too little per mm marks ``low_yield``."""
    m = ctx.model
    cands = candidates(ctx, sub, d, prm.offsets)
    tree = cKDTree(m.centroids[red_now])
    screens, _ = screen_candidates(ctx, cands, tree, red_now, prm.pass_cost_mm)
    ranked = sorted((i for i, sc in enumerate(screens) if sc.run is not None and sc.gain > 0),
                    key=lambda i: (-screens[i].score, i))[:prm.exact_candidates]
    # exact: each of the best screened candidates judged whole (one call),
    # then the best cut to its useful moves (one call per move); only the
    # round's red triangles are looked up (the rest is inspected anyway)
    best = None
    insp_sub = insp[red_ids]
    for i in ranked:
        a, z = screens[i].run
        cd = cands[i]
        keep = _thin(cd.points[a:z + 1], d)
        p = Pass(cd.points[a:z + 1][keep], cd.quats[a:z + 1][keep], np.ones(int(keep.sum()), dtype=bool), "supplementary")
        if ctx.runnable is not None:          # only passes the robot runs safely
            p = ctx.runnable(p)
            if p is None:
                continue
        atlas = PassAtlas(m, p, ctx.probe, ctx.constants, lazy_below=np.inf, inspect=red_model)
        got = atlas.inspected(p.scan)
        g = float(sub_area[got & ~insp_sub].sum())
        score = g / (atlas.scan_length(p.scan) + prm.pass_cost_mm)
        if not cd.family.startswith(ALONG_PATTERN):
            score *= OFF_PATTERN_SCORE
        if g >= prm.min_gain_mm2 and (best is None or score > best[0] + 1e-12):
            best = (score, p, atlas, cd.family)
    if best is not None:
        fam = best[3]
        res = _skip_covered(best[1], best[2], insp_sub)
        best = None
        if res is not None and ctx.runnable is not None:
            cut = ctx.runnable(res[0])        # the cut pass has its own approach and retract
            if cut is None:
                res = None
            elif cut is not res[0]:
                at = PassAtlas(m, cut, ctx.probe, ctx.constants, lazy_below=np.inf, inspect=red_model)
                res = (cut, at.inspected(cut.scan), at.scan_length(cut.scan))
        if res is not None:
            p, got, length = res
            new = got & ~insp_sub
            g = float(sub_area[new].sum())
            score = g / (length + prm.pass_cost_mm)
            weighted = float(yield_area[new].sum()) / (length + prm.pass_cost_mm)
            if g >= prm.min_gain_mm2 and weighted >= prm.min_yield:
                full = PassAtlas(m, p, ctx.probe, ctx.constants, lazy_below=np.inf).inspected(p.scan)
                best = (score, p, full, fam, g, length)
            elif g >= prm.min_gain_mm2:
                low_yield[red_ids[new]] = True
    return best


def _report_left(ctx: FillContext, insp: np.ndarray, own: np.ndarray, prm: FillParams, rep: FillReport, d: float,
                 budget_hit: bool, low_yield: np.ndarray) -> None:
    """What the fill leaves red: the area and the uncovered list with each patch's reason."""
    m = ctx.model
    red = ~insp & (m.areas > 0) & own
    rep.red_area_after_mm2 = float(m.areas[red].sum())
    for patch in red_patches(ctx, red, prm.link_mm):
        if patch.area < prm.report_min_mm2:
            rep.unlisted_area_mm2 += patch.area
            continue
        info = None
        if patch.area >= prm.min_patch_mm2:
            cands = candidates(ctx, patch, d, prm.offsets)
            _, info = screen_candidates(ctx, cands, cKDTree(m.centroids[patch.tris]), patch.tris)
        unmeasured = float(m.areas[patch.tris][~m.support[patch.tris]].sum())
        if unmeasured >= 0.5 * patch.area:
            code, why = "not_measured", ("the scan has no points here (a data gap the mesh filled, or a hole in the "
                                         "part): no pass is planned to stand on it; re-scan it from another side, or "
                                         "confirm that it is a hole")
        else:
            code, why = _reason(ctx, patch, info, prm, budget_hit, bool(low_yield[patch.tris].any()))
        lo = m.vertices[m.triangles[patch.tris]].reshape(-1, 3).min(axis=0)
        hi = m.vertices[m.triangles[patch.tris]].reshape(-1, 3).max(axis=0)
        rep.uncovered.append({
            "area_mm2": round(patch.area, 3),
            "centroid": [round(float(x), 3) for x in patch.centroid],
            "bbox": [[round(float(x), 3) for x in lo], [round(float(x), 3) for x in hi]],
            "distance_to_edge_mm": round(float(ctx.edge_distance(m.centroids[patch.tris]).min()), 3),
            "reason": code,
            "detail": why,
        })


def order_supplementary(last_point: np.ndarray | None, passes: list[Pass]) -> list[Pass]:
    """Run order for supplementary passes: from ``last_point``, always the nearest
    pass end next (the pass is reversed if its end is nearer than its start)."""
    left = list(range(len(passes)))
    out: list[Pass] = []
    cur = None if last_point is None else np.asarray(last_point, dtype=float)
    while left:
        best = None
        for i in left:
            p = passes[i]
            for rev, end in ((False, p.points[0]), (True, p.points[-1])):
                dd = 0.0 if cur is None else float(np.linalg.norm(end - cur))
                key = (round(dd, 9), i, rev)
                if best is None or key < best:
                    best = key
        _, i, rev = best
        p = reverse_pass(passes[i]) if rev else passes[i].copy()
        out.append(p)
        cur = p.points[-1]
        left.remove(i)
    return out


def heading_span_deg(p: Pass, up: np.ndarray) -> float:
    """How far the pose x of a pass turns about ``up`` (unit, e.g. the segment's v3)
    along the pass, unwrapped: max − min of the heading, degrees. The robot's last
    axis turns with it, so a pass that winds round (supplementary pieces joined round a
    hole) can run it out of its ±400°."""
    if len(p) < 2:
        return 0.0
    up = normalize(np.asarray(up, dtype=float))
    x = quat_to_matrix(p.quats)[:, :, 0]
    x = x - (x @ up)[:, None] * up[None, :]
    ref = x[0] if np.linalg.norm(x[0]) > 1e-9 else np.cross(up, [1.0, 0.0, 0.0])
    e1 = normalize(ref)
    e2 = np.cross(up, e1)
    h = np.unwrap(np.arctan2(x @ e2, x @ e1))
    return float(np.degrees(h.max() - h.min()))


def join_passes(passes: list[Pass], query: SurfaceQuery, spacing: float, join_max_mm: float,
                max_turn_deg: float = 270.0) -> list[Pass]:
    """Join consecutive passes (in run order) whose gap is at most ``join_max_mm`` by
    skip-ahead points (``scan`` false) along the straight line between them, dropped
    onto the surface every ``spacing`` mm; a gap whose line leaves the part is not
    joined, nor one that would make the joined pass's heading turn through more than
    ``max_turn_deg`` (:func:`heading_span_deg`: the robot's axis 6 follows it). The
    inspecting moves, and so the judge's coverage, do not change."""
    out: list[Pass] = []
    for p in passes:
        if not out:
            out.append(p.copy())
            continue
        a = out[-1]
        gap = float(np.linalg.norm(p.points[0] - a.points[-1]))
        if gap > join_max_mm:
            out.append(p.copy())
            continue
        k = max(1, int(math.ceil(gap / spacing)) - 1) if gap > spacing else 1
        t = (np.arange(1, k + 1) / (k + 1))[:, None]
        line = a.points[-1] + t * (p.points[0] - a.points[-1])
        hp, nrm, hit = query.project(line)
        if not hit.all():
            out.append(p.copy())
            continue
        pts = np.concatenate([a.points[-1:], hp, p.points[:1]])
        x = travel_directions(pts)[1:-1]
        q = matrix_to_quat(frames_from_x_z(x, nrm))
        joined = a.like(np.concatenate([a.points, hp, p.points]), np.concatenate([a.quats, q, p.quats]),
                      np.concatenate([a.scan, np.zeros(len(hp), dtype=bool), p.scan]))
        if heading_span_deg(joined, query.v3) > max_turn_deg:
            out.append(p.copy())
            continue
        out[-1] = joined
    return out
