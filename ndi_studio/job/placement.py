"""After a refused program: where to put the part so that the robot reaches it all.

:func:`place` asks the post-processor's placement search (:mod:`ndi_studio.postproc.placement`)
for the smallest move of the part that makes every target safe, or else the fewest
setups, each written with its verified and collision-checked RAPID under ``setups/NN/``
(checked against the cell as it will be: the part and its fixtures moved, the table
where it is; valid for the part placed as suggested: re-scan to confirm). Units mm,
degrees, robot base frame.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from ..errors import NdiError
from ..planio import write_plan
from .steps import Job, program_name

log = logging.getLogger(__name__)


def place(job: Job, out: Path, obstacles: list | None = None, plan=None, why: str | None = None) -> None:
    """After a refused program, or one that leaves out what the robot cannot reach: the
    smallest move of the part that makes every target of ``plan`` (default: the job's)
    safe, or else the fewest setups, each with its verified RAPID under ``setups/NN/``
    (valid for the part placed as suggested: re-scan to confirm)."""
    from ..postproc.obstacles import moved_obstacles
    from ..postproc.placement import plan_setups, search_placement, transform_plan
    from ..postproc.post import post_process

    plan = job.plan if plan is None else plan
    cell, verifier = job.cell, job.verifier
    name = program_name(job)
    if why is None:
        why = "targets unsafe where the part was scanned: " + _offence_kinds(out / "post_report.json")
    found = search_placement(plan, verifier)
    if found is not None:
        job.placement = found.to_dict(why)
        log.warning("suggested placement: %s", found.sentence())
        return
    setups, left = plan_setups(plan, verifier)
    if not setups:
        return
    if len(setups) == 1 and not left:  # one placement does reach it all: a suggestion, not a setup
        job.placement = setups[0].to_dict(why)
        log.warning("suggested placement: %s", setups[0].sentence())
        return
    for k, st in enumerate(setups):
        d = st.to_dict(why)
        sub = transform_plan(plan, st.T, set(st.passes))
        sdir = out / "setups" / f"{k + 1:02d}"
        d["passes"] = [[int(a), int(b)] for a, b in st.passes]
        d["segments"] = sorted({int(a) for a, _ in st.passes})
        d["scan_length_mm"] = round(st.scan_length_mm, 1)
        sub.extras.pop("metrics", None)  # the whole plan's figures, not this setup's
        sub.extras["setup"] = {k2: d[k2] for k2 in ("T", "instruction", "passes")}
        d["plan"] = str(write_plan(sub, sdir / "plan.json").relative_to(out))
        try:
            moved = moved_obstacles(obstacles, st.T) if obstacles is not None else None
            pr = post_process(sub, cell, sdir, f"{name}_setup{k + 1}", source=f"setups/{k + 1:02d}/plan.json",
                              obstacles=moved)
            d["rapid"] = [str(Path(m).relative_to(out)) for m in pr.modules]
        except NdiError as e:
            d["rapid"] = None
            d["post_error"] = str(e)
        job.setups.append(d)
    job.unplaced_passes = [[int(a), int(b)] for a, b in left]


def _offence_kinds(report_path: Path) -> str:
    try:
        doc = json.loads(report_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return "see post_report.json"
    kinds: dict[str, int] = {}
    for o in doc.get("offences", []):
        for pr in o.get("problems", []):
            kinds[pr] = kinds.get(pr, 0) + 1
    return ", ".join(f"{v} × {k}" for k, v in sorted(kinds.items())) or "see post_report.json"
