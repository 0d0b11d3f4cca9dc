"""Part mesh in, segments out: the Morse-style decomposition, notch cuts at reflex
corners, the planner's preconditions and the segment files."""
