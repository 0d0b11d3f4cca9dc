"""Is a hand-eye calibration good enough to inspect with? The thresholds and the verdict.

``good`` needs every figure within its *good* threshold, ``marginal`` every figure
within its *marginal* one; otherwise ``poor`` (but see the chain figures). The figures,
each with the measure its threshold was set on:

- **reprojection cost** (px): √(final cost per observation) as Ceres and
  ROS-Industrial industrial_calibration count it: Ceres' cost is ½ Σ r² over the residual
  *components* (x and y of every corner) and the reference divides it by
  ``Summary::num_residuals``, the number of those components (2 per corner), so the
  figure is the 2-D corner RMS / 2. Marginal limit 1.5 px: the reference's test
  (``examples/extrinsic_hand_eye.cpp``, ``ChArUcoGridTarget``: ``sqrt(final_cost_per_obs)
  < 1.5``). Good limit 0.25 px: the 0.5 px 2-D RMS this project asked for before. The
  2-D RMS itself is reported (``reprojection_px``), not judged.
- **chain position difference** (mm): the **mean** over the used views of the distance
  between a view's own PnP board pose and the one the calibrated chain predicts (the
  board frame's origin; the reference's ``pos_diff_mean``). Marginal limit 5 mm: the
  reference's test (``pos_diff_mean < 0.005`` m; the issue quoted 6 mm). Good 2 mm.
  The largest view is named, not judged: a single PnP pose is uncertain along the line
  of sight by ~ σ_px Z² / (f · board size), centimetres for a board far away.
- **chain rotation difference** (°): the **mean** of the same views' angles (the
  reference's ``ori_diff_mean``); marginal 1.5° as the reference, good 1°.
- **uncertainty at the part** (mm, 1 σ): what the result is worth for inspection. The
  camera pose's covariance (the larger of the one taking every corner as independent
  and the one clustered by view, :func:`.refine.view_clustered_covariance`) carried to
  a point on the camera's optical axis at the *working distance*: the median over the
  used views of the camera-to-board-centre distance the chain predicts (the board was
  held where the part is scanned). √(trace) of that point's 3 × 3 covariance: the
  camera's move plus its turn times the distance. Good 0.5 mm (a 0.5 mm inspection
  plan can stand on it), marginal 2 mm.
- **views used**: 10 good, 6 marginal;
- **rotation diversity**: the largest angle between the rotation axes of the views'
  relative flange rotations (degrees) — views that all turn about one axis leave the
  transform along that axis unknown; 30° good, 15° marginal.

The chain figures check the views against each other; the scatter they measure is
already in the view-clustered uncertainty. Over their marginal limit they make the
verdict *poor* only when the uncertainty at the part is over its marginal limit too;
otherwise *marginal*, with the views named. A kept view whose corners miss by over 2 σ
of the fit is named *weaker* (:mod:`.calibrate`) with advice, and fails nothing by itself.
Each reason says which figure failed; the advice says what to do about it. Highly
correlated motions (camera against board, or turn against move) are listed with the
figures, and named as the cause when the uncertainty is over its limit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class QualityThresholds:
    """(good, marginal) limits; each one's measure and source: the module docstring."""

    cost_px: tuple[float, float] = (0.25, 1.5)
    chain_mm: tuple[float, float] = (2.0, 5.0)
    chain_deg: tuple[float, float] = (1.0, 1.5)
    part_mm: tuple[float, float] = (0.5, 2.0)
    views: tuple[int, int] = (10, 6)
    diversity_deg: tuple[float, float] = (30.0, 15.0)


@dataclass(frozen=True)
class Uncertainty:
    """The camera pose's 1 σ and what it is worth at the part (module docstring): the
    working distance (mm), the 1 σ of a point there (mm) from the covariance with every
    corner independent, from the one clustered by view, and the larger (judged); the
    camera's own 1 σ from the larger covariance (position mm, rotation degrees)."""

    distance_mm: float
    part_mm: float
    part_mm_independent: float
    part_mm_views: float
    camera_mm: float
    camera_deg: float


def carry_to_part(cov: np.ndarray, distance_mm: float) -> float:
    """1 σ (mm, √trace) of the point on the camera's optical axis at ``distance_mm``
    under the covariance ``cov`` (12 × 12, :data:`.refine.PARAM_NAMES`: the camera's
    small turn, rad, and move, mm, in its own frame first): the point moves by
    δt + δθ × p, p = (0, 0, d)."""
    C = np.asarray(cov, dtype=float)[:6, :6]
    if not np.isfinite(C).all():
        return float("inf")
    d = float(distance_mm)
    J = np.array([[0.0, d, 0.0, 1.0, 0.0, 0.0],      # −[p]× for the turn, I for the move
                  [-d, 0.0, 0.0, 0.0, 1.0, 0.0],
                  [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]])
    return float(np.sqrt(max(np.trace(J @ C @ J.T), 0.0)))


def uncertainty(fit, distance_mm: float) -> Uncertainty:
    """The :class:`Uncertainty` of a refined fit (:class:`.refine.Refined`) at ``distance_mm``."""
    plain = fit.cov if fit.cov is not None else np.full((12, 12), np.inf)
    views = fit.cov_views if fit.cov_views is not None else plain
    a, b = carry_to_part(plain, distance_mm), carry_to_part(views, distance_mm)
    cov = views if b >= a else plain
    sd = np.sqrt(np.clip(np.diag(cov)[:6], 0.0, None)) if np.isfinite(cov).all() else np.full(6, np.inf)
    return Uncertainty(float(distance_mm), max(a, b), a, b, float(np.linalg.norm(sd[3:6])),
                       float(np.degrees(np.linalg.norm(sd[0:3]))))


def reference_cost_px(fit) -> float:
    """√(Ceres' final cost per observation) of the fit's plain squared residuals (px):
    ½ Σ r² over the components / their number, as industrial_calibration reports it."""
    return float(np.sqrt(0.5 * fit.cost_per_observation[1]))


@dataclass
class Verdict:
    quality: str
    reasons: list[str] = field(default_factory=list)
    advice: list[str] = field(default_factory=list)


def rotation_diversity_deg(T_base_flange: list[np.ndarray], min_turn_deg: float = 2.0) -> float:
    """The largest angle (0–90°) between the rotation axes of the relative rotations
    between pairs of views that turn by at least ``min_turn_deg``."""
    R = [np.asarray(T)[:3, :3] for T in T_base_flange]
    axes = []
    for i in range(len(R)):
        for j in range(i + 1, len(R)):
            D = R[i].T @ R[j]
            angle = np.degrees(np.arccos(np.clip((np.trace(D) - 1) / 2, -1.0, 1.0)))
            if angle < min_turn_deg:
                continue
            a = np.array([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]])
            if np.linalg.norm(a) > 1e-9:
                axes.append(R[i] @ (a / np.linalg.norm(a)))     # in the base frame
    if len(axes) < 2:
        return 0.0
    A = np.array(axes)
    c = np.clip(np.abs(A @ A.T), 0.0, 1.0)
    return float(np.degrees(np.arccos(c.min())))


def _figures(fit, used, diversity_deg: float, unc: Uncertainty, th: QualityThresholds) -> list[tuple]:
    """(name, value, (good, marginal), unit, upper, advice, capped) of each judged figure."""
    worst = max(used, key=lambda v: v.chain_mm) if used else None
    mean_mm = float(np.mean([v.chain_mm for v in used])) if used else 0.0
    mean_deg = float(np.mean([v.chain_deg for v in used])) if used else 0.0
    pose = f"check the robot pose recorded for {worst.name}, and that the board is fixed" if worst else ""
    return [
        ("reprojection cost √(½Σr²/n)", reference_cost_px(fit), th.cost_px, "px", True,
         "retake the blurred or badly lit views; check the camera intrinsics", False),
        ("chain position difference (mean over the views)", mean_mm, th.chain_mm, "mm", True, pose, True),
        ("chain rotation difference (mean over the views)", mean_deg, th.chain_deg, "°", True,
         "check the recorded flange orientations (quaternion order w, x, y, z)", True),
        (f"uncertainty at the part (1 σ at {unc.distance_mm:.0f} mm)", unc.part_mm, th.part_mm, "mm", True,
         "add views farther apart and turned about different axes", False),
        ("views used", len(used), th.views, "", False, "capture more views (10–20 robot poses)", False),
        ("rotation diversity", diversity_deg, th.diversity_deg, "°", False,
         "rotate the flange about at least two different axes (tilt the board towards and across the camera), "
         "not about one axis only", False),
    ]


def judge_calibration(fit, views, diversity_deg: float, th: QualityThresholds, mode: str,
                      unc: Uncertainty | None = None) -> Verdict:
    """The verdict of a refined calibration (``fit``: :class:`.refine.Refined`; ``views``:
    the :class:`.calibrate.ViewRecord` list; ``unc``: its :class:`Uncertainty`, None:
    at the views' median distance is not known, so at 1 m)."""
    used = [v for v in views if v.used]
    unc = unc or uncertainty(fit, 1000.0)
    part_ok = unc.part_mm <= th.part_mm[1]
    level, reasons, advice = 0, [], []
    for name, value, (good, marginal), unit, upper, todo, capped in _figures(fit, used, diversity_deg, unc, th):
        bad_good = value > good if upper else value < good
        bad_marginal = value > marginal if upper else value < marginal
        if not bad_good:
            continue
        limit = marginal if bad_marginal else good
        word = "poor" if bad_marginal else "marginal"
        rel = "over" if upper else "under"
        sep = "" if unit in ("", "°") else " "
        why = f"{name} {value:.3g}{sep}{unit} is {rel} the {word} limit {limit:g}{sep}{unit}"
        step = 2 if bad_marginal else 1
        if capped and bad_marginal and part_ok:
            why += f" (the uncertainty at the part, {unc.part_mm:.2f} mm, is within its limits: marginal)"
            step = 1
        reasons.append(why)
        advice.append(todo)
        level = max(level, step)
    if used:
        worst = max(used, key=lambda v: v.chain_mm)
        if worst.chain_mm > th.chain_mm[1]:
            reasons.append(f"largest chain difference {worst.name}: {worst.chain_mm:.1f} mm / {worst.chain_deg:.2f}°"
                           + (", weaker" if worst.weaker else "") + " (named, not judged)")
    if fit.correlations and any(r.startswith("uncertainty at the part") for r in reasons):
        # what the uncertainty comes from: motions the views cannot tell apart
        pairs = ", ".join(f"{a}–{b} ({c:+.2f})" for a, b, c in fit.correlations[:4])
        reasons.append(f"highly correlated: {pairs}: the poses were not varied enough to tell these apart")
        advice.append("add views that tilt the board more (30–45° to the camera) and from other sides")
    if not fit.converged:
        reasons.append(f"the refinement did not converge ({fit.message})")
        level = max(level, 1)
    weaker = [v.name for v in used if v.weaker]
    if weaker:
        advice.append("check or retake the weaker view" + ("s " if len(weaker) > 1 else " ") + ", ".join(weaker)
                      + ": its corners miss the fit by over 2 σ (a robot pose a little off, or a poor image)")
    dropped = [v for v in views if not v.used and v.reason and v.reason.startswith("outlier")]
    if dropped:
        advice.append("retake or check the robot pose of " + ", ".join(v.name for v in dropped))
    quality = ("good", "marginal", "poor")[level]
    return Verdict(quality, reasons, [a for a in dict.fromkeys(advice) if a])
