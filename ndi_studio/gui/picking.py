"""What the operator picks and decides in the 3-D view, as the window's session does
it (a mixin of :class:`~.session.Session`): corners and primary edges per segment
applied to the session's :class:`~.decisions.Decisions`, noted in the log and undone,
and the ray cast that finds what was picked. Points mm, robot base frame.
"""

from __future__ import annotations

import numpy as np

from ..errors import NdiError
from .layers import SegmentPicker


class OperatorPicks:
    """The operator's picks and decisions of a session (reads and writes its
    ``decisions``, ``segments``, ``view_version`` and ``_raycaster``; notes in its log)."""

    @property
    def corners(self) -> dict[int, list[tuple[float, float, float]]]:
        """Picked corners per segment id (the decisions'), mm, base frame."""
        return self.decisions.corners

    def decide(self, action: str, *args) -> str:
        """Apply one operator decision — a method of :class:`~.decisions.Decisions`
        ("add_corner", "move_corner", "delete_corner", "set_direction", "pick_edge",
        "clear" or "undo") — note it in the log and mark the view changed. NdiError (a
        duplicate, a fifth corner, two neighbouring edges picked …) changes nothing."""
        if action not in ("add_corner", "move_corner", "delete_corner", "set_direction", "pick_edge", "clear",
                          "undo"):
            raise NdiError(f"unknown decision {action!r}")
        if action in ("add_corner", "set_direction", "pick_edge") and \
                int(args[0]) not in {int(s.id) for s in self.segments}:
            raise NdiError(f"there is no segment {args[0]}", "segment the mesh first and pick on a segment")
        if action == "pick_edge":
            args = (*args, self._edge_resolver(int(args[0])))
        text = getattr(self.decisions, action)(*args)
        if action == "undo":
            text = f"undone: {text}" if text else "nothing to undo"
        self.view_version += 1
        self._bump("corners")
        self.note("plan", "info", text + ("; plan the segment to use it" if action != "undo" else ""))
        return text

    def _edge_resolver(self, segment_id: int):
        """The geometry that reads two picked outline points of a segment as its
        primary edges (:func:`ndi_studio.edgefit.primary_edges.choice_from_picked_edges`)."""
        from ..job.planners import edges_from_picks

        seg = next(s for s in self.segments if int(s.id) == segment_id)
        return lambda points: edges_from_picks(seg.mesh, points)

    def add_corner(self, segment_id: int, point) -> None:
        """Add an operator corner (base-frame point near the segment's outline) for the
        next planning of that segment; the planner snaps it to the boundary."""
        self.decide("add_corner", segment_id, point)

    def clear_corners(self, segment_id: int | None = None) -> None:
        self.decide("clear", segment_id)

    def pick(self, origin, direction) -> tuple[int, np.ndarray] | None:
        """Cast one ray (base frame, mm) at the segments; (segment id, hit point) or None."""
        if not self.segments:
            return None
        if self._raycaster is None:
            self._raycaster = SegmentPicker(self.segments)
        return self._raycaster.cast(origin, direction)
