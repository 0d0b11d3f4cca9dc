"""The operator's decisions in the window, kept apart from the results: corners picked
per segment (base-frame points, mm, snapped by the planner to the segment's outline),
the primary edges chosen per segment (the pair of outline edges the passes run
between: along PCA v1 or along v2, chosen from the list or by picking the two edges
in the view), and the history that undoes the last one.

Plain data: :meth:`Decisions.to_dict` / :meth:`Decisions.from_dict` are what a saved
session holds; :mod:`ndi_studio.job.steps` takes ``corners`` and ``directions`` as
they are. A decision that makes no sense (a corner on top of another, a fifth corner,
an unknown edge choice) raises :class:`~ndi_studio.errors.NdiError` and changes
nothing.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import NdiError

#: primary-edge choices: the planner's (no entry), along PCA v1 (the paper), along v2
EDGE_CHOICES = {"v1": "along PCA v1 (the long edges)", "v2": "along PCA v2 (the other pair)"}
MAX_CORNERS = 4
UNDO_DEPTH = 50


def corner_key(point) -> tuple[float, float, float]:
    p = np.asarray(point, dtype=float).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise NdiError(f"a corner needs three finite coordinates, got {point!r}")
    return (float(p[0]), float(p[1]), float(p[2]))


@dataclass
class Decisions:
    """``corners``: segment id → picked corners (mm, base frame) in pick order;
    ``directions``: segment id → "v1" | "v2" (primary edges; absent: the planner
    chooses); ``edge_picks``: segment id → the outline points picked as its primary
    edges (one while the second is awaited; two once they set ``directions``);
    ``duplicate_mm``: a pick closer than this to a corner of the same segment is
    refused as a duplicate (two picks would snap to the same outline point)."""

    corners: dict[int, list[tuple[float, float, float]]] = field(default_factory=dict)
    directions: dict[int, str] = field(default_factory=dict)
    duplicate_mm: float = 5.0
    edge_picks: dict[int, list[tuple[float, float, float]]] = field(default_factory=dict)
    history: list[tuple[str, dict, dict, dict]] = field(default_factory=list, repr=False)

    # ------------------------------------------------------------------ edits
    def _push(self, what: str) -> None:
        self.history.append((what, copy.deepcopy(self.corners), dict(self.directions),
                             copy.deepcopy(self.edge_picks)))
        del self.history[:-UNDO_DEPTH]

    def add_corner(self, segment_id: int, point) -> str:
        """Add a corner for ``segment_id``; refuses a fifth one and a duplicate."""
        sid, p = int(segment_id), corner_key(point)
        have = self.corners.get(sid, [])
        if len(have) >= MAX_CORNERS:
            raise NdiError(f"segment {sid} already has {MAX_CORNERS} corners",
                           "move or delete one (Shift + click deletes the nearest), or clear the segment's corners")
        for k, q in enumerate(have):
            d = float(np.linalg.norm(np.subtract(p, q)))
            if d < self.duplicate_mm:
                raise NdiError(f"corner at ({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) mm is {d:.1f} mm from corner {k + 1} "
                               f"of segment {sid} (less than {self.duplicate_mm:g} mm): a duplicate",
                               "pick the next corner at another end of the outline, or move corner "
                               f"{k + 1} instead")
        self._push(f"add corner {len(have) + 1} of segment {sid}")
        self.corners.setdefault(sid, []).append(p)
        return f"corner {len(self.corners[sid])} for segment {sid} at ({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) mm"

    def nearest_corner(self, point, within_mm: float) -> tuple[int, int] | None:
        """(segment id, corner index) of the picked corner nearest ``point`` within
        ``within_mm``, or None."""
        p = np.asarray(point, dtype=float).reshape(3)
        best, where = float(within_mm), None
        for sid in sorted(self.corners):
            for k, q in enumerate(self.corners[sid]):
                d = float(np.linalg.norm(p - np.asarray(q)))
                if d <= best:
                    best, where = d, (sid, k)
        return where

    def _corner(self, segment_id: int, index: int) -> tuple[int, int]:
        sid, k = int(segment_id), int(index)
        if not 0 <= k < len(self.corners.get(sid, [])):
            raise NdiError(f"segment {sid} has no corner {k + 1}", "pick the corner in the view first")
        return sid, k

    def move_corner(self, segment_id: int, index: int, point) -> str:
        sid, k = self._corner(segment_id, index)
        p = corner_key(point)
        for j, q in enumerate(self.corners[sid]):
            d = float(np.linalg.norm(np.subtract(p, q)))
            if j != k and d < self.duplicate_mm:
                raise NdiError(f"corner {k + 1} would be {d:.1f} mm from corner {j + 1} of segment {sid}: a duplicate",
                               "move it to another end of the outline")
        self._push(f"move corner {k + 1} of segment {sid}")
        self.corners[sid][k] = p
        return f"corner {k + 1} of segment {sid} moved to ({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) mm"

    def delete_corner(self, segment_id: int, index: int) -> str:
        sid, k = self._corner(segment_id, index)
        self._push(f"delete corner {k + 1} of segment {sid}")
        del self.corners[sid][k]
        if not self.corners[sid]:
            del self.corners[sid]
        return f"corner {k + 1} of segment {sid} deleted"

    def set_direction(self, segment_id: int, choice: str | None) -> str:
        """Primary edges of ``segment_id``: "v1", "v2" or None (the planner's choice)."""
        sid = int(segment_id)
        if choice not in (None, *EDGE_CHOICES):
            raise NdiError(f"unknown primary-edge choice {choice!r}", f"use one of {', '.join(EDGE_CHOICES)} or none")
        if self.directions.get(sid) == choice and sid not in self.edge_picks:
            return f"segment {sid}: primary edges unchanged"
        self._push(f"primary edges of segment {sid}")
        self.edge_picks.pop(sid, None)
        if choice is None:
            self.directions.pop(sid, None)
            return f"segment {sid}: primary edges chosen by the planner"
        self.directions[sid] = choice
        return f"segment {sid}: primary edges {EDGE_CHOICES[choice]}"

    def pick_edge(self, segment_id: int, point, resolve) -> str:
        """The operator picked an outline edge of ``segment_id`` at ``point`` (mm). The
        first pick waits for the second; the second makes the pair the segment's
        primary edges: ``resolve(points (2, 3))`` (the session's geometry, e.g.
        :func:`ndi_studio.edgefit.primary_edges.choice_from_picked_edges`) returns
        the choice ("v1" / "v2") or raises NdiError, which keeps the first pick."""
        sid, p = int(segment_id), corner_key(point)
        have = self.edge_picks.get(sid, [])
        if len(have) != 1:
            self._push(f"first primary edge of segment {sid}")
            self.edge_picks[sid] = [p]
            return (f"segment {sid}: first primary edge picked at ({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) mm; "
                    "Ctrl + click the opposite edge")
        picked = resolve(np.array([have[0], p]))
        choice = getattr(picked, "choice", picked)
        if choice not in EDGE_CHOICES:
            raise NdiError(f"unknown primary-edge choice {choice!r}")
        self._push(f"primary edges of segment {sid} (picked)")
        self.edge_picks[sid] = [have[0], p]
        self.directions[sid] = choice
        return f"segment {sid}: the passes run between the two picked edges ({EDGE_CHOICES[choice]})"

    def clear(self, segment_id: int | None = None) -> str:
        """Forget the corners of one segment (or of all)."""
        if not self.corners or (segment_id is not None and int(segment_id) not in self.corners):
            return "no corners to clear"
        self._push("clear corners")
        if segment_id is None:
            self.corners = {}
            return "all picked corners cleared"
        del self.corners[int(segment_id)]
        return f"corners of segment {segment_id} cleared"

    def undo(self) -> str | None:
        """Undo the last decision; returns what was undone, or None when nothing is left."""
        if not self.history:
            return None
        what, corners, directions, edge_picks = self.history.pop()
        self.corners, self.directions, self.edge_picks = corners, directions, edge_picks
        return what

    def forget(self) -> None:
        """Drop every decision and the history (the segments they referred to are gone)."""
        self.corners, self.directions, self.edge_picks, self.history = {}, {}, {}, []

    # ------------------------------------------------------------------ plain data
    def corner_points(self) -> np.ndarray:
        """Every picked corner, (K, 3) mm."""
        pts = [p for sid in sorted(self.corners) for p in self.corners[sid]]
        return np.asarray(pts, dtype=float).reshape(-1, 3)

    def edge_pick_points(self) -> np.ndarray:
        """Every picked primary-edge point, (K, 3) mm."""
        pts = [p for sid in sorted(self.edge_picks) for p in self.edge_picks[sid]]
        return np.asarray(pts, dtype=float).reshape(-1, 3)

    def to_dict(self) -> dict[str, Any]:
        return {"corners": {str(k): [list(p) for p in v] for k, v in sorted(self.corners.items()) if v},
                "primary_edges": {str(k): v for k, v in sorted(self.directions.items())},
                "edge_picks": {str(k): [list(p) for p in v] for k, v in sorted(self.edge_picks.items()) if v},
                "duplicate_mm": self.duplicate_mm}

    @classmethod
    def from_dict(cls, doc: dict[str, Any] | None) -> "Decisions":
        doc = doc or {}
        try:
            corners = {int(k): [corner_key(p) for p in v] for k, v in (doc.get("corners") or {}).items()}
            directions = {int(k): str(v) for k, v in (doc.get("primary_edges") or {}).items()}
            dup = float(doc.get("duplicate_mm", 5.0))
            picks = {int(k): [corner_key(p) for p in v] for k, v in (doc.get("edge_picks") or {}).items()}
        except (TypeError, ValueError, AttributeError) as e:
            raise NdiError(f"the saved operator decisions cannot be read: {e}", "save the session again") from None
        bad = sorted(set(directions.values()) - set(EDGE_CHOICES))
        if bad:
            raise NdiError(f"unknown primary-edge choice(s) {bad} in the saved decisions",
                           f"use {', '.join(EDGE_CHOICES)}")
        if any(len(v) > 2 for v in picks.values()):
            raise NdiError("the saved primary-edge picks hold more than two points for a segment", "save the session again")
        return cls(corners, directions, dup, picks)
