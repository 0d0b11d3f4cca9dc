"""Small vectorised geometry helpers: quaternions (w first), frames, unique rows,
boundary edges, runs of a mask and polyline resampling.

All functions take and return numpy arrays; batches are along the first axis.
"""

from __future__ import annotations

import math

import numpy as np


def normalize(v: np.ndarray, axis: int = -1, eps: float = 1e-12) -> np.ndarray:
    """Unit vectors along ``axis``; zero vectors stay zero."""
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=axis, keepdims=True)
    return v / np.maximum(n, eps)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(…, 4) unit quaternions [w, x, y, z] → (…, 3, 3) rotation matrices."""
    q = normalize(np.asarray(q, dtype=float))
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - z * w)
    r[..., 0, 2] = 2 * (x * z + y * w)
    r[..., 1, 0] = 2 * (x * y + z * w)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - x * w)
    r[..., 2, 0] = 2 * (x * z - y * w)
    r[..., 2, 1] = 2 * (y * z + x * w)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """(…, 3, 3) rotation matrices → (…, 4) unit quaternions [w, x, y, z], w ≥ 0.

    Uses the numerically stable branch (Shepperd's method) per element.
    """
    r = np.asarray(r, dtype=float)
    shape = r.shape[:-2]
    m = r.reshape(-1, 3, 3)
    q = np.empty((len(m), 4))
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    diag = np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    case = np.where(tr > diag.max(axis=1), 3, diag.argmax(axis=1))
    # case 3: trace largest
    i = case == 3
    s = np.sqrt(np.maximum(1.0 + tr[i], 1e-300)) * 2
    q[i, 0] = 0.25 * s
    q[i, 1] = (m[i, 2, 1] - m[i, 1, 2]) / s
    q[i, 2] = (m[i, 0, 2] - m[i, 2, 0]) / s
    q[i, 3] = (m[i, 1, 0] - m[i, 0, 1]) / s
    i = case == 0
    s = np.sqrt(np.maximum(1.0 + m[i, 0, 0] - m[i, 1, 1] - m[i, 2, 2], 1e-300)) * 2
    q[i, 0] = (m[i, 2, 1] - m[i, 1, 2]) / s
    q[i, 1] = 0.25 * s
    q[i, 2] = (m[i, 0, 1] + m[i, 1, 0]) / s
    q[i, 3] = (m[i, 0, 2] + m[i, 2, 0]) / s
    i = case == 1
    s = np.sqrt(np.maximum(1.0 + m[i, 1, 1] - m[i, 0, 0] - m[i, 2, 2], 1e-300)) * 2
    q[i, 0] = (m[i, 0, 2] - m[i, 2, 0]) / s
    q[i, 1] = (m[i, 0, 1] + m[i, 1, 0]) / s
    q[i, 2] = 0.25 * s
    q[i, 3] = (m[i, 1, 2] + m[i, 2, 1]) / s
    i = case == 2
    s = np.sqrt(np.maximum(1.0 + m[i, 2, 2] - m[i, 0, 0] - m[i, 1, 1], 1e-300)) * 2
    q[i, 0] = (m[i, 1, 0] - m[i, 0, 1]) / s
    q[i, 1] = (m[i, 0, 2] + m[i, 2, 0]) / s
    q[i, 2] = (m[i, 1, 2] + m[i, 2, 1]) / s
    q[i, 3] = 0.25 * s
    q = normalize(q)
    q[q[:, 0] < 0] *= -1
    return q.reshape(shape + (4,))


def frames_from_x_z(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Right-handed frames (…, 3, 3) with z kept exactly and x made orthogonal to it.

    Columns are x, y = z × x, z. ``x`` need only be roughly perpendicular to ``z``.
    """
    z = normalize(z)
    x = np.asarray(x, dtype=float)
    x = normalize(x - np.sum(x * z, axis=-1, keepdims=True) * z)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation between unit quaternions q0 and q1 (shape (4,)) at t (M,)."""
    q0 = normalize(np.asarray(q0, dtype=float))
    q1 = normalize(np.asarray(q1, dtype=float))
    t = np.asarray(t, dtype=float)[:, None]
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        return normalize(q0 + t * (q1 - q0))
    th = np.arccos(np.clip(d, -1.0, 1.0))
    return (np.sin((1 - t) * th) * q0 + np.sin(t * th) * q1) / np.sin(th)


def unique_rows(a: np.ndarray, return_index: bool = False, return_inverse: bool = False,
                return_counts: bool = False):
    """``np.unique(a, axis=0, …)`` for a 2-D array, same results (rows in lexicographic
    order; ``index`` the first occurrence; ``inverse`` 1-D) but several times faster:
    integer rows are packed into one int64 key when their range allows, other rows are
    sorted with ``np.lexsort`` (stable). Returns the unique rows alone or a tuple, in
    np.unique's order (rows, index, inverse, counts)."""
    a = np.asarray(a)
    if a.ndim != 2:
        raise ValueError("unique_rows needs a 2-D array")
    n, k = a.shape
    if n == 0:
        empty = np.zeros(0, dtype=np.intp)
        return _rows_result(a, empty, empty, empty, return_index, return_inverse, return_counts)
    if np.issubdtype(a.dtype, np.integer):
        lo = a.min(axis=0).astype(np.int64)
        span = a.max(axis=0).astype(np.int64) - lo + 1
        if float(np.prod(span.astype(float))) < 2.0**62:
            key = np.zeros(n, dtype=np.int64)
            for c in range(k):  # column 0 most significant: lexicographic order
                key = key * span[c] + (a[:, c].astype(np.int64) - lo[c])
            _, first, inv, counts = np.unique(key, return_index=True, return_inverse=True, return_counts=True)
            return _rows_result(a[first], first, inv.reshape(-1), counts, return_index, return_inverse,
                                return_counts)
    order = np.lexsort(a.T[::-1])
    s = a[order]
    new = np.empty(n, dtype=bool)
    new[0] = True
    new[1:] = np.any(s[1:] != s[:-1], axis=1)
    first = order[new]
    inv = np.empty(n, dtype=np.intp)
    inv[order] = np.cumsum(new) - 1
    counts = np.diff(np.append(np.flatnonzero(new), n))
    return _rows_result(a[first], first, inv, counts, return_index, return_inverse, return_counts)


def _rows_result(uniq, first, inv, counts, return_index, return_inverse, return_counts):
    if not (return_index or return_inverse or return_counts):
        return uniq
    return tuple([uniq] + [x for x, f in ((first, return_index), (inv, return_inverse),
                                          (counts, return_counts)) if f])


def boundary_edges(triangles: np.ndarray) -> np.ndarray:
    """(E, 2) vertex-id pairs (smaller id first, lexicographic order) of the edges used
    by exactly one triangle; degenerate (repeated-vertex) edges are ignored."""
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    e = e[e[:, 0] != e[:, 1]]
    if len(e) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    lo, n = int(e.min()), int(e.max()) - int(e.min()) + 1
    if float(n) * float(n) >= 2.0**62:
        uniq, count = unique_rows(e, return_counts=True)
        return uniq[count == 1]
    # one int64 key per edge, sorted (lexicographic order of the pairs): an edge used
    # once differs from both its sorted neighbours (one sort, no inverse: 4× faster
    # than unique_rows on a 1.4M-triangle mesh)
    key = np.sort((e[:, 0] - lo) * n + (e[:, 1] - lo))
    single = np.ones(len(key), dtype=bool)
    same = key[1:] == key[:-1]
    single[1:] &= ~same
    single[:-1] &= ~same
    k = key[single]
    return np.stack([k // n + lo, k % n + lo], axis=1)


def true_runs(mask: np.ndarray, min_len: int = 1) -> list[tuple[int, int]]:
    """Half-open index ranges [a, b) of the runs of True in a 1-D boolean array, those
    with at least ``min_len`` elements."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool).ravel(), [False]])
    d = np.diff(m.astype(np.int8))
    return [(int(a), int(b)) for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)) if b - a >= min_len]


def resample(points: np.ndarray, step: float) -> np.ndarray:
    """A polyline (M, 3) resampled at equal arc length ≤ ``step`` (ends kept)."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    points, seg = points[keep], seg[seg > 1e-9]
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return points[:1].copy()
    n = max(2, int(math.ceil(s[-1] / step)) + 1)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, points[:, k]) for k in range(3)], axis=1)


def jsonable(x):
    """``x`` with numpy scalars and arrays made plain Python (for json.dumps)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x)
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    return x


def pca_axes(points: np.ndarray, toward, fallback=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The project's one PCA (paper Sec. III-B, eq. 1–2) with its one sign rule.

    points (N, 3) mm. Returns (origin (3,) the mean, axes (3, 3) rows v1 v2 v3 (the
    eigenvectors, orthonormal to rounding),
    eigenvalues (3,) mm², λ1 ≥ λ2 ≥ λ3 ≥ 0). v1 is the direction of largest spread,
    v3 the normal of the best-fit plane. Signs: v3 points along ``toward`` (the side
    the probe comes from, or the surface's area normal) — when v3 is nearly
    perpendicular to it (|cos| < 0.1), along ``fallback`` instead, if given; v1's first
    base component (x, then y, then z) that is not ~0 is positive; v2 = v3 × v1.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    origin = p.mean(axis=0)
    pc = p - origin
    lam, vec = np.linalg.eigh(pc.T @ pc / len(p))          # ascending
    lam = np.clip(lam[::-1], 0.0, None)
    vec = vec[:, ::-1]
    v1, v3 = vec[:, 0].copy(), vec[:, 2].copy()
    t = np.asarray(toward, dtype=float)
    s = float(v3 @ t) / (float(np.linalg.norm(t)) or 1.0)
    if abs(s) < 0.1 and fallback is not None:
        f = np.asarray(fallback, dtype=float)
        if abs(float(f @ v3)) > 1e-9 * float(np.abs(f).sum() + 1e-300):
            s = float(f @ v3)
    if abs(s) < 1e-12:
        s = float(v3[np.argmax(np.abs(v3))])
    if s < 0:
        v3 = -v3
    v1 = positive_first(v1)
    return origin, np.vstack([v1, np.cross(v3, v1), v3]), lam


def positive_first(v: np.ndarray) -> np.ndarray:
    """``v`` or ``-v``: the one whose first base component (x, y, z) not ~0 is positive."""
    for c in v:
        if abs(float(c)) > 1e-9:
            return v if c > 0 else -v
    return v


def plane_frame(n: np.ndarray) -> np.ndarray:
    """(3, 2): two unit vectors spanning the plane with normal ``n``."""
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, np.cross(n, e1)])


def z_axis_rotation(d: np.ndarray) -> np.ndarray:
    """A rotation (3×3) whose z column is the direction of ``d`` (identity for d = 0)."""
    n = float(np.linalg.norm(d))
    if n < 1e-12:
        return np.eye(3)
    z = np.asarray(d, dtype=float) / n
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])
