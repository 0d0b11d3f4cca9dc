"""Selection of candidate passes by mixed-integer programming, with a certificate
(issue 39, step 2): :func:`~ndi_studio.refine.selection.selector.select_passes`.

Modules: :mod:`.atoms` (triangles grouped by the moves that inspect them),
:mod:`.crossings` (moves that cross in the segment's scan plane), :mod:`.problem`
(the problem as plain data and the time of a selection), :mod:`.milp` (the model
and the HiGHS solve), :mod:`.selector` (the phases, the certificate, the passes).
Units: s, mm, mm²; frame: the robot base frame.
"""

from .problem import SelectionParams, SelectionProblem, pattern_time
from .selector import CERTIFICATE_KEYS, Selection, select_moves, select_passes

__all__ = ["CERTIFICATE_KEYS", "Selection", "SelectionParams", "SelectionProblem", "pattern_time",
           "select_moves", "select_passes"]
