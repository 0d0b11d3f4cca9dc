"""The one composition of the stages: a :class:`~.steps.Job` and one function per
step (``load``, ``mesh``, ``segment``, ``plan``, ``refine``, ``fit``, ``judge``,
``export``), the chain's parameters (:mod:`.chain`), the options (:mod:`.options`),
the planner registry (:mod:`.planners`) and ``ndi-studio plan`` (:mod:`.run`)."""
