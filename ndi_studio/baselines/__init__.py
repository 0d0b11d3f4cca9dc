"""The baseline planners the paper compares against: raster and edge propagation."""
