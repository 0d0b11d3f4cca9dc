"""Post-processor: plan.json → verified ABB RAPID modules and trajectory.csv.

Steps (one module each): ``robot_model`` (the registry robot's URDF, :mod:`ndi_studio.robots`, + probe tool in Pinocchio),
``targets`` (robot targets and the samples between them), ``analytic`` (closed-form
IK of the spherical wrist), ``ik`` (damped least squares and whole passes in one
configuration), ``checks`` (limits, singularities, reach, axis speed, FK),
``confdata`` (ABB cf1/cf4/cf6/cfx), ``rapid`` + ``templates/rapid`` (RAPID text),
``trajectory`` (trajectory.csv) and ``post`` (the whole stage).

Entry points: :func:`ndi_studio.postproc.post.post_process` and
:func:`ndi_studio.postproc.post.post_plan_file`.
"""
