"""The job's plan modifiers: the ``refine`` step (the tool-path modifiers of
:mod:`ndi_studio.refine.chain`, the choice between a segment's two pass counts, the
route) and the ``fit`` step (the robot fit in the cell, the refill of what it cut, the
fit again in run order). Each reads the plan the earlier steps left in the
:class:`~.steps.Job` and writes its own fields (:mod:`.pipeline` says which). Units
mm, robot base frame.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import NdiError
from ..types import Plan
from .steps import Job, measure_reachability, surface, with_fallback


# ------------------------------------------------------------------------------ refine
def refine_api():
    """(refine_plan, RefineParams) of the refinement (ImportError when a build lacks it)."""
    from ..refine.chain import RefineParams, refine_plan

    return refine_plan, RefineParams


def refine(job: Job) -> Job:
    """The tool-path modifiers on the well-posed segments' plan — potential field,
    redundancy elimination, coverage fill, each switched by the options — the
    fallback's segments following unrefined. Filled data gaps are not stood on."""
    from ..refine.chain import RefineParams, refine_plan

    if job.planned is None and job.fallback is None:
        raise NdiError("plan first (Plan step)")
    o = job.options
    if job.planned is not None:
        t = time.perf_counter()
        meshes = {int(s.id): s.mesh for s in job.segments if s.ok}
        unmeasured = job.part.mesh_report.repair.unmeasured_centroids if job.part is not None else None
        params = RefineParams(refine=o.refine, redundancy=o.redundancy, fill=o.fill)
        fewer = _refine_fewer_meanwhile(job, meshes, params, unmeasured)
        refined, report = refine_plan(job.planned, meshes, job.probe, params, unmeasured, job.surfaces)
        job.seconds.update({f"refine_{k}_s": v for k, v in report.seconds.items()})
        choices = []
        if job.planned_fewer is not None:
            refined, report, choices = _choose_pass_counts(job, refined, report, meshes, params, unmeasured,
                                                           fewer.result() if fewer is not None else None)
        job.seconds["refine_s"] = time.perf_counter() - t
        job.refine_report = report.to_dict()
        if choices:
            job.refine_report["pass_counts"] = [c.to_dict() for c in choices]
        job.plan = job.refined = _routed(job, with_fallback(refined, job.fallback))
    return job


def _refine_fewer_meanwhile(job: Job, meshes, params, unmeasured):
    """The refinement of the plan with one pass fewer (:func:`_fewer_passes`) sent to a
    worker process, to run while this one refines the plan (None without workers or
    without that plan)."""
    pool = job.workers.pool() if job.planned_fewer is not None and job.workers is not None else None
    if pool is None:
        return None
    from ..refine.chain import refine_plan_task
    from ..surface.topology import mesh_arrays

    arrays = {int(s.id): mesh_arrays(meshes[int(s.id)]) for s in job.planned_fewer.segments}
    return pool.submit(refine_plan_task, job.planned_fewer, arrays, job.probe, params, unmeasured)


def _choose_pass_counts(job: Job, refined: Plan, report, meshes, params, unmeasured, fewer=None):
    """Per segment the faster of its two pass counts at equal coverage (:mod:`ndi_studio.
    refine.pass_choice`); the choice also in each such segment's ``pass_count_choice``.
    ``fewer``: the one-pass-fewer plan's refinement, if a worker made it."""
    from ..refine.chain import refine_plan, union_surface
    from ..refine.pass_choice import choose_pass_counts

    t = time.perf_counter()
    ids = [int(s.id) for s in refined.segments]
    model, owner = union_surface([meshes[i] for i in ids], unmeasured, job.surfaces)
    own = {i: owner == k for k, i in enumerate(ids)}
    kept, kept_report, choices = choose_pass_counts(
        job.planned, refined, job.planned_fewer,
        lambda p: refine_plan(p, meshes, job.probe, params, unmeasured, job.surfaces), model, own, job.cell.speeds,
        job.fewer_widest, fewer)
    by_id = {c.segment: c.to_dict() for c in choices}
    for seg in kept.segments:
        if int(seg.id) in by_id:
            seg.diagnostics = dict(seg.diagnostics, pass_count_choice=by_id[int(seg.id)])
    job.seconds["pass_count_choice_s"] = time.perf_counter() - t
    return kept, kept_report if kept_report is not None else report, choices


def _routed(job: Job, plan: Plan) -> Plan:
    """The plan in the run order with the shortest transits (:mod:`ndi_studio.refine.
    route`); the transit before and after in ``refine_report.route`` (mm)."""
    from ..surface.ordering import transit_length
    from ..refine.route import route_plan

    t = time.perf_counter()
    routed = route_plan(plan)
    before, after = transit_length(plan.passes()), transit_length(routed.passes())
    if job.refine_report is not None:
        r = dict(job.refine_report.get("route") or {})
        r.setdefault("transit_before_mm", round(before, 3))
        r["transit_after_mm"] = round(after, 3)
        job.refine_report = dict(job.refine_report, route=r)
    job.seconds["route_s"] = job.seconds.get("route_s", 0.0) + time.perf_counter() - t
    return routed


def fit(job: Job) -> Job:
    """The robot-aware tool-path modifier (:mod:`ndi_studio.postproc.robot_fit`): a
    pass the robot cannot run as planned, or whose probe, water column or arm would
    meet the part, the table or a fixture, is run reversed, tilted or split; what
    nothing saves is cut out, with its reason (the program covers the rest). Needs the
    cell's robot; the obstacles are the scan's (:func:`cell_obstacles`)."""
    from ..postproc.cell_check import PassCollider
    from ..postproc.post import Verifier
    from ..postproc.robot_fit import fit_plan

    if job.plan is None:
        raise NdiError("plan first (Plan step)")
    t = time.perf_counter()
    try:
        job.verifier = Verifier(job.cell)
    except NdiError:  # a cell the post-processor refuses: the export says why
        job.verifier = None
    if job.verifier is not None:
        job.obstacles = cell_obstacles(job) if job.part is not None else None
        collider = job.collider = PassCollider(job.cell, job.verifier.robot, job.obstacles) \
            if job.obstacles is not None else None
        plan, result = fit_plan(job.plan, job.verifier, collider=collider, inspects=_inspects(job))
        if result.removed and job.options.fill and job.segments:
            plan, result = _refill(job, plan, result, collider)
        if result.whole is not None and not plan.passes():
            # nothing of it runs where it lies: the plan stays whole (no program here; the
            # export proposes where to put the part)
            plan, result.trimmed, result.removed, result.whole = result.whole, [], [], None
        job.plan = plan
        job.fit = result
        job.fit_report = result.to_dict()
        for c in result.changes:
            job.note(f"segment {c['segment']} pass {c['pass']} ({', '.join(c['problems'])} as planned): {c['fix']}")
        for c in result.dropped_supplementary:
            job.note(f"segment {c['segment']}: a supplementary pass of {c['scan_mm']:.0f} mm at "
                     f"({c['centre'][0]:.0f}, {c['centre'][1]:.0f}, {c['centre'][2]:.0f}) was left out: the "
                     f"robot cannot run it safely ({', '.join(c['problems'])}); the figures are without it")
    job.seconds["robot_fit_s"] = time.perf_counter() - t
    return job


def _inspects(job: Job):
    """pass → the area (mm²) it inspects on the measured surface (the robot fit's test
    of a tilted variant); None before the mesh."""
    from ..coverage.judge import pass_inspected

    if job.part is None:
        return None
    model, probe = surface(job), job.probe
    return lambda p: float(model.areas[pass_inspected(model, p, probe)].sum())


def _refill(job: Job, plan: Plan, first, collider):
    """After the robot fit cut stretches: the coverage fill again over what they lost,
    with passes the robot runs (:mod:`ndi_studio.refine.refill`), then the fit once more
    in run order to confirm them. Returns (plan, the fit's report: every stretch cut,
    the area the confirming fit still cuts in ``removed``, the refill's figures)."""
    from ..postproc.robot_fit import fit_plan, runnable, shaper
    from ..refine.refill import refill_plan

    t = time.perf_counter()
    reach = measure_reachability(job).reachability
    stretches = [(sid, first.trimmed[k], st) for sid, k, st in first.removed]
    meshes = {int(s.id): s.mesh for s in job.segments}
    probe_r = max((s.radius for s in collider.model.shapes if s.name == "probe"), default=0.0) if collider else 0.0
    inspects = _inspects(job)
    refilled, rr = refill_plan(plan, meshes, job.probe, stretches,
                               runnable(job.verifier, collider=collider, inspects=inspects),
                               unmeasured=job.part.mesh_report.repair.unmeasured_centroids,
                               reachable=None if reach is None else reach.triangle_ok,
                               obstacles={o.name: o.vertices for o in collider.model.obstacles
                                          if o.kind == "mesh" and o.name != "part"} if collider else None,
                               clearance_mm=probe_r + 1.0,
                               shape=shaper(job.verifier, collider=collider, inspects=inspects),
                               end_clearance_mm=probe_r + collider.end_clearance + 1.0 if collider else None)
    final, second = fit_plan(_routed(job, refilled), job.verifier, collider=collider, inspects=inspects)
    n = len(first.trimmed)
    first.changes += second.changes
    first.trimmed += [dict(e, after_refill=True) for e in second.trimmed]
    first.removed = [(sid, n + k, st) for sid, k, st in second.removed]
    first.refill = rr.to_dict()
    job.seconds["refill_s"] = time.perf_counter() - t
    return final, first


def cell_obstacles(job: Job) -> list:
    """The cell's obstacles as the scan shows them: the part's mesh, the table plane and
    the pieces cleaning removed (:func:`~ndi_studio.postproc.obstacles.scan_obstacles`)."""
    from ..postproc.obstacles import scan_obstacles

    clean, mesh = job.part.clean, job.part.mesh
    return scan_obstacles(np.asarray(mesh.vertices), np.asarray(mesh.triangles), clean.table_plane,
                          clean.removed_pieces, clean.spacing or 1.0)
