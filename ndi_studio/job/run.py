"""``ndi-studio plan``: the job's pipeline (:class:`~.pipeline.Pipeline`, built from
the options) run from the scan to the verified plan (and RAPID), what was found
written as soon as the part is segmented. See :mod:`.pipeline` for the stages and
:mod:`.export` for what is written; outputs in docs/formats.md. Units mm, base frame. The same
input and configuration give byte-identical plan.json and RAPID.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from ..atomic import write_text
from ..config import CellConfig
from ..errors import NdiError
from .export import start_plan_pictures, wait_for_pictures, write_part
from .options import PlanOptions
from .pipeline import Pipeline
from .steps import Job, new_job, part_folder, program_name
from .truth import check_truth


def run_job(source: str | Path, out_dir: str | Path, cell: CellConfig, options: PlanOptions = PlanOptions(),
            cores: int = 0) -> Job:
    """One part of the scan through every stage into ``out_dir``; what was found is
    written once the part is segmented, so it is kept even when nothing can be planned.
    ``cores``: how many cores the job may use (0: the machine's; 1: this process alone;
    :mod:`ndi_studio.workers`) — the plan is the same for any."""
    from ..workers import Workers

    job = new_job(source, cell, options)
    if options.picture:            # the pictures' render child loads Open3D while the job works
        from ..render_child import start_render_child

        job.render_child = start_render_child()
    job.workers = Workers(cores)          # started when the job first has work for them
    pipeline = Pipeline.for_options(options)
    final_plan = pipeline.names[pipeline.index("judge") - 1]      # the last stage to change the plan
    ended = False
    try:
        done = pipeline.run(job, kwargs={"export": {"out_dir": out_dir}},
                            after={"load": check_truth,            # a truth in metres: refused before planning
                                   "segment": lambda j: write_part(j, out_dir),
                                   final_plan: lambda j: start_plan_pictures(j, out_dir)})
        ended = True
        return done
    except KeyboardInterrupt:
        raise                                 # the pictures' thread ends with the process
    except BaseException:
        wait_for_pictures(job)                # none is written once the job has failed
        raise
    finally:
        if job.workers is not None:
            job.workers.close(grace=ended)    # stopped or failed: the workers are killed at once
            job.workers = None
        if job.render_child is not None:
            job.render_child.close()
            job.render_child = None


def run_plan(source: str | Path, out_dir: str | Path, cell: CellConfig,
             options: PlanOptions = PlanOptions(), cores: int = 0) -> Job:
    """The whole job; NdiError on bad input or (after writing the plan) on an unsafe
    post-processing result.

    With ``options.keep_all`` the kept part is written to ``out_dir`` as always and
    every listed further piece (``report.json: dropped_clusters``) is planned the same
    way into ``out_dir/parts/part_NN/`` (its RAPID program named ``<name>_pNN``);
    ``report.json: parts`` lists them. One piece failing fails the run (NdiError
    naming each), as one part failing does.
    """
    job = run_job(source, out_dir, cell, options, cores)
    if not options.keep_all:
        return job
    failures = []
    base = program_name(job)
    for k, c in enumerate(job.part.clean.dropped_clusters):
        folder = part_folder(k)
        sub = dataclasses.replace(options, keep_all=False, part_at=tuple(c["at"]), name=f"{base}_p{k + 2:02d}")
        entry = {"name": f"part_{k + 2:02d}", "folder": folder, "at": c["at"], "area_mm2": c["area_mm2"]}
        try:
            piece = run_job(source, Path(out_dir) / folder, cell, sub, cores)
            entry.update(status="ok", figures=piece.figures, rapid=bool(piece.files.get("rapid")),
                         warnings=len(piece.warnings))
        except NdiError as e:
            entry.update(status="failed", reason=str(e))
            failures.append(f"{entry['name']}: {e}")
        job.parts.append(entry)
    path = Path(out_dir) / "report.json"
    doc = json.loads(path.read_text())
    doc["parts"] = job.parts
    write_text(path, json.dumps(doc, indent=1, default=str) + "\n")
    if failures:
        raise NdiError(f"{len(failures)} of {len(job.parts) + 1} parts of the scan failed: " + "; ".join(failures),
                       f"see {path} (parts); plan a piece alone with --roi")
    return job
