"""The one pipeline: the chain's stages in order, built once from the options, and the
one place that says what re-running a stage undoes.

In noether's shape: an input stage (``load``), a mesh modifier (``mesh``: clean, mesh,
fill the data gaps), a segmenter (``segment``), a planner (``plan``: the method of
``[options] method``, :mod:`.planners`), plan modifiers (``refine``: potential field,
redundancy, fill, pass choice and route; ``fit``: the robot fit, with the refill over
what it cut), the judge (``judge``) and the post-processor (``export``: plan.json,
pictures, verified RAPID, report). Each stage is one function of :mod:`.steps` (the
plan modifiers: :mod:`.plan_modifiers`; the post-processor: :mod:`.export`) taking the :class:`~.steps.Job` and keyword arguments, and writing its
own fields of the job (:attr:`Stage.produces`).

``ndi-studio plan`` (:mod:`.run`), the ``mesh`` and ``segment`` commands, the window's
session and the benchmarks all run stages through a :class:`Pipeline`; the export
stage fits and judges a plan that missed those stages (the window's refine, then
export). "invalidate" is :meth:`Pipeline.clear_after`: running a stage
clears what every later stage made, here and nowhere else.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from ..errors import NdiError
from . import export as export_step
from . import plan_modifiers, steps
from .options import PlanOptions
from .steps import Job

#: the kinds of stage, in chain order
KINDS = ("input", "mesh modifier", "segmenter", "planner", "plan modifier", "judge", "post-processor")


@dataclass(frozen=True)
class Stage:
    """One stage: ``name``; ``kind`` (one of :data:`KINDS`); ``run(job, **kwargs) ->
    job``; ``produces``: the job fields it writes, which are reset to their defaults when
    an earlier stage runs again; ``keeps_own``: whether running it again reads its own
    earlier result (the planner re-plans one segment and keeps the others)."""

    name: str
    kind: str
    run: Callable[..., Job]
    produces: tuple[str, ...]
    keeps_own: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"stage {self.name}: kind {self.kind!r} is not one of {KINDS}")
        known = {f.name for f in dataclasses.fields(Job)}
        unknown = set(self.produces) - known
        if unknown:
            raise ValueError(f"stage {self.name} produces fields a Job does not have: {sorted(unknown)}")


def _export(job: Job, out_dir=None, *, rapid: bool | None = None, picture: bool | None = None,
            extra_provenance: dict[str, Any] | None = None) -> Job:
    """The post-processor stage: a plan the robot fit has not seen (the window refines,
    then exports with RAPID) is fitted first, a plan not yet judged is judged; then
    :func:`.export.export`."""
    if out_dir is None:
        raise NdiError("the export needs an output folder", "give --out DIR (or choose a folder)")
    if job.plan is None:
        raise NdiError("plan first (Plan step)")
    if (job.options.rapid if rapid is None else bool(rapid)) and job.fit_report is None and job.verifier is None:
        plan_modifiers.fit(job)
        job.figures = None
    if job.figures is None:
        steps.judge(job)
    return export_step.export(job, out_dir, rapid=rapid, picture=picture, extra_provenance=extra_provenance)


#: every stage the pipeline knows, in chain order (``fit`` only runs with RAPID on)
STAGES: tuple[Stage, ...] = (
    Stage("load", "input", steps.load, ("scan",)),
    Stage("mesh", "mesh modifier", steps.mesh, ("part", "model", "surfaces", "reachability", "reachability_of")),
    Stage("segment", "segmenter", steps.segment, ("segments", "segment_report", "segment_params")),
    Stage("plan", "planner", steps.plan, ("planned", "fallback", "planned_fewer", "fewer_widest"), keeps_own=True),
    Stage("refine", "plan modifier", plan_modifiers.refine, ("refined", "refine_report")),
    Stage("fit", "plan modifier", plan_modifiers.fit, ("fit", "fit_report", "obstacles", "collider", "verifier")),
    Stage("judge", "judge", steps.judge, ("coverage", "figures", "truth_coverage")),
    Stage("export", "post-processor", _export,
          ("post_error", "placement", "setups", "unplaced_passes", "setup_plans", "setups_left_points",
           "setups_union", "post", "parts")),
)

#: the mesh modifier for an input that is the part's mesh already: taken as it is
TAKE_MESH = Stage("mesh", "mesh modifier", steps.take_mesh, STAGES[1].produces)


def _default(name: str) -> Any:
    f = {f.name: f for f in dataclasses.fields(Job)}[name]
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return f.default


class Pipeline:
    """The stages a job runs, in order (see the module docstring)."""

    def __init__(self, stages: Sequence[Stage]):
        names = [s.name for s in stages]
        if len(set(names)) != len(names):
            raise ValueError(f"a stage appears twice: {names}")
        self.stages = tuple(stages)

    @classmethod
    def for_options(cls, options: PlanOptions = PlanOptions(), *, mesh_given: bool = False) -> "Pipeline":
        """The pipeline of ``options``: every stage, the robot fit only when RAPID is
        written (``options.rapid``); ``mesh_given``: the input is already the part's
        surface mesh (``ndi-studio segment``), taken as it is instead of cleaned and
        meshed (:data:`TAKE_MESH`)."""
        return cls([TAKE_MESH if s.name == "mesh" and mesh_given else s
                    for s in STAGES if s.name != "fit" or options.rapid])

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.stages)

    def index(self, name: str) -> int:
        if name not in self.names:
            raise NdiError(f"unknown stage {name!r}", f"stages: {', '.join(self.names)}")
        return self.names.index(name)

    def stage(self, name: str) -> Stage:
        return self.stages[self.index(name)]

    # ------------------------------------------------------------------ invalidation
    def clear_after(self, job: Job, name: str, *, inclusive: bool = False) -> Job:
        """Reset what every stage after ``name`` (and ``name`` itself with
        ``inclusive``) made. ``job.plan`` (the current plan, which the planner, the
        refinement and the robot fit each write) goes back to the last kept one's: the
        refined plan, the planner's, or None. Stages this pipeline leaves out are
        cleared too (a plan fitted by a run with the fit is not kept by one without).
        The output folder and its files are the export's business, not cleared here."""
        order = [s.name for s in STAGES]
        cut = order.index(name) + (0 if inclusive else 1)
        if cut >= len(order):
            return job
        for s in STAGES[cut:]:
            for f in s.produces:
                setattr(job, f, _default(f))
        if cut <= order.index("plan"):
            job.plan = None
        elif cut <= order.index("refine"):
            job.plan = steps.with_fallback(job.planned, job.fallback)
        elif cut <= order.index("fit"):
            job.plan = job.refined if job.refined is not None else steps.with_fallback(job.planned, job.fallback)
        return job

    # ----------------------------------------------------------------------- running
    def run_stage(self, job: Job, name: str, **kwargs: Any) -> Job:
        """Run one stage with its keyword arguments, after clearing what it and the
        later stages made (the planner keeps its own result: it may re-plan one
        segment)."""
        st = self.stage(name)
        self.clear_after(job, name, inclusive=not st.keeps_own)
        return st.run(job, **kwargs)

    def run(self, job: Job, start: str | None = None, stop: str | None = None,
            kwargs: dict[str, dict[str, Any]] | None = None,
            after: dict[str, Callable[[Job], Any]] | None = None) -> Job:
        """Run the stages from ``start`` to ``stop`` (both included; default: all).
        ``kwargs``: stage name → its keyword arguments; ``after``: stage name → a call
        made with the job once that stage has run (e.g. write what was found)."""
        a = self.index(start) if start is not None else 0
        b = self.index(stop) if stop is not None else len(self.stages) - 1
        kwargs, after = kwargs or {}, after or {}
        for st in self.stages[a:b + 1]:
            self.run_stage(job, st.name, **kwargs.get(st.name, {}))
            if st.name in after:
                after[st.name](job)
        return job
