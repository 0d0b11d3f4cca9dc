"""Post-processor: plan.json → verified ABB RAPID modules and trajectory.csv, and the
robot-aware stages of planning.

The stage (one module each): ``targets`` (robot targets and the samples between
them), ``post`` (the whole stage: every target solved and checked on the cell's robot
— :mod:`ndi_studio.robots` holds the arm, its IK, checks and confdata), ``rapid`` +
``templates/rapid`` (RAPID text), ``trajectory`` (trajectory.csv). The collision
check: ``obstacles`` (the cell from the scan), ``collision`` (the coal model and
distances), ``transits`` (every motion, lifts over obstacles), ``cell_check`` (the
glue and the report). Robot-aware planning: ``robot_fit`` (a pass run another way,
else cut), ``placement`` (a move or setups), ``reachability`` (where the part lies).

Entry points: :func:`ndi_studio.postproc.post.post_process` and
:func:`ndi_studio.postproc.post.post_plan_file`.
"""
