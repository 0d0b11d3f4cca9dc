"""The one colour palette (RGB in [0, 1]) of the scan map picture and the window.

The scan map's classes (the coverage model's figures): red never inspected, green
inspected by exactly one pass, blue by several; pass lines dark, transit lines grey,
skipped (redundant) points orange. The window adds its own layers' colours here too,
so a class has one colour wherever it is drawn.
"""

from __future__ import annotations

import numpy as np

GREEN = (0.16, 0.66, 0.27)
BLUE = (0.16, 0.38, 0.86)
RED = (0.86, 0.13, 0.13)
ORANGE = (1.0, 0.55, 0.0)
SCAN_LINE = (0.08, 0.08, 0.08)
TRANSIT_LINE = (0.55, 0.55, 0.55)
SKIP_POINT = ORANGE
PASS_POINT = (0.10, 0.10, 0.10)
CORNER_POINT = (0.85, 0.0, 0.85)
EDGE_PICK = (0.0, 0.75, 0.85)           # the outline points picked as primary edges
PLANNER_CORNER = (1.0, 0.85, 0.0)      # the corners the planner used (detected or given)
EDGE_CURVE = (0.95, 0.40, 0.0)         # the fitted Bézier primary edges E1, E2
CONTROL_POLYGON = (0.55, 0.25, 0.65)   # their control points and polygons
SEGMENT_COLORS = ((0.27, 0.51, 0.71), (0.87, 0.56, 0.20), (0.35, 0.63, 0.35), (0.62, 0.42, 0.70),
                  (0.76, 0.38, 0.38), (0.36, 0.66, 0.70), (0.74, 0.70, 0.30), (0.55, 0.45, 0.35))
FAILED_COLOR = (0.55, 0.55, 0.55)
MESH_COLOR = (0.72, 0.74, 0.77)
SCAN_COLOR = (0.30, 0.35, 0.42)


def triangle_colors(pass_count: np.ndarray) -> np.ndarray:
    """(T, 3) RGB in [0, 1]: red never, green exactly one pass, blue several."""
    c = np.empty((len(pass_count), 3))
    c[:] = RED
    c[pass_count == 1] = GREEN
    c[pass_count >= 2] = BLUE
    return c
