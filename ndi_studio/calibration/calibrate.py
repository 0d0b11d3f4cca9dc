"""Hand-eye calibration from a capture folder, refined, checked and explained.

The steps (each figure is in :class:`Calibration` and in ``hand_eye.json``):

1. **Detect** the ChArUco corners in every view; a view is left out with its reason
   when it has too few corners, when a homography fitted to its corners misses them
   by more than ``max_homography_px`` (a bad detection) or when its PnP board pose
   does not fit its own corners (``max_reprojection_px``).
2. **Closed form**: OpenCV's five AX = XB solvers (Tsai, Park, Horaud, Andreff,
   Daniilidis) on the views' PnP board poses; each is a starting point.
3. **Refine** (:mod:`.refine`): both unknowns fitted to every detected corner from each
   start; the lowest error wins.
4. **Outliers**, judged against the fit's own noise: σ is the robust RMS per corner of
   the reprojection (from the median squared residual, so a few bad views do not
   inflate it). The view whose corners miss most, in units of σ, is the candidate;
   the chain is fitted again without it. It is left out only when its corners, as the
   chain fitted without it predicts them, miss by over ``outlier_sigma`` (4) times that
   fit's σ, *and* the fit without it is significantly better: an F-test on the other
   views' squared residuals at ``outlier_p`` (1 %) over the 12 parameters (or the
   view misses by over 2.5 times the threshold, 10 σ: unmistakable, whatever its pull
   on the fit). A wrong robot pose or a board moved on the flange shows there, in pixels
   (the chain difference in mm / ° of every view is in the table). Then the next
   candidate; leaving views out stops at the first that is consistent with the fit —
   never because a view sits above the median of the rest. A view over
   ``weaker_sigma`` (2) σ that is kept is named "weaker" in the table.
5. **Verdict** (:mod:`.verdict`): good, marginal or poor, with the reasons and what to
   do, judged on what the result is worth at the part (the camera pose's 1 σ carried to
   the working distance: the median camera-to-board-centre distance of the used views)
   beside the fit's residuals, each against the measure its limit comes from; the other setup (eye-in-hand for eye-to-hand) and a free board scale are tried
   when the verdict is not good, to name the likely mistake.

Transforms are 4×4, mm: ``transform`` is T_base_camera (eye-to-hand) or
T_flange_camera (eye-in-hand); ``board`` is T_flange_board or T_base_board.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import NdiError
from .camera import Camera
from .charuco import BoardSpec, detect, homography_error, read_image
from .hand_eye import METHODS, HandEyeParams, board_pose, invert, load_captures, pose_of_view, solve_hand_eye
from .refine import (Observation, Refined, board_scale, camera_board, chain_differences, mean_transform, refine,
                     reprojections)
from .verdict import (QualityThresholds, Uncertainty, Verdict, judge_calibration, reference_cost_px,
                      rotation_diversity_deg, uncertainty)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CalibrationParams:
    """What the calibration keeps and drops (pixels, mm, degrees)."""

    mode: str = "eye_to_hand"
    methods: tuple[str, ...] = tuple(METHODS)
    min_corners: int = 8
    max_homography_px: float = 2.0
    max_reprojection_px: float = 2.0
    outlier_sigma: float = 4.0
    outlier_p: float = 0.01
    weaker_sigma: float = 2.0
    min_views_kept: int = 4
    thresholds: QualityThresholds = field(default_factory=QualityThresholds)


@dataclass
class ViewRecord:
    """One view's figures: corners found, homography and PnP fits (px), and under the
    calibration: its reprojection RMS (px) and the chain difference (mm, deg)."""

    name: str
    corners: int
    homography_px: float | None = None
    pnp_px: float | None = None
    reprojection_px: float | None = None
    chain_mm: float | None = None
    chain_deg: float | None = None
    used: bool = False
    reason: str | None = None
    #: its corners' miss in units of the fit's noise σ (the fit without it, if dropped)
    sigma_ratio: float | None = None
    weaker: bool = False
    #: camera to the board's centre as the calibrated chain places it (mm)
    distance_mm: float | None = None

    def to_dict(self) -> dict[str, Any]:
        r = (lambda x, n: None if x is None else round(float(x), n))
        return {"image": self.name, "corners": self.corners, "homography_px": r(self.homography_px, 3),
                "pnp_px": r(self.pnp_px, 3), "reprojection_px": r(self.reprojection_px, 3),
                "chain_mm": r(self.chain_mm, 3), "chain_deg": r(self.chain_deg, 4), "used": self.used,
                "reason": self.reason, "sigma_ratio": r(self.sigma_ratio, 2), "weaker": self.weaker,
                "distance_mm": r(self.distance_mm, 1)}


@dataclass
class Calibration:
    """The refined calibration, its figures and its verdict (module docstring)."""

    transform: np.ndarray
    board: np.ndarray
    mode: str
    method: str
    refined: Refined
    views: list[ViewRecord]
    solvers: list[dict[str, Any]]
    verdict: Verdict
    diversity_deg: float
    camera: Camera
    spec: BoardSpec
    uncertainty: Uncertainty
    thresholds: QualityThresholds = field(default_factory=QualityThresholds)

    @property
    def views_used(self) -> int:
        return sum(v.used for v in self.views)

    @property
    def views_dropped(self) -> list[str]:
        return [f"{v.name}: {v.reason}" for v in self.views if not v.used]

    @property
    def reprojection_px(self) -> float:
        return self.refined.rms_px

    @property
    def residual_mm(self) -> float:
        return float(np.sqrt(np.mean([v.chain_mm ** 2 for v in self.views if v.used])))

    @property
    def residual_deg(self) -> float:
        return float(np.sqrt(np.mean([v.chain_deg ** 2 for v in self.views if v.used])))

    def summary(self, width: int = 24) -> str:
        """What the technician reads (the command prints it, the window shows it): the
        verdict, the figures, each view (``width``: characters of its name) and what to do."""
        d = self.to_dict()
        u = self.uncertainty
        lines = [f"hand-eye calibration ({self.mode}): {self.verdict.quality.upper()}",
                 f"  at the part: ± {u.part_mm:.2f} mm (1 σ at {u.distance_mm:.0f} mm, the views' median distance); "
                 f"camera ± {u.camera_mm:.2f} mm, ± {u.camera_deg:.3f}°",
                 f"  reprojection {d['reprojection_px']:.3f} px RMS, cost √(½Σr²/n) {d['reference_cost_px']:.3f} px, "
                 f"over {self.views_used} views (closed form {d['initial_reprojection_px']:.3f} px); chain "
                 f"{d['chain_mm_mean']:.2f} mm / {d['chain_deg_mean']:.3f}° mean; rotation diversity "
                 f"{d['rotation_diversity_deg']:.0f}°"]
        lines += [f"  why: {r}" for r in self.verdict.reasons]
        if self.refined.correlations:
            lines.append("  correlated: " + ", ".join(f"{a}–{b} {c:+.2f}" for a, b, c in self.refined.correlations))
        lines.append(f"  {'view':<{width}} corners  PnP px  calib px  chain mm  chain °  × σ")
        for v in self.views:
            f = (lambda x, spec: "-" if x is None else format(x, spec))
            lines.append(f"  {v.name[:width]:<{width}} {v.corners:>7}  {f(v.pnp_px, '6.3f'):>6}  "
                         f"{f(v.reprojection_px, '8.3f'):>8}  {f(v.chain_mm, '8.3f'):>8}  {f(v.chain_deg, '7.3f'):>7}"
                         f"  {f(v.sigma_ratio, '4.1f'):>4}"
                         + ("  weaker" if v.used and v.weaker else "") + ("" if v.used else f"  DROPPED: {v.reason}"))
        lines += [f"  to do: {a}" for a in self.verdict.advice]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        r, u = self.refined, self.uncertainty
        used = [v for v in self.views if v.used]
        worst = max(used, key=lambda v: v.chain_mm) if used else None
        f = (lambda x, n: None if not np.isfinite(x) else round(float(x), n))
        return {
            "quality": self.verdict.quality, "reasons": self.verdict.reasons, "advice": self.verdict.advice,
            "mode": self.mode, "method": f"{self.method} + refinement", "views_used": self.views_used,
            "views_dropped": self.views_dropped, "reprojection_px": round(r.rms_px, 4),
            "initial_reprojection_px": round(r.initial_rms_px, 4),
            "cost_per_observation": {"initial": round(r.cost_per_observation[0], 6),
                                     "final": round(r.cost_per_observation[1], 6)},
            "converged": r.converged, "residual_mm": round(self.residual_mm, 4),
            "residual_deg": round(self.residual_deg, 4), "std_mm": round(r.std_mm, 4), "std_deg": round(r.std_deg, 5),
            "correlations": [list(c) for c in r.correlations], "rotation_diversity_deg": round(self.diversity_deg, 2),
            "reference_cost_px": round(reference_cost_px(r), 4),
            "chain_mm_mean": round(float(np.mean([v.chain_mm for v in used])), 4) if used else None,
            "chain_deg_mean": round(float(np.mean([v.chain_deg for v in used])), 4) if used else None,
            "chain_mm_max": {"view": worst.name, "mm": round(worst.chain_mm, 3)} if worst else None,
            "part_mm": f(u.part_mm, 4), "working_distance_mm": round(u.distance_mm, 1),
            "part_mm_independent": f(u.part_mm_independent, 4), "part_mm_views": f(u.part_mm_views, 4),
            "camera_mm": f(u.camera_mm, 4), "camera_deg": f(u.camera_deg, 5),
            "weaker_views": [v.name for v in used if v.weaker],
            "thresholds": {k: list(v) for k, v in asdict(self.thresholds).items()},
            "solvers": self.solvers,
        }


def calibrate(folder: str | Path, params: CalibrationParams | None = None) -> Calibration:
    """Calibrate from a capture folder (module docstring)."""
    folder = Path(folder)
    doc, cam, spec = load_captures(folder)
    params = params or CalibrationParams(mode=doc.get("mode", "eye_to_hand"))
    views, obs, pnp = _detect_views(folder, doc, cam, spec, params)
    if len(obs) < 3:
        raise NdiError(f"only {len(obs)} of {len(views)} views are usable: "
                       + "; ".join(f"{v.name}: {v.reason}" for v in views if v.reason),
                       "capture the whole board, sharp and well lit, from at least 8 robot poses")
    return solve(views, obs, pnp, cam, spec, params)


def solve(views: list[ViewRecord], obs: list[Observation], pnp: list[np.ndarray], cam: Camera, spec: BoardSpec,
          params: CalibrationParams) -> Calibration:
    """Closed forms, refinement, outlier rounds and the verdict on detected views
    (``obs`` and their PnP poses ``pnp``, in the order of the used ``views``)."""
    used = [v for v in views if v.reason is None]
    keep = list(range(len(obs)))
    while True:
        sub = [obs[k] for k in keep]
        fit, method, solvers = _best_fit(params.mode, sub, [pnp[k] for k in keep], cam, params.methods)
        mm, deg = chain_differences(params.mode, fit.X, fit.Y, [o.T_base_flange for o in sub], [pnp[k] for k in keep])
        if len(keep) <= params.min_views_kept:
            break
        worst = _outlier(params.mode, fit, sub, cam, params)
        if worst is None:
            break
        j, ratio, why = worst
        v = used[keep[j]]
        v.reason = (f"outlier: its corners miss by {ratio:.1f} σ of the fit without it ({why}); its board pose lies "
                    f"{mm[j]:.2f} mm / {deg[j]:.3f}° from the calibrated chain: a wrong robot pose, a board moved "
                    "on the flange, or a bad image")
        v.chain_mm, v.chain_deg, v.sigma_ratio = float(mm[j]), float(deg[j]), float(ratio)
        log.warning("hand-eye: dropped view %s", f"{v.name}: {v.reason}")
        keep.pop(j)
    sigma = noise_rms(reprojections(params.mode, fit.X, fit.Y, sub, cam))
    for j, k in enumerate(keep):
        v = used[k]
        v.used, v.chain_mm, v.chain_deg, v.reprojection_px = True, float(mm[j]), float(deg[j]), fit.view_rms_px[j]
        v.sigma_ratio = fit.view_rms_px[j] / sigma
        v.weaker = v.sigma_ratio > params.weaker_sigma
    for k in set(range(len(obs))) - set(keep):  # the dropped: their figures under the final calibration
        res = reprojections(params.mode, fit.X, fit.Y, [obs[k]], cam)[0]
        used[k].reprojection_px = float(np.sqrt(np.mean(np.sum(res ** 2, axis=1))))
    sub = [obs[k] for k in keep]
    for k in range(len(obs)):
        used[k].distance_mm = board_distance(params.mode, fit.X, fit.Y, obs[k])
    diversity = rotation_diversity_deg([o.T_base_flange for o in sub])
    unc = uncertainty(fit, float(np.median([used[k].distance_mm for k in keep])))
    verdict = judge_calibration(fit, views, diversity, params.thresholds, params.mode, unc)
    if verdict.quality != "good":
        _explain(verdict, fit, sub, [pnp[k] for k in keep], cam, params)
    return Calibration(fit.X, fit.Y, params.mode, method, fit, views, solvers, verdict, diversity, cam, spec, unc,
                       params.thresholds)


def board_distance(mode: str, X: np.ndarray, Y: np.ndarray, o: Observation) -> float:
    """Camera to the centre of the view's board corners as the chain X, Y places them (mm)."""
    c = np.r_[np.mean(o.board_points, axis=0), 1.0]
    return float(np.linalg.norm((camera_board(mode, X, Y, o.T_base_flange) @ c)[:3]))


def _detect_views(folder: Path, doc: dict, cam: Camera, spec: BoardSpec, params: CalibrationParams):
    views, obs, pnp = [], [], []
    where = folder / "captures.json"
    poses = [pose_of_view(v, f"{where} view {i}") for i, v in enumerate(doc.get("views", []))]
    if poses and max(float(np.abs(T[:3, 3]).max()) for T in poses) < 5.0:
        raise NdiError(f"{where}: every flange position is within 5 mm of the base origin: the poses look like "
                       "metres", "give flange_xyz in mm (multiply by 1000)")
    for i, (view, T_bf) in enumerate(zip(doc.get("views", []), poses)):
        name = str(view.get("image", f"view {i}"))
        path = folder / name
        if not path.is_file():
            raise NdiError(f"{where} view {i}: image {path} not found", "every view names an image in the folder")
        img = read_image(path)
        if cam.width is not None and cam.height is not None and img.shape[::-1] != (cam.width, cam.height):
            raise NdiError(f"{path} is {img.shape[1]} × {img.shape[0]} px but the intrinsics are for "
                           f"{cam.width} × {cam.height}", "use the camera calibration made at this resolution")
        det = detect(img, spec)
        rec = ViewRecord(name, len(det))
        views.append(rec)
        if len(det) < params.min_corners:
            rec.reason = f"{len(det)} corners found (at least {params.min_corners} needed)"
            continue
        rec.homography_px = homography_error(det, spec)
        if rec.homography_px > params.max_homography_px:
            rec.reason = f"the corners miss a plane's homography by {rec.homography_px:.2f} px: a bad detection"
            continue
        T_cb, rec.pnp_px = board_pose(det, spec, cam)
        if not pnp_fits(rec, params):
            continue
        obs.append(Observation(name, T_bf, spec.corner_points()[det.ids], det.pixels))
        pnp.append(T_cb)
    return views, obs, pnp


def pnp_fits(rec: ViewRecord, params: CalibrationParams) -> bool:
    """Whether the view's own PnP board pose fits its corners (``rec.pnp_px``) within
    ``params.max_reprojection_px``; else its reason is set (a blurred or warped image)."""
    if rec.pnp_px is not None and rec.pnp_px > params.max_reprojection_px:
        rec.reason = f"its board pose fits its corners to {rec.pnp_px:.2f} px only: a blurred or bad image"
        return False
    return True


def _best_fit(mode: str, obs: list[Observation], pnp: list[np.ndarray], cam: Camera,
              methods: tuple[str, ...] = tuple(METHODS)):
    """The refinement from each closed form's start; the lowest RMS wins (the first on a tie)."""
    solvers, best, best_method = [], None, None
    for method in methods:
        row: dict[str, Any] = {"method": method}
        try:
            cf = solve_hand_eye([o.T_base_flange for o in obs], pnp, HandEyeParams(mode=mode, method=method))
            X0 = cf.transform
            Y0 = mean_transform([invert(camera_board(mode, X0, np.eye(4), o.T_base_flange)) @ T
                                 for o, T in zip(obs, pnp)])
            row["closed_form_px"] = round(_rms_of(mode, X0, Y0, obs, cam), 4)
            fit = refine(mode, X0, Y0, obs, cam)
        except (NdiError, ValueError, np.linalg.LinAlgError) as e:
            row["failed"] = str(e)[:200]
            solvers.append(row)
            continue
        row["refined_px"] = round(fit.rms_px, 4)
        row["transform_closed_form"] = np.round(X0, 6).tolist()
        solvers.append(row)
        if best is None or fit.rms_px < best.rms_px - 1e-9:
            best, best_method = fit, method
    if best is None:
        raise NdiError("no hand-eye solver found a transform for these views: "
                       + "; ".join(f"{r['method']}: {r.get('failed')}" for r in solvers),
                       "capture more views with rotations about different axes")
    return best, best_method, solvers


def _rms_of(mode, X, Y, obs, cam) -> float:
    r = np.concatenate(reprojections(mode, X, Y, obs, cam))
    v = float(np.sqrt(np.mean(np.sum(r * r, axis=1))))
    return v if np.isfinite(v) else float("inf")


#: a view that misses by this many times ``outlier_sigma`` is left out whatever its pull on the fit
UNMISTAKABLE = 2.5


def noise_rms(res: list[np.ndarray]) -> float:
    """The fit's noise: a robust RMS per corner (px) from the median squared residual
    (a 2-D Gaussian's squared miss has median 2 ln 2 σ², its mean 2 σ²), so a few bad
    views do not inflate it."""
    r2 = np.concatenate([np.sum(np.asarray(r) ** 2, axis=1) for r in res])
    return float(max(np.sqrt(np.median(r2) / np.log(2.0)), 1e-9))


def _outlier(mode: str, fit: Refined, obs: list[Observation], cam: Camera,
             params: CalibrationParams) -> tuple[int, float, str] | None:
    """(index, miss in σ, why) of the view to leave out, or None when the views agree
    within the fit's noise (module docstring, step 4)."""
    from scipy.stats import f as f_dist

    sigma = noise_rms(reprojections(mode, fit.X, fit.Y, obs, cam))
    ratios = np.asarray(fit.view_rms_px) / sigma
    j = int(np.argmax(ratios))
    if ratios[j] <= params.outlier_sigma:
        return None
    others = [o for i, o in enumerate(obs) if i != j]
    loo = refine(mode, fit.X, fit.Y, others, cam)
    res_loo = reprojections(mode, loo.X, loo.Y, others, cam)
    sigma_loo = noise_rms(res_loo)
    miss = float(np.sqrt(np.mean(np.sum(reprojections(mode, loo.X, loo.Y, [obs[j]], cam)[0] ** 2, axis=1))))
    ratio = miss / sigma_loo
    if ratio <= params.outlier_sigma:
        return None
    c_all = float(sum(np.sum(r ** 2) for r in reprojections(mode, fit.X, fit.Y, others, cam)))
    c_loo = float(sum(np.sum(r ** 2) for r in res_loo))
    n, p = 2 * sum(len(o.pixels) for o in others), 12
    F = ((c_all - c_loo) / p) / max(c_loo / max(n - p, 1), 1e-300)
    crit = float(f_dist.ppf(1.0 - params.outlier_p, p, max(n - p, 1)))
    if F > crit:
        return j, ratio, f"the fit without it is better: F = {F:.1f} > {crit:.1f}"
    if ratio > UNMISTAKABLE * params.outlier_sigma:
        return j, ratio, f"over {UNMISTAKABLE * params.outlier_sigma:g} σ"
    return None


def _explain(verdict: Verdict, fit: Refined, obs, pnp, cam: Camera, params: CalibrationParams) -> None:
    """Name the likely mistake of a calibration that is not good: the other setup, or
    a wrong square size (its error grows with the distance to the camera)."""
    other = "eye_in_hand" if params.mode == "eye_to_hand" else "eye_to_hand"
    try:
        alt, _, _ = _best_fit(other, obs, pnp, cam)
        if alt.rms_px < 0.5 * fit.rms_px and reference_cost_px(alt) < params.thresholds.cost_px[1]:
            verdict.reasons.append(f"the views fit far better as {other} ({alt.rms_px:.2f} px against "
                                   f"{fit.rms_px:.2f} px): the likely mistake is the setup")
            verdict.advice.insert(0, f"check the mode: calibrate with --mode {other} if the camera is "
                                  f"{'on the flange' if other == 'eye_in_hand' else 'fixed in the cell'}")
    except NdiError:
        pass
    try:
        s, rms = board_scale(params.mode, fit.X, fit.Y, obs, cam)
    except ValueError:
        return
    if abs(s - 1.0) > 0.005 and rms < 0.7 * fit.rms_px:
        verdict.reasons.append(f"the views fit far better with the board {s:.4f} times as large ({rms:.2f} px): "
                               "the board's square size looks wrong (the error grows with the distance)")
        verdict.advice.insert(0, "check the board's square_mm and marker_mm in captures.json (measure a printed square)")

