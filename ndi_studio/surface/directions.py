"""Scan directions of a segment by PCA of its vertices (paper Sec. III-B, eq. 1–2).

Units and frames: vertices in mm in the robot base frame. The result is an
orthonormal, right-handed basis: v1 the primary (scan) direction, v2 the secondary
(index) direction, v3 the tertiary direction, the segment's overall normal.

Eq. 1–2: P̄ = P − mean(P), C = P̄ᵀ P̄ / N; the eigenvectors of C sorted by eigenvalue
λ1 ≥ λ2 ≥ λ3 ≥ 0 (C is only positive *semi*-definite: a flat part has λ3 ≈ 0, which
is normal). Signs are made deterministic:

- v3 points out of the part towards the probe: segments face up, so v3 · up > 0
  (``up`` is base +z unless told otherwise); if v3 is nearly horizontal, the
  area-weighted mesh normal decides, then base +x.
- v1 points along base +x (v1 · x > 0; then +y, then +z if v1 ⟂ x). When λ1 and λ2
  are too close for PCA to tell the in-plane directions apart (a square or round
  outline), v1 is base +x projected onto the plane ⟂ v3 — "along +x when ambiguous".
- v2 = v3 × v1, so (v1, v2, v3) is right-handed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import NdiError
from ..geometry import pca_axes, positive_first


@dataclass(frozen=True)
class ScanAxes:
    """origin (3,) the vertex mean, mm; v1, v2, v3 (3,) unit; eigenvalues (3,) mm²,
    descending; in_plane_ambiguous: λ1 ≈ λ2 so v1 was set to base +x."""

    origin: np.ndarray
    v1: np.ndarray
    v2: np.ndarray
    v3: np.ndarray
    eigenvalues: np.ndarray
    in_plane_ambiguous: bool = False

    @property
    def matrix(self) -> np.ndarray:
        """(3, 3) with rows v1, v2, v3: local = matrix @ (p − origin)."""
        return np.stack([self.v1, self.v2, self.v3])

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) coordinates (along v1, v2, v3) relative to ``origin``, mm."""
        return (np.asarray(points, dtype=float) - self.origin) @ self.matrix.T

    def project(self, points: np.ndarray) -> np.ndarray:
        """Eq. 3: (N, 2) coordinates on the (v1, v2) plane, mm (centred)."""
        return self.to_local(points)[:, :2]

    def to_dict(self) -> dict:
        return {
            "origin": self.origin.tolist(),
            "v1": self.v1.tolist(),
            "v2": self.v2.tolist(),
            "v3": self.v3.tolist(),
            "eigenvalues": self.eigenvalues.tolist(),
            "in_plane_ambiguous": bool(self.in_plane_ambiguous),
        }

    @classmethod
    def from_dict(cls, d: dict) -> "ScanAxes | None":
        """The axes :meth:`to_dict` wrote (a plan's ``diagnostics.axes``); None when the
        entry is missing or not three finite orthonormal directions."""
        try:
            vals = [np.asarray(d[k], dtype=float).reshape(3) for k in ("origin", "v1", "v2", "v3", "eigenvalues")]
        except (KeyError, TypeError, ValueError):
            return None
        m = np.stack(vals[1:4])
        if not all(np.isfinite(v).all() for v in vals) or not np.allclose(m @ m.T, np.eye(3), atol=1e-6):
            return None
        return cls(*vals, bool(d.get("in_plane_ambiguous", False)))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def scan_axes(vertices: np.ndarray, triangles: np.ndarray | None = None, *,
              up: tuple[float, float, float] = (0.0, 0.0, 1.0),
              isotropy_tol: float = 0.05) -> ScanAxes:
    """PCA scan directions of a segment (eq. 1–2) with deterministic signs.

    vertices (N, 3) mm; triangles (T, 3) optional, only used to orient v3 when it is
    nearly horizontal; up: the side the probe comes from; isotropy_tol: relative gap
    (λ1 − λ2) / λ1 below which the in-plane directions count as ambiguous.
    """
    p = np.asarray(vertices, dtype=float).reshape(-1, 3)
    if len(p) < 3 or not np.all(np.isfinite(p)):
        raise NdiError("a segment needs at least three finite vertices to find its scan directions",
                       "check the segment mesh (empty or NaN coordinates)")
    n_sum = None
    if triangles is not None and len(triangles):
        t = np.asarray(triangles, dtype=np.int64)
        n_sum = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]).sum(axis=0)
    # eq. 1-2, v3 out of the part towards the probe (the area normal when v3 is
    # nearly horizontal), v1 signed along the base axes: the one PCA
    origin, axes, lam = pca_axes(p, up, fallback=n_sum)
    if lam[1] <= 1e-12 * max(lam[0], 1e-300):
        raise NdiError("the segment's vertices are collinear; it has no surface to inspect",
                       "check the segment mesh")
    v1, v3 = positive_first(_unit(axes[0] - (axes[0] @ axes[2]) * axes[2])), axes[2]

    # v1: along base +x when ambiguous
    ambiguous = (lam[0] - lam[1]) <= isotropy_tol * lam[0]
    if ambiguous:
        for e in np.eye(3):
            cand = e - (e @ v3) * v3
            if np.linalg.norm(cand) > 1e-6:
                v1 = _unit(cand)
                break
    v2 = np.cross(v3, v1)
    return ScanAxes(origin, v1, _unit(v2), v3, lam, bool(ambiguous))


def turned(axes: ScanAxes) -> ScanAxes:
    """The same frame with the in-plane directions swapped: v1' = ±v2 (signed along base
    +x, then +y, then +z, as :func:`scan_axes` signs v1), v2' = v3 × v1'."""
    v1 = positive_first(axes.v2.copy())
    v2 = _unit(np.cross(axes.v3, v1))
    return ScanAxes(axes.origin, v1, v2, axes.v3, axes.eigenvalues, axes.in_plane_ambiguous)
