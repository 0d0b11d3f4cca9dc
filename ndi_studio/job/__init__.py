"""The one composition of the stages: the plan job and the planner registry."""
