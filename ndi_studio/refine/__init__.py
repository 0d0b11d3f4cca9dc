"""Tool-path modifiers: the scan map, potential-field refinement, redundant-point
elimination, the coverage fill and the pass atlas they share."""
