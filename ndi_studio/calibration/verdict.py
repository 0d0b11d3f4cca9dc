"""Is a hand-eye calibration good enough to plan with? The thresholds and the verdict.

``good`` needs every figure within its *good* threshold, ``marginal`` every figure
within its *marginal* one; otherwise ``poor``. The figures:

- the refined reprojection RMS over every corner (px);
- the largest chain difference of a used view (its PnP board pose against the chain's
  prediction, mm) and the views' RMS chain rotation difference (degrees);
- the standard deviation of the camera's position from the covariance (mm);
- the number of views used;
- the rotation diversity: the largest angle between the rotation axes of the views'
  relative flange rotations (degrees) — views that all turn about one axis leave the
  transform along that axis unknown.

The marginal limits follow ROS-Industrial industrial_calibration's test thresholds
(1.5 px, 6 mm); a single view's PnP orientation is only good to a few tenths of a
degree at 0.2 px of corner noise, so its rotation limits are 1° and 2°. The good
limits are what a 0.5 mm inspection plan can stand on.
Each reason says which figure failed; the advice says what to do about it. Highly
correlated motions (camera against board, or turn against move) are listed with the
figures, and named as the cause when the camera's uncertainty is over its limit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class QualityThresholds:
    """(good, marginal) limits; see the module docstring."""

    rms_px: tuple[float, float] = (0.5, 1.5)
    chain_mm: tuple[float, float] = (2.0, 6.0)
    chain_deg: tuple[float, float] = (1.0, 2.0)
    std_mm: tuple[float, float] = (0.5, 2.0)
    views: tuple[int, int] = (10, 6)
    diversity_deg: tuple[float, float] = (30.0, 15.0)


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


def judge_calibration(fit, views, diversity_deg: float, th: QualityThresholds, mode: str) -> Verdict:
    """The verdict of a refined calibration (``fit``: :class:`.refine.Refined`; ``views``:
    the :class:`.calibrate.ViewRecord` list)."""
    used = [v for v in views if v.used]
    worst = max(used, key=lambda v: v.chain_mm) if used else None
    # a single view's PnP orientation is uncertain by up to a degree (a nearly frontal
    # board) while its corners fit: the views' RMS, not the largest, speaks for the chain
    rms_deg = float(np.sqrt(np.mean([v.chain_deg ** 2 for v in used]))) if used else 0.0
    figures = [
        ("reprojection RMS", fit.rms_px, th.rms_px, "px", True,
         "retake the blurred or badly lit views; check the camera intrinsics"),
        ("largest chain difference", worst.chain_mm if worst else 0.0, th.chain_mm, "mm", True,
         f"check the robot pose recorded for {worst.name if worst else '-'}, and that the board is fixed"),
        ("chain rotation difference (RMS over the views)", rms_deg, th.chain_deg, "°", True,
         "check the recorded flange orientations (quaternion order w, x, y, z)"),
        ("camera position uncertainty (1 σ)", fit.std_mm, th.std_mm, "mm", True,
         "add views farther apart and turned about different axes"),
        ("views used", len(used), th.views, "", False, "capture more views (10–20 robot poses)"),
        ("rotation diversity", diversity_deg, th.diversity_deg, "°", False,
         "rotate the flange about at least two different axes (tilt the board towards and across the camera), "
         "not about one axis only"),
    ]
    level, reasons, advice = 0, [], []
    for name, value, (good, marginal), unit, upper, todo in figures:
        bad_good = value > good if upper else value < good
        bad_marginal = value > marginal if upper else value < marginal
        if not bad_good:
            continue
        limit = marginal if bad_marginal else good
        word = "poor" if bad_marginal else "marginal"
        rel = "over" if upper else "under"
        sep = "" if unit in ("", "°") else " "
        reasons.append(f"{name} {value:.3g}{sep}{unit} is {rel} the {word} limit {limit:g}{sep}{unit}")
        advice.append(todo)
        level = max(level, 2 if bad_marginal else 1)
    if fit.correlations and any(r.startswith("camera position uncertainty") for r in reasons):
        # what the uncertainty comes from: motions the views cannot tell apart
        pairs = ", ".join(f"{a}–{b} ({c:+.2f})" for a, b, c in fit.correlations[:4])
        reasons.append(f"highly correlated: {pairs}: the poses were not varied enough to tell these apart")
        advice.append("add views that tilt the board more (30–45° to the camera) and from other sides")
    if not fit.converged:
        reasons.append(f"the refinement did not converge ({fit.message})")
        level = max(level, 1)
    dropped = [v for v in views if not v.used and v.reason and v.reason.startswith("outlier")]
    if dropped:
        advice.append("retake or check the robot pose of " + ", ".join(v.name for v in dropped))
    quality = ("good", "marginal", "poor")[level]
    return Verdict(quality, reasons, list(dict.fromkeys(advice)))
