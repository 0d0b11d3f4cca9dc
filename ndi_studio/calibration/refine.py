"""Hand-eye refinement: both unknown transforms fitted to every detected corner.

The closed-form AX = XB solvers (:mod:`.hand_eye`) only see the views' PnP board
poses. Here the two unknowns of the cell are fitted to the pixels themselves, with
scipy's ``least_squares`` and a robust (soft-L1) loss:

- eye-to-hand: ``X`` = T_base_camera and ``Y`` = T_flange_board; a corner ``p`` of the
  board is seen at ``project(X⁻¹ · T_base_flange · Y · p)``;
- eye-in-hand: ``X`` = T_flange_camera and ``Y`` = T_base_board; it is seen at
  ``project(X⁻¹ · T_base_flange⁻¹ · Y · p)``.

Each transform is six numbers (rotation vector, rad; translation, mm). The result
carries the RMS reprojection error per view and overall (px), the covariance of
small motions of the camera (in its own frame) and of the board (about its centre),
from the Jacobian at the solution scaled by the residual variance, with the standard
deviations of the camera's place (mm, degrees) and the pairs of those motions whose
correlation is high (poses that were not varied enough), and per view the difference
between its own PnP board pose and the one the calibrated chain predicts (mm, deg).

That covariance takes every corner's miss as independent. A recorded robot pose that
is off moves all the corners of its view together, so it understates the uncertainty
when the poses, not the pixels, dominate the misses: on simulated 16-view sets with
0.5 mm / 0.03° pose noise the error of a point at the working distance was 4.3–5.7 times
its σ (RMS over 12 and 40 sets). :func:`view_clustered_covariance` is the sandwich
estimate clustered by view, with the jackknife correction (CR3): 0.96–1.23 times its
σ on the same sets (with pixel noise only: 0.85, the independent one 0.91). The larger
of the two is what the verdict judges.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.optimize import least_squares

from .camera import Camera
from .hand_eye import invert

#: correlations above this between two of the twelve parameters are reported
HIGH_CORRELATION = 0.95
#: the twelve directions of the covariance: small turns (r) and moves (t) of the
#: camera in its own frame and of the board about its centre in its own frame
PARAM_NAMES = ("camera rx", "camera ry", "camera rz", "camera tx", "camera ty", "camera tz",
               "board rx", "board ry", "board rz", "board tx", "board ty", "board tz")


@dataclass
class Observation:
    """One view: the flange pose the controller reported (4×4, mm), the board's corner
    points in the board frame (K, 3) mm and where they were detected (K, 2) px."""

    name: str
    T_base_flange: np.ndarray
    board_points: np.ndarray
    pixels: np.ndarray


@dataclass
class Refined:
    """The fitted chain and its figures (see the module docstring)."""

    X: np.ndarray
    Y: np.ndarray
    rms_px: float
    view_rms_px: list[float]
    initial_rms_px: float
    converged: bool
    message: str
    std_mm: float
    std_deg: float
    std_y_mm: float
    correlations: list[tuple[str, str, float]] = field(default_factory=list)
    cost_per_observation: tuple[float, float] = (0.0, 0.0)
    #: the 12×12 covariance (PARAM_NAMES order; rad², mm²) with every corner independent
    cov: np.ndarray | None = None
    #: the same, clustered by view (:func:`view_clustered_covariance`)
    cov_views: np.ndarray | None = None


def to_vec(T: np.ndarray) -> np.ndarray:
    """4×4 → (rotation vector rad, translation mm)."""
    return np.r_[cv2.Rodrigues(np.ascontiguousarray(T[:3, :3]))[0].ravel(), T[:3, 3]]


def from_vec(v: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(v[:3], dtype=float).reshape(3, 1))[0]
    T[:3, 3] = v[3:6]
    return T


def camera_board(mode: str, X: np.ndarray, Y: np.ndarray, T_base_flange: np.ndarray) -> np.ndarray:
    """T_camera_board the chain predicts for a view (4×4, mm)."""
    robot = T_base_flange if mode == "eye_to_hand" else invert(T_base_flange)
    return invert(X) @ robot @ Y


@dataclass
class _Packed:
    """All views' corners in one set of arrays (for the vectorised residuals)."""

    robot: np.ndarray      # (V, 4, 4) T_base_flange or its inverse, as the mode needs
    view: np.ndarray       # (M,) view index of each corner
    points: np.ndarray     # (M, 3) board frame, mm
    pixels: np.ndarray     # (M, 2)
    splits: np.ndarray     # where each view's corners end


def _pack(mode: str, obs: list[Observation]) -> _Packed:
    robot = np.array([o.T_base_flange if mode == "eye_to_hand" else invert(o.T_base_flange) for o in obs])
    n = [len(o.pixels) for o in obs]
    return _Packed(robot, np.repeat(np.arange(len(obs)), n), np.concatenate([o.board_points for o in obs]),
                   np.concatenate([o.pixels for o in obs]), np.cumsum(n)[:-1])


def project(camera: Camera, pc: np.ndarray) -> np.ndarray:
    """(N, 3) camera-frame points → (N, 2) pixels: OpenCV's pinhole model with its
    k1, k2, p1, p2, k3 distortion (longer coefficient lists: OpenCV itself)."""
    dist = np.asarray(camera.dist, dtype=float)
    if len(dist) > 5:
        proj, _ = cv2.projectPoints(pc, np.zeros(3), np.zeros(3), camera.matrix(), dist)
        return proj.reshape(-1, 2)
    k1, k2, p1, p2, k3 = np.r_[dist, np.zeros(5 - len(dist))]
    z = pc[:, 2]
    x, y = pc[:, 0] / z, pc[:, 1] / z
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.column_stack([camera.fx * xd + camera.cx, camera.fy * yd + camera.cy])


def _residuals(pk: _Packed, X: np.ndarray, Y: np.ndarray, camera: Camera, scale: float = 1.0) -> np.ndarray:
    T = invert(X)[None] @ pk.robot @ Y[None]                        # (V, 4, 4) T_camera_board
    R, t = T[pk.view, :3, :3], T[pk.view, :3, 3]
    pc = np.einsum("mij,mj->mi", R, scale * pk.points) + t
    return project(camera, pc) - pk.pixels


def reprojections(mode: str, X: np.ndarray, Y: np.ndarray, obs: list[Observation],
                  camera: Camera) -> list[np.ndarray]:
    """Per view (K, 2) pixel residuals (projected − detected) of the chain X, Y."""
    if not obs:
        return []
    pk = _pack(mode, obs)
    return np.split(_residuals(pk, X, Y, camera), pk.splits)


def _rms(res: list[np.ndarray]) -> float:
    r = np.concatenate(res) if res else np.zeros((0, 2))
    return float(np.sqrt(np.mean(np.sum(r * r, axis=1)))) if len(r) else 0.0


def scaled(obs: list[Observation], s: float) -> list[Observation]:
    """The observations with the board's points scaled by ``s`` (a wrong square size)."""
    return [Observation(o.name, o.T_base_flange, o.board_points * s, o.pixels) for o in obs]


def board_scale(mode: str, X0: np.ndarray, Y0: np.ndarray, obs: list[Observation], camera: Camera) -> tuple[float, float]:
    """(s, RMS px) of the fit that also scales the board by s: far from 1 with a much
    smaller error, the board's square size is wrong by that factor."""

    pk = _pack(mode, obs)

    def fun(p):
        return _residuals(pk, from_vec(p[:6]), from_vec(p[6:12]), camera, p[12]).ravel()

    sol = least_squares(fun, np.r_[to_vec(X0), to_vec(Y0), 1.0], method="trf", loss="soft_l1", f_scale=1.0,
                        x_scale="jac", max_nfev=200)
    return float(sol.x[12]), _rms([sol.fun.reshape(-1, 2)])


def refine(mode: str, X0: np.ndarray, Y0: np.ndarray, obs: list[Observation], camera: Camera,
           loss_scale_px: float = 1.0) -> Refined:
    """Fit X, Y from the start X0, Y0 (see the module docstring)."""

    pk = _pack(mode, obs)

    def fun(p):
        return _residuals(pk, from_vec(p[:6]), from_vec(p[6:]), camera).ravel()

    p0 = np.r_[to_vec(X0), to_vec(Y0)]
    r0 = fun(p0)
    if not np.isfinite(r0).all():
        r0 = np.full_like(r0, 1e6)
    sol = least_squares(fun, p0, method="trf", loss="soft_l1", f_scale=loss_scale_px, x_scale="jac",
                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200)
    X, Y = from_vec(sol.x[:6]), from_vec(sol.x[6:])
    res = reprojections(mode, X, Y, obs, camera)
    m, n = 2 * sum(len(o.pixels) for o in obs), 12
    J = _local_jacobian(pk, X, Y, camera, obs)
    r = np.concatenate(res).ravel()
    sigma2 = float(np.sum(r ** 2) / max(m - n, 1))
    try:
        cov = np.linalg.inv(J.T @ J) * sigma2
        cov_views = view_clustered_covariance(J, r, np.repeat(pk.view, 2))
    except np.linalg.LinAlgError:
        cov = cov_views = np.full((n, n), np.inf)
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    corr = []
    if np.isfinite(cov).all():
        d = np.where(sd > 0, sd, 1.0)
        C = cov / np.outer(d, d)
        for i in range(n):
            for j in range(i + 1, n):
                if abs(C[i, j]) > HIGH_CORRELATION:
                    corr.append((PARAM_NAMES[i], PARAM_NAMES[j], round(float(C[i, j]), 3)))
    std_mm = float(np.sqrt(np.sum(sd[3:6] ** 2))) if np.isfinite(sd).all() else float("inf")
    std_deg = float(np.degrees(np.sqrt(np.sum(sd[0:3] ** 2)))) if np.isfinite(sd).all() else float("inf")
    std_y = float(np.sqrt(np.sum(sd[9:12] ** 2))) if np.isfinite(sd).all() else float("inf")
    per_obs = (float(np.sum(r0 ** 2) / max(m, 1)), float(np.sum(np.concatenate(res) ** 2) / max(m, 1)))
    return Refined(X, Y, _rms(res), [_rms([r]) for r in res], _rms([r0.reshape(-1, 2)]),
                   bool(sol.success), str(sol.message), std_mm, std_deg, std_y, corr, per_obs, cov, cov_views)


def view_clustered_covariance(J: np.ndarray, r: np.ndarray, group: np.ndarray) -> np.ndarray:
    """The parameters' covariance (J's units: rad², mm²) from the Jacobian ``J`` (m, n)
    and the residuals ``r`` (m,) px at the solution, with the residuals of one view
    (``group``: view index of each row) free to be correlated: the sandwich
    A (Σ_g J_gᵀ ũ_g ũ_gᵀ J_g) A · (G − 1)/G with A = (JᵀJ)⁻¹ and ũ_g = (I − J_g A J_gᵀ)⁻¹ r_g,
    each view's residuals as the fit without it would leave them (the jackknife, CR3).
    With no more views than parameters a view's leverage can reach 1: the residuals are
    taken as they are, scaled by G/(G − 1) (CR1). Its rank is at most the number of
    views, so with few views it misses directions: the verdict takes the larger of it
    and the plain covariance."""
    A = np.linalg.inv(J.T @ J)
    views = np.unique(group)
    G, n = len(views), J.shape[1]
    if G < 2:
        return np.full((n, n), np.inf)
    meat = np.zeros((n, n))
    for g in views:                                   # one small solve per view
        rows = group == g
        Jg = J[rows]
        if G > n:
            u = np.linalg.lstsq(np.eye(len(Jg)) - Jg @ A @ Jg.T, r[rows], rcond=None)[0]
        else:
            u = r[rows]
        s = Jg.T @ u
        meat += np.outer(s, s)
    return A @ meat @ A * ((G - 1) / G if G > n else G / (G - 1))


def _local_jacobian(pk: _Packed, X: np.ndarray, Y: np.ndarray, camera: Camera, obs: list[Observation],
                    h: float = 1e-6) -> np.ndarray:
    """(2M, 12) Jacobian of the residuals with respect to small motions of the camera in
    its own frame and of the board about its centre, in its own frame (rotation rad,
    translation mm): the frame in which the covariance says what was not varied, free
    of the lever arm of the base origin."""
    centre = np.eye(4)
    centre[:3, 3] = np.mean(np.concatenate([o.board_points for o in obs]), axis=0)
    r0 = _residuals(pk, X, Y, camera).ravel()
    J = np.empty((len(r0), 12))
    for k in range(12):
        d = np.zeros(6)
        d[k % 6] = h
        D = from_vec(d)
        Xk, Yk = (X @ D, Y) if k < 6 else (X, Y @ centre @ D @ invert(centre))
        J[:, k] = (_residuals(pk, Xk, Yk, camera).ravel() - r0) / h
    return J


def chain_differences(mode: str, X: np.ndarray, Y: np.ndarray, T_base_flange: list[np.ndarray],
                      T_camera_board: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per view: how far its own PnP board pose lies from the calibrated chain's
    prediction, (translation mm, rotation degrees)."""
    mm, deg = [], []
    for Tbf, Tcb in zip(T_base_flange, T_camera_board):
        D = invert(camera_board(mode, X, Y, Tbf)) @ Tcb
        mm.append(float(np.linalg.norm(D[:3, 3])))
        deg.append(float(np.degrees(np.arccos(np.clip((np.trace(D[:3, :3]) - 1) / 2, -1.0, 1.0)))))
    return np.array(mm), np.array(deg)


def mean_transform(Ts: list[np.ndarray]) -> np.ndarray:
    """The mean of rigid transforms: mean translation, the rotation nearest the mean
    rotation matrix (SVD projection)."""
    R = np.mean([T[:3, :3] for T in Ts], axis=0)
    U, _, Vt = np.linalg.svd(R)
    Rm = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = Rm, np.mean([T[:3, 3] for T in Ts], axis=0)
    return out
