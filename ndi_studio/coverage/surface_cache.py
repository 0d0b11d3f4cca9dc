"""The judge's surfaces of one job, each built once (issue 31: the same part mesh was
made into a :class:`~.surface.SurfaceModel` by the refinement, again by the pass-count
choice's second refinement, and again by the robot fit and the judge: 0.5 s each on a
300,000-triangle mesh).

A :class:`SurfaceCache` keys a model by its content — the vertex and triangle arrays
and the support mask, hashed (BLAKE2b, a few milliseconds on such a mesh) — so a
caller asking for a surface it does not know was built (a single segment that is the
whole part; the refinement run twice) gets the model already made, and a changed
mesh gets a new one. A model from the cache is the one the arrays would build (it is
built from them, and not changed by its users), so plans are the same with or without it.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict

import numpy as np

from .surface import SurfaceModel


def content_key(*arrays: np.ndarray | None) -> str:
    """A digest of the arrays' dtypes, shapes and bytes (None counts as absent)."""
    h = hashlib.blake2b(digest_size=20)
    for a in arrays:
        if a is None:
            h.update(b"none;")
            continue
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape};".encode())
        h.update(memoryview(a).cast("B"))
    return h.hexdigest()


class SurfaceCache:
    """At most ``size`` SurfaceModels by content, the least recently used dropped first."""

    def __init__(self, size: int = 3):
        self.size = max(1, int(size))
        self._models: OrderedDict[str, SurfaceModel] = OrderedDict()
        self.hits = 0
        self.builds = 0

    def model(self, vertices: np.ndarray, triangles: np.ndarray, support: np.ndarray | None = None) -> SurfaceModel:
        """``SurfaceModel(vertices, triangles, support=support)``, built once per content."""
        v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        s = None if support is None else np.asarray(support, dtype=bool).reshape(-1)
        key = content_key(v, t, s)
        got = self._models.get(key)
        if got is not None:
            self._models.move_to_end(key)
            self.hits += 1
            return got
        got = SurfaceModel(v, t, support=s)
        self.builds += 1
        self._models[key] = got
        while len(self._models) > self.size:
            self._models.popitem(last=False)
        return got
