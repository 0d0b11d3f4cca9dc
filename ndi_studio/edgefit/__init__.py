"""The paper's planner: scan directions (PCA), corners, primary edges, Bézier edge fits,
passes between the edges, headlands, probe poses, pass order."""
