"""Number of passes from the curvilinear width of a segment (paper Sec. III-E).

Units and frames: mm; the mesh in the base frame; stations are positions along v1
measured from the axes' origin.

The width that sets the number of passes is measured *across* the part, over the
surface: the mesh is sliced with planes normal to the primary axis v1 (the paper's
"normal to the secondary axis" is a slip, see ``shared/paper/README.md``) and the
lengths of the intersection segments are summed at each station. N_pass =
ceil(max width / w). The projected width (extent of the slice along v2) is reported
too, to show the difference on curved parts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class WidthProfile:
    """stations (K,) along v1, mm; width (K,) curvilinear width, mm; projected (K,)
    extent along v2, mm."""

    stations: np.ndarray
    width: np.ndarray
    projected: np.ndarray

    @property
    def max_width(self) -> float:
        return float(self.width.max()) if len(self.width) else 0.0

    @property
    def argmax_station(self) -> float:
        return float(self.stations[int(np.argmax(self.width))]) if len(self.width) else 0.0


def slice_widths(vertices: np.ndarray, triangles: np.ndarray, origin: np.ndarray, v1: np.ndarray,
                 v2: np.ndarray, station_mm: float = 2.0) -> WidthProfile:
    """Curvilinear and projected widths of the mesh on planes normal to v1.

    Every triangle straddling a station plane contributes the segment where the plane
    cuts it; vertices exactly on a plane count as being on its negative side, so each
    cut triangle has exactly two crossing edges. Vectorised over (triangle, station)
    pairs.
    """
    v = np.asarray(vertices, dtype=float)
    t = np.asarray(triangles, dtype=np.int64)
    u = (v - origin) @ v1            # vertex positions along v1
    lo, hi = float(u.min()), float(u.max())
    span = hi - lo
    if span <= 0:
        return WidthProfile(np.zeros(0), np.zeros(0), np.zeros(0))
    k = max(2, int(math.ceil(span / station_mm)) + 1)
    eps = min(1e-3 * span, 0.05 * station_mm)
    stations = np.linspace(lo + eps, hi - eps, k)
    ut = u[t]                         # (T, 3)
    tmin, tmax = ut.min(axis=1), ut.max(axis=1)
    first = np.searchsorted(stations, tmin, side="left")    # first station ≥ tmin
    last = np.searchsorted(stations, tmax, side="left")     # stations < tmax
    cnt = np.maximum(last - first, 0)
    tri = np.repeat(np.arange(len(t)), cnt)
    st = np.repeat(first, cnt) + (np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt))
    width = np.zeros(k)
    proj_lo = np.full(k, np.inf)
    proj_hi = np.full(k, -np.inf)
    if len(tri):
        d = ut[tri] - stations[st, None]      # (P, 3) signed distance to the plane
        pos = d > 0
        P = v[t[tri]]                          # (P, 3, 3)
        pts = []
        for a, b in ((0, 1), (1, 2), (2, 0)):
            cross = pos[:, a] != pos[:, b]
            da, db = d[:, a], d[:, b]
            s = np.where(cross, da / np.where(cross, da - db, 1.0), 0.0)
            pts.append((P[:, a] + s[:, None] * (P[:, b] - P[:, a]), cross))
        # exactly two of the three edges cross; take them in edge order
        c = np.stack([p[1] for p in pts], axis=1)           # (P, 3)
        X = np.stack([p[0] for p in pts], axis=1)           # (P, 3, 3)
        ok = c.sum(axis=1) == 2
        first_e = np.argmax(c, axis=1)
        second_e = 2 - np.argmax(c[:, ::-1], axis=1)
        rows = np.arange(len(c))
        A, B = X[rows, first_e], X[rows, second_e]
        seg = np.where(ok, np.linalg.norm(B - A, axis=1), 0.0)
        width = np.bincount(st, weights=seg, minlength=k)
        pa, pb = (A - origin) @ v2, (B - origin) @ v2
        np.minimum.at(proj_lo, st[ok], np.minimum(pa, pb)[ok])
        np.maximum.at(proj_hi, st[ok], np.maximum(pa, pb)[ok])
    projected = np.where(np.isfinite(proj_lo), proj_hi - proj_lo, 0.0)
    return WidthProfile(stations, width, projected)


#: a segment whose widest station needs n passes but is at most this many w wider than
#: n − 1 passes cover is also planned with n − 1 (the fill closes the slivers where it
#: is wider); the refinement keeps the faster at equal coverage (:mod:`~ndi_studio.
#: refine.pass_choice`)
FEWER_SLACK = 0.5


def fewer_pass_count(width_mm: float, scan_width: float, slack: float = FEWER_SLACK) -> int | None:
    """The pass count one below :func:`pass_count` worth trying — when the widest
    station exceeds (n − 1)·w by at most ``slack``·w — else None. A part a hair wider
    than a whole number of w needs the extra pass only over its widest stretch; the
    rest of its length then pays for overlap the shape does not force."""
    n = pass_count(width_mm, scan_width)
    if n < 2 or width_mm / scan_width - (n - 1) > slack:
        return None
    return n - 1


def pass_count(width_mm: float, scan_width: float) -> int:
    """N_pass = ceil(width / w), at least 1 (a width within 1e-9 of a multiple of w
    does not round up)."""
    if scan_width <= 0:
        raise ValueError("scan width must be positive")
    return max(1, int(math.ceil(width_mm / scan_width - 1e-9)))
