"""Bézier curves for the edge fit (paper eq. 4–5) and arc-length sampling (Algorithm 1).

Units and frames: control points and data are in millimetres in whatever frame the
caller uses (the robot base frame in the planner); the curve parameter t runs over
[0, 1]. A curve of order n has n + 1 control points P_0 … P_n (the paper's P_{n+1} is a
slip: the end control points are P_0 and P_n), with the Bernstein basis
C(n, i) (1 − t)^(n − i) t^i (the paper's (1 − t)^(n − 1) is a slip too).

Fitting (:func:`fit_bezier`): the end control points are fixed at the first and last
data points (the corners), the data get chord-length parameters (the paper's
t_j ≈ s(E_j) / S), and the inner control points minimise eq. 5 — a least-squares
problem posed as a convex program in cvxpy and solved by Clarabel. A few parameter
correction rounds follow (each data point's parameter moves to its foot point on the
curve, and the control points are re-solved, again as a convex program, on the
distance normal to the curve): chord-length parameters alone are only an estimate, and
with them even a noise-free Bézier curve is not fitted back to its own control points.
:func:`fit_bezier_auto` picks the order from a small range by fit residual.

Running forward (``forward``, a unit direction f): the parameter correction measures
the residual normal to the curve only, so it leaves the curve free to slide along
itself — on a near-straight edge the fit may then overshoot its end point and run back
over itself (B'(t)·f < 0 near an end), which a pass built on it would follow. With
``forward`` the fit is constrained so that every derivative control vector has a
positive component along f, (P_{i+1} − P_i)·f ≥ ε; B'(t) is a positive combination of
them (Bernstein basis), so the curve then runs strictly forward along f everywhere.
ε is ``min_forward`` times the mean (P_n − P_0)·f / n. The constraint is linear: the
unconstrained solution is kept when it satisfies it (then it is the constrained
optimum), else the convex program with the constraint is solved (cvxpy, Clarabel).

Sampling (:func:`sample_arc_length`): points a fixed arc length d apart, found by
Newton's method on the arc-length integral, evaluated by Gauss–Legendre quadrature;
the last step is shorter so the samples end exactly at the requested end parameter.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
from scipy.spatial import cKDTree

from ..errors import NdiError
from ..geometry import normalize

# Gauss–Legendre nodes/weights on [0, 1] for the arc-length integral (exact for
# polynomial integrands of degree ≤ 15; |B'| is smooth, so 8 nodes per piece suffice)
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


#: share of the RMS residual a higher-than-listed order must remove to be kept
SHAPE_GAIN = 1.0 / 3.0


# --------------------------------------------------------------------------- basics
def bernstein(n: int, t: np.ndarray) -> np.ndarray:
    """(m, n + 1) Bernstein basis C(n, i) (1 − t)^(n − i) t^i at parameters t (m,)."""
    t = np.asarray(t, dtype=float).reshape(-1)
    if n < 0:
        return np.zeros((len(t), 0))
    i = np.arange(n + 1)
    coef = np.array([math.comb(n, k) for k in i], dtype=float)
    # powers with 0**0 = 1
    return coef * np.power(1.0 - t[:, None], n - i) * np.power(t[:, None], i)


def evaluate(ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points B(t) (m, D) of the curve with control points ``ctrl`` (n + 1, D)."""
    ctrl = np.asarray(ctrl, dtype=float)
    return bernstein(len(ctrl) - 1, t) @ ctrl


def derivative_ctrl(ctrl: np.ndarray, k: int = 1) -> np.ndarray:
    """Control points of the k-th derivative curve (order n − k)."""
    c = np.asarray(ctrl, dtype=float)
    for _ in range(k):
        n = len(c) - 1
        c = n * np.diff(c, axis=0) if n > 0 else np.zeros((1, c.shape[1]))
    return c


def derivative(ctrl: np.ndarray, t: np.ndarray, k: int = 1) -> np.ndarray:
    """k-th derivative d^k B / dt^k at t (m, D), mm per unit t^k."""
    return evaluate(derivative_ctrl(ctrl, k), t)


# ------------------------------------------------------------------- arc length
@dataclass(frozen=True)
class ArcLengthTable:
    """Cumulative arc length at ``pieces`` + 1 uniform breakpoints of t (mm)."""

    ctrl: np.ndarray
    breaks: np.ndarray
    cumulative: np.ndarray

    @property
    def total(self) -> float:
        return float(self.cumulative[-1])


def _speed(dctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.linalg.norm(evaluate(dctrl, t), axis=-1)


def _gl_length(dctrl: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """∫_a^b |B'(t)| dt for arrays a, b (same shape), one Gauss–Legendre piece each."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    tt = a[..., None] + (b - a)[..., None] * _GL_X
    sp = _speed(dctrl, tt.reshape(-1)).reshape(tt.shape)
    return (b - a) * (sp @ _GL_W)


def arc_length_table(ctrl: np.ndarray, pieces: int | None = None) -> ArcLengthTable:
    """Composite Gauss–Legendre arc length of the curve at uniform breakpoints."""
    ctrl = np.asarray(ctrl, dtype=float)
    n = len(ctrl) - 1
    if pieces is None:
        pieces = max(16, 8 * n)
    breaks = np.linspace(0.0, 1.0, pieces + 1)
    d = derivative_ctrl(ctrl)
    seg = _gl_length(d, breaks[:-1], breaks[1:])
    return ArcLengthTable(ctrl, breaks, np.concatenate([[0.0], np.cumsum(seg)]))


def arc_length(ctrl: np.ndarray, t: np.ndarray, table: ArcLengthTable | None = None) -> np.ndarray:
    """Arc length s(t) from t = 0, mm, for parameters t (array)."""
    table = table or arc_length_table(ctrl)
    t = np.clip(np.asarray(t, dtype=float), 0.0, 1.0)
    k = np.clip(np.searchsorted(table.breaks, t, side="right") - 1, 0, len(table.breaks) - 2)
    d = derivative_ctrl(table.ctrl)
    return table.cumulative[k] + _gl_length(d, table.breaks[k], t)


def t_at_arc_length(ctrl: np.ndarray, s: np.ndarray, table: ArcLengthTable | None = None,
                    tol: float = 1e-10, max_iter: int = 30) -> np.ndarray:
    """Parameters t with s(t) = s (mm), by safeguarded Newton steps on the arc-length
    integral: t ← t − (s(t) − s*) / |B'(t)|, kept inside the bracketing table piece."""
    table = table or arc_length_table(ctrl)
    s = np.clip(np.asarray(s, dtype=float), 0.0, table.total)
    brk, cum = table.breaks, table.cumulative
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(brk) - 2)
    lo, hi = brk[k].copy(), brk[k + 1].copy()
    piece = np.maximum(cum[k + 1] - cum[k], 1e-300)
    t = lo + (hi - lo) * np.clip((s - cum[k]) / piece, 0.0, 1.0)
    d = derivative_ctrl(ctrl)
    for _ in range(max_iter):
        f = cum[k] + _gl_length(d, brk[k], t) - s
        lo = np.where(f < 0, t, lo)
        hi = np.where(f > 0, t, hi)
        sp = _speed(d, t)
        step = f / np.maximum(sp, 1e-300)
        t_new = t - step
        bad = (t_new <= lo) | (t_new >= hi) | ~np.isfinite(t_new)
        t_new = np.where(bad, 0.5 * (lo + hi), t_new)
        if np.all(np.abs(t_new - t) <= tol):
            t = t_new
            break
        t = t_new
    return t


def sample_arc_length(ctrl: np.ndarray, d: float, t_start: float = 0.0, t_end: float = 1.0,
                      min_last_fraction: float = 0.05) -> np.ndarray:
    """Parameters of points spaced d (mm) along the curve from t_start to t_end.

    Algorithm 1 (with the README's fix): steps of exactly d along the arc while
    t_new < t_end, and the pass ends exactly at t_end with a shorter last step. If that
    last step would be shorter than ``min_last_fraction`` · d, the last two steps are
    made equal instead (both < d), so no two samples nearly coincide.
    """
    if not (d > 0 and math.isfinite(d)):
        raise NdiError(f"the sample spacing d must be a positive length, got {d}", "give --spacing in mm, e.g. 10")
    table = arc_length_table(ctrl)
    s0, s1 = arc_length(ctrl, np.array([t_start, t_end]), table)
    length = float(s1 - s0)
    if length <= 0:
        return np.array([t_start])
    k = int(math.floor(length / d * (1 + 1e-12)))  # full steps that fit
    s = s0 + d * np.arange(k + 1)
    s = s[s < s1 - 1e-9 * d]
    rem = s1 - s[-1]
    if len(s) >= 2 and rem < min_last_fraction * d:
        s[-1] = s1 - 0.5 * (d + rem)
    t = t_at_arc_length(ctrl, s, table)
    t[0] = t_start
    return np.concatenate([t, [t_end]])


# ---------------------------------------------------------------------- fitting
@dataclass
class BezierFit:
    """A fitted curve: ctrl (n + 1, 3) mm; order n; t (m,) parameters of the fitted
    data points; rms_mm / max_mm: distance from every data point to the curve;
    iterations: parameter-correction rounds used; residuals: per data point (mm)."""

    ctrl: np.ndarray
    order: int
    t: np.ndarray
    rms_mm: float
    max_mm: float
    iterations: int
    residuals: np.ndarray = field(repr=False)
    tried: dict = field(default_factory=dict)
    within_tolerance: bool | None = None


def chord_parameters(points: np.ndarray) -> np.ndarray:
    """Chord-length parameters s(E_j) / S of a polyline (m,), 0 … 1."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        raise NdiError("an edge to fit has zero length", "check the corner points: two corners coincide")
    return s / s[-1]


def select_even(points: np.ndarray, spacing: float, minimum: int) -> np.ndarray:
    """Indices of data points nearest to evenly spaced arc lengths (the paper's
    {E_j | s(E_j)/S ≈ j/m}); always keeps the first and the last point."""
    m_all = len(points)
    t = chord_parameters(points)
    total = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    m = int(max(minimum, math.ceil(total / spacing))) if spacing > 0 else m_all - 1
    if m >= m_all - 1:
        return np.arange(m_all)
    target = np.linspace(0.0, 1.0, m + 1)
    idx = np.clip(np.searchsorted(t, target), 1, m_all - 1)
    left = t[idx - 1]
    pick = np.where(np.abs(target - left) <= np.abs(t[idx] - target), idx - 1, idx)
    pick[0], pick[-1] = 0, m_all - 1
    return np.unique(pick)


def _solve_inner(rows: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """min ||rows @ x − rhs||² as a convex program (cvxpy, Clarabel)."""
    x = cp.Variable(rows.shape[1])
    prob = cp.Problem(cp.Minimize(cp.sum_squares(rows @ x - rhs)))
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as e:  # pragma: no cover - solver failure is exceptional
        raise NdiError(f"the Bézier least-squares fit failed in the solver: {e}",
                       "check the edge points for NaNs or duplicates") from e
    if x.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
        raise NdiError(f"the Bézier least-squares fit did not solve (status {prob.status})",
                       "check the edge points for NaNs or duplicates")
    return np.asarray(x.value, dtype=float)


def _forward_margin(span: float, order: int, min_forward: float) -> float | None:
    """ε of the forward constraint for a curve whose ends are ``span`` apart along f;
    None when the ends do not advance along f (no forward curve joins them)."""
    if not span > 0:
        return None
    return float(min_forward) * span / max(order, 1)


def runs_forward(ctrl: np.ndarray, forward: np.ndarray, eps: float = 0.0) -> bool:
    """True if every derivative control vector advances along ``forward`` by more than
    ``eps`` (then B'(t)·f > eps·n for all t: the curve never runs backwards along f)."""
    f = np.asarray(forward, dtype=float)
    return bool(np.all(np.diff(np.asarray(ctrl, dtype=float) @ f) >= eps * (1 - 1e-9) - 1e-12))


class _ForwardStep:
    """The forward-constrained least-squares step of one fit: min ||M x − r||² subject
    to (P_{i+1} − P_i)·f ≥ ε for the whole polygon P_0 = p0, …, P_n = pn, over the
    inner control points x (row-major, (n − 1)·D). One convex program built once per
    fit (M, r cvxpy parameters, so it is canonicalised once) and re-solved with
    Clarabel at every parameter-correction round; M, r come from the normal
    equations of the unconstrained problem (AᵀA = L Lᵀ: M = Lᵀ, r = L⁻¹ Aᵀb)."""

    def __init__(self, order: int, p0: np.ndarray, pn: np.ndarray, forward: np.ndarray, eps: float):
        D = len(p0)
        k = order - 1
        G = np.zeros((order, k * D))
        h = np.full(order, float(eps))
        for i in range(order):               # leg i: P_{i+1}·f − P_i·f ≥ ε
            if i + 1 <= k:
                G[i, i * D:(i + 1) * D] += forward
            else:
                h[i] -= float(pn @ forward)
            if i >= 1:
                G[i, (i - 1) * D:i * D] -= forward
            else:
                h[i] += float(p0 @ forward)
        self.M = cp.Parameter((k * D, k * D))
        self.r = cp.Parameter(k * D)
        self.x = cp.Variable(k * D)
        self.prob = cp.Problem(cp.Minimize(cp.sum_squares(self.M @ self.x - self.r)), [G @ self.x >= h])

    def solve(self, ata: np.ndarray, atb: np.ndarray) -> np.ndarray | None:
        """The constrained least-squares step, or None if Clarabel does not reach an
        optimum (an ill-conditioned high-order fit): the caller then keeps a curve that
        already runs forward."""
        ridge = 1e-12 * max(float(np.trace(ata)), 1e-300)
        try:
            L = np.linalg.cholesky(ata + ridge * np.eye(len(ata)))
        except np.linalg.LinAlgError:
            return None
        self.M.value = L.T
        self.r.value = np.linalg.solve(L, atb)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "solution may be inaccurate": judged below
                self.prob.solve(solver=cp.CLARABEL, max_iter=400)
        except cp.error.SolverError as e:  # pragma: no cover - solver failure is exceptional
            raise NdiError(f"the Bézier least-squares fit failed in the solver: {e}",
                           "check the edge points for NaNs or duplicates") from e
        if self.x.value is None or self.prob.status not in ("optimal", "optimal_inaccurate"):
            return None
        return np.asarray(self.x.value, dtype=float)


def _fit_fixed_t(data: np.ndarray, t: np.ndarray, order: int, p0: np.ndarray, pn: np.ndarray,
                 step: "_ForwardStep | None" = None, forward: np.ndarray | None = None,
                 eps: float | None = None) -> np.ndarray:
    """Eq. 5: inner control points for fixed parameters t, ends fixed at p0, pn (and,
    with ``step``, running forward along ``forward`` by ``eps``)."""
    B = bernstein(order, t)
    rhs = data - np.outer(B[:, 0], p0) - np.outer(B[:, -1], pn)
    D = data.shape[1]
    # unknown x = vec(P_1..P_{n-1}) row-major: x[(i-1)*D + a]
    rows = np.kron(B[:, 1:-1], np.eye(D))  # (m*D, (n-1)*D)
    x = _solve_inner(rows, rhs.reshape(-1))
    ctrl = np.vstack([p0, x.reshape(order - 1, D), pn])
    if step is not None and not runs_forward(ctrl, forward, eps):
        x = step.solve(rows.T @ rows, rows.T @ rhs.reshape(-1))
        # no optimum: start from the evenly spaced chord, which runs forward (and is
        # then improved by the parameter-correction rounds)
        ctrl = np.linspace(p0, pn, order + 1) if x is None else np.vstack([p0, x.reshape(order - 1, D), pn])
    return ctrl


def _fit_normal(data: np.ndarray, t: np.ndarray, ctrl: np.ndarray, tangent_weight: float,
                step: "_ForwardStep | None" = None, forward: np.ndarray | None = None,
                eps: float | None = None) -> tuple[np.ndarray, bool]:
    """One parameter-correction solve (tangent-distance minimisation): each data
    point's residual is measured normal to the current curve at its foot point t_j
    (its tangential part weighted by ``tangent_weight``), ends fixed. A linear
    least-squares problem, solved directly by its normal equations (numpy); if that
    solution does not run forward along ``forward`` (with ``step``), the same problem
    with the forward constraint is solved as a convex program. Returns the control
    points and whether the constraint was needed."""
    order = len(ctrl) - 1
    D = data.shape[1]
    B = bernstein(order, t)
    tan = derivative(ctrl, t)
    tan = tan / np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-300)
    # Q_j = proj_jᵀ proj_j = I − (1 − τ²) T Tᵀ for the projector I − (1 − τ) T Tᵀ
    q = np.eye(D)[None] - (1.0 - tangent_weight**2) * tan[:, :, None] * tan[:, None, :]  # (m, D, D)
    c = np.outer(B[:, 0], ctrl[0]) + np.outer(B[:, -1], ctrl[-1]) - data  # (m, D)
    Bi = B[:, 1:-1]
    k = order - 1
    # normal equations of the stacked rows, assembled block-wise (small: (n−1)·D square)
    ata = np.einsum("ji,jk,jab->iakb", Bi, Bi, q).reshape(k * D, k * D)
    atb = -np.einsum("ji,jab,jb->ia", Bi, q, c).reshape(-1)
    try:
        x = np.linalg.solve(ata, atb)
    except np.linalg.LinAlgError:  # too few distinct samples for the order: the least-norm step
        x = np.linalg.lstsq(ata, atb, rcond=None)[0]
    out = np.vstack([ctrl[0], x.reshape(order - 1, D), ctrl[-1]])
    if step is not None and not runs_forward(out, forward, eps):
        x = step.solve(ata, atb)
        # no optimum: keep the current curve (it runs forward) for this round
        out = ctrl.copy() if x is None else np.vstack([ctrl[0], x.reshape(order - 1, D), ctrl[-1]])
        return out, True
    return out, False


def _rms_distance(ctrl: np.ndarray, data: np.ndarray, t: np.ndarray) -> tuple[float, np.ndarray]:
    t = project_to_curve(ctrl, data, t)
    t[0], t[-1] = 0.0, 1.0
    r = np.linalg.norm(evaluate(ctrl, t) - data, axis=1)
    return float(np.sqrt(np.mean(r**2))), t


def project_to_curve(ctrl: np.ndarray, points: np.ndarray, t0: np.ndarray | None = None,
                     iters: int = 6) -> np.ndarray:
    """Foot-point parameters of ``points`` on the curve (Newton on (B − p)·B' = 0).

    Without ``t0`` the start is the nearest of a dense set of curve samples, so the
    result does not depend on any previous parameterisation.
    """
    points = np.asarray(points, dtype=float)
    if t0 is None:
        dense = np.linspace(0.0, 1.0, max(200, 4 * len(points)))
        _, k = cKDTree(evaluate(ctrl, dense)).query(points, workers=-1)
        t = dense[k]
    else:
        t = np.asarray(t0, dtype=float).copy()
    d1c, d2c = derivative_ctrl(ctrl, 1), derivative_ctrl(ctrl, 2)
    for _ in range(iters):
        r = evaluate(ctrl, t) - points
        d1 = evaluate(d1c, t)
        d2 = evaluate(d2c, t)
        f = np.sum(r * d1, axis=1)
        fp = np.sum(d1 * d1, axis=1) + np.sum(r * d2, axis=1)
        fp = np.where(fp > 1e-12, fp, np.sum(d1 * d1, axis=1) + 1e-12)
        t = np.clip(t - f / fp, 0.0, 1.0)
    return t


def fit_bezier(points: np.ndarray, order: int, *, sample_mm: float = 1.0, refine_iters: int = 12,
               tol: float = 1e-10, tangent_weight: float = 1e-4, forward: np.ndarray | None = None,
               min_forward: float = 0.05) -> BezierFit:
    """Fit a Bézier curve of ``order`` to an ordered edge polyline (m, 3), mm.

    The end control points are the first and the last point (the corners). Data points
    are chosen at evenly spaced arc length (``sample_mm`` apart, the paper's t_j), the
    inner control points solve eq. 5 with chord-length parameters, then up to
    ``refine_iters`` parameter-correction rounds run until the control points move
    less than ``tol`` × the edge's size. Residuals are the distances of *all* given
    points to the final curve. ``forward`` (a direction, D,): the curve is kept running
    forward along it (see the module docstring); ignored if the end points do not
    advance along it.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or len(pts) < 2 or not np.all(np.isfinite(pts)):
        raise NdiError("an edge to fit needs at least two finite points", "check the boundary and the corners")
    if order < 1:
        raise NdiError(f"a Bézier order must be ≥ 1, got {order}", "use orders such as 3 … 7")
    sel = select_even(pts, sample_mm, minimum=max(4 * order, 8))
    data = pts[sel]
    # centre and scale so the solver works on numbers of order 1
    origin = data[0].copy()
    scale = float(max(np.max(np.linalg.norm(data - origin, axis=1)), 1e-9))
    x = (data - origin) / scale
    t = chord_parameters(x)
    fwd, eps = None, None
    if forward is not None:
        fwd = normalize(np.asarray(forward, dtype=float).reshape(-1))
        if fwd.shape != (x.shape[1],) or not np.all(np.isfinite(fwd)):
            raise NdiError(f"the forward direction {forward!r} does not match {x.shape[1]}-D points",
                           "give a direction with one component per coordinate")
        eps = _forward_margin(float((x[-1] - x[0]) @ fwd), order, min_forward)
        if eps is None:
            fwd = None
    if order == 1 or len(x) <= 2:
        ctrl = np.vstack([x[0], x[-1]]) if order == 1 else np.linspace(x[0], x[-1], order + 1)
        iters = 0
    else:
        step = _ForwardStep(order, x[0], x[-1], fwd, eps) if fwd is not None else None
        ctrl = _fit_fixed_t(x, t, order, x[0], x[-1], step, fwd, eps)
        rms, t = _rms_distance(ctrl, x, t)
        iters = 0
        weight = tangent_weight
        for _ in range(refine_iters):
            new, held = _fit_normal(x, t, ctrl, weight, step, fwd, eps)
            new_rms, new_t = _rms_distance(new, x, t)
            if not np.isfinite(new_rms) or new_rms > rms * (1 + 1e-9) + 1e-15:
                # a step that does not reduce the distance: damp the tangential freedom
                weight = min(1.0, weight * 10.0)
                if weight >= 1.0:
                    break
                continue
            iters += 1
            moved = float(np.max(np.abs(new - ctrl)))
            gained = rms - new_rms
            ctrl, rms, t = new, new_rms, new_t
            # a constrained step is solved to the solver's tolerance, not to tol: stop
            # there once the distance no longer improves
            if moved <= tol or (held and gained <= 1e-6 * rms):
                break
    ctrl_mm = ctrl * scale + origin
    tp = project_to_curve(ctrl_mm, pts)
    res = np.linalg.norm(evaluate(ctrl_mm, tp) - pts, axis=1)
    t_data = project_to_curve(ctrl_mm, data, t)
    return BezierFit(ctrl_mm, order, t_data, float(np.sqrt(np.mean(res**2))), float(res.max()), iters, res)


def fit_bezier_auto(points: np.ndarray, orders: tuple[int, ...] = (3, 4, 5, 6, 7), *,
                    rms_target_mm: float = 0.05, rel_tol: float = 0.05, sample_mm: float = 1.0,
                    refine_iters: int = 12, forward: np.ndarray | None = None,
                    min_forward: float = 0.05, tolerance_mm: float | None = None,
                    max_order: int | None = None) -> BezierFit:
    """Fit every order in ``orders`` and keep the lowest whose RMS residual is within
    ``rel_tol`` of the best one, or below ``rms_target_mm`` (the order stops where a
    higher one only chases noise). ``tried`` lists {order: [rms, max]} for all.
    ``forward``: every fit runs forward along it (:func:`fit_bezier`).

    ``tolerance_mm`` (optional): the largest residual the edge may keep. If the best of
    ``orders`` leaves more, higher orders (up to ``max_order``) are fitted one at a time
    until the largest residual is within the tolerance or the RMS stops improving by
    ``rel_tol`` over two orders: an edge with several inflections needs more control
    points than a corner-to-corner curve of order 7 has. A higher order replaces the
    choice only where it cuts the RMS by ``SHAPE_GAIN`` (a third) or more — a shape it
    follows, not scan noise or a notch in the outline. ``within_tolerance`` says
    whether the chosen fit meets the tolerance.
    """
    orders = tuple(sorted(set(int(o) for o in orders)))
    if not orders or orders[0] < 1:
        raise NdiError(f"Bézier orders must be positive integers, got {orders}", "use e.g. (3, 4, 5, 6, 7)")
    fits = [fit_bezier(points, o, sample_mm=sample_mm, refine_iters=refine_iters, forward=forward,
                       min_forward=min_forward) for o in orders]
    best = min(f.rms_mm for f in fits)
    bar = max(rms_target_mm, (1.0 + rel_tol) * best)
    chosen = next(f for f in fits if f.rms_mm <= bar + 1e-12)
    if tolerance_mm is not None and max_order is not None and chosen.max_mm > tolerance_mm:
        extra: list[BezierFit] = []
        stall = 0
        while (min(f.max_mm for f in fits + extra) > tolerance_mm and (extra or fits)[-1].order < max_order
               and stall < 2):
            f = fit_bezier(points, (extra or fits)[-1].order + 1, sample_mm=sample_mm, refine_iters=refine_iters,
                           forward=forward, min_forward=min_forward)
            stall = stall + 1 if f.rms_mm > (1.0 - rel_tol) * min(g.rms_mm for g in fits + extra) else 0
            extra.append(f)
        # a higher order is kept only for a shape it follows (the RMS falls by a third or
        # more), never to chase scan noise or a notch in the outline
        gain = [f for f in extra if f.rms_mm <= (1.0 - SHAPE_GAIN) * best]
        if gain:
            within = [f for f in gain if f.max_mm <= tolerance_mm]
            chosen = within[0] if within else min(gain, key=lambda f: (f.max_mm, f.order))
        fits += extra
    chosen.tried = {int(f.order): [f.rms_mm, f.max_mm] for f in fits}
    chosen.within_tolerance = None if tolerance_mm is None else bool(chosen.max_mm <= tolerance_mm)
    return chosen


def fit_fixed_parameters(data: np.ndarray, t: np.ndarray, order: int, weights: np.ndarray | None = None,
                         fix_ends: bool = True, forward: np.ndarray | None = None,
                         min_forward: float = 0.05) -> np.ndarray:
    """Control points (B, n + 1, D) of B curves through data (B, K, D) at the shared
    parameters t (K,): eq. 5 for all curves at once, one convex program (cvxpy,
    Clarabel). ``fix_ends``: the end control points are each curve's first and last
    point; else they are free too. ``weights`` (K,) ≥ 0 weight the data points (0
    leaves a point out; the curve there is the continuation of the others).
    ``forward`` (D,): every curve whose weighted data advance along it is constrained
    to run forward along it, (P_{i+1} − P_i)·f ≥ ε (module docstring), ε from that
    advance."""
    data = np.asarray(data, dtype=float)
    nb, K, D = data.shape
    t = np.asarray(t, dtype=float)
    w = np.ones(K) if weights is None else np.asarray(weights, dtype=float)
    if order < 1:
        raise NdiError(f"a Bézier order must be ≥ 1, got {order}", "use orders such as 3 … 7")
    if fix_ends and (order < 2 or K <= 2):
        return np.linspace(data[:, 0], data[:, -1], order + 1, axis=1)
    origin = data[:, :1, :].mean(axis=0)
    scale = float(max(np.max(np.abs(data - origin)), 1e-9))
    x = (data - origin) / scale
    B = bernstein(order, t)
    sw = np.sqrt(np.maximum(w, 0.0))[:, None]
    if fix_ends:
        rhs = x - B[None, :, :1] * x[:, :1, :] - B[None, :, -1:] * x[:, -1:, :]  # (B, K, D)
        A = B[:, 1:-1]
    else:
        rhs = x
        A = B
    rhs = np.transpose(rhs, (1, 0, 2)).reshape(K, nb * D)   # columns curve-major (b, a)
    X = cp.Variable((A.shape[1], nb * D))
    cons = []
    if forward is not None:
        f = normalize(np.asarray(forward, dtype=float).reshape(-1))
        if f.shape != (D,) or not np.all(np.isfinite(f)):
            raise NdiError(f"the forward direction {forward!r} does not match {D}-D data",
                           "give a direction with one component per coordinate")
        used = np.flatnonzero(w > 0)
        span = (x[:, used[-1]] - x[:, used[0]]) @ f if len(used) >= 2 else np.zeros(nb)
        eps = [_forward_margin(float(sp), order, min_forward) for sp in span]
        ok = [c for c in range(nb) if eps[c] is not None]
        if ok:
            fblock = np.zeros((nb * D, nb))
            for c in range(nb):
                fblock[c * D:(c + 1) * D, c] = f
            proj = X @ fblock                                     # (rows of A, nb): P_i·f
            if fix_ends:
                proj = cp.vstack([(x[:, 0] @ f)[None, :], proj, (x[:, -1] @ f)[None, :]])
            steps = proj[1:] - proj[:-1]
            cons = [steps[:, c] >= eps[c] for c in ok]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(cp.multiply(sw, A @ X - rhs))), cons)
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as e:  # pragma: no cover - solver failure is exceptional
        raise NdiError(f"the pass curve fit failed in the solver: {e}", "check the segment mesh") from e
    if X.value is None:
        raise NdiError(f"the pass curve fit did not solve (status {prob.status})", "check the segment mesh")
    sol = np.asarray(X.value).reshape(A.shape[1], nb, D).transpose(1, 0, 2)
    ctrl = np.concatenate([x[:, :1], sol, x[:, -1:]], axis=1) if fix_ends else sol
    return ctrl * scale + origin
