"""After a refused program: where to put the part so that the robot reaches it all.

:func:`place` asks the post-processor's placement search (:mod:`ndi_studio.postproc.placement`)
for the smallest move of the part that makes every target safe, or else the fewest
setups, each written with its verified and collision-checked RAPID under ``setups/NN/``
(checked against the cell as it will be: the part and its fixtures moved, the table
where it is; valid for the part placed as suggested: re-scan to confirm). Units mm,
degrees, robot base frame.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np

from ..errors import NdiError
from ..geometry import true_runs
from ..planio import write_plan
from ..types import Plan
from .steps import Job, program_name

log = logging.getLogger(__name__)


def place(job: Job, out: Path, obstacles: list | None = None, plan=None, why: str | None = None) -> None:
    """After a refused program, or one that leaves out what the robot cannot reach: the
    smallest move of the part that makes every target of ``plan`` (default: the job's)
    safe, or else the fewest setups, each with its verified RAPID under ``setups/NN/``
    (valid for the part placed as suggested: re-scan to confirm)."""
    from scipy.spatial import cKDTree

    from ..postproc.placement import PlacementParams, plan_setups, search_placement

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
    job.setup_plans = []
    todo = _write_setups(job, out, obstacles, plan, setups, left, why, name)
    # stretches no setup took: more setups for them, found for short pieces of them
    if todo and any(r.any() for r in todo.values()) and len(setups) < PlacementParams().max_setups:
        pieces, origin = _pieces(plan, todo)
        more, left2 = plan_setups(pieces, verifier, dataclasses.replace(
            PlacementParams(), max_setups=PlacementParams().max_setups - len(setups)))
        if more:
            _write_setups(job, out, obstacles, pieces, more, left2, why, name, origin)
            # what the setups' programs run, moved back onto the part where it lies
            whole = {(int(s.id), i): p for s in plan.segments for i, p in enumerate(s.passes)}
            ran = cKDTree(np.vstack([q.points for sp in job.setup_plans for q in sp.passes()]))
            for key, rem in todo.items():
                rem &= ran.query(whole[key].points)[0] > 1e-3
    job.unplaced_passes = [[int(a), int(b)] for (a, b), rem in todo.items() if rem.all()]
    job.setups_left_points = int(sum(int(rem.sum()) for rem in todo.values()))


#: the length of the pieces the stretches no setup took are cut into for more setups (points)
PIECE_POINTS = 8


def _pieces(plan, todo: dict) -> tuple:
    """A plan of the stretches still to place, each cut into pieces of at most
    :data:`PIECE_POINTS` points (consecutive pieces share an end point), and per piece
    key (segment id, index) its pass's key and first point."""
    from ..types import Pass, SegmentPlan

    whole = {(int(s.id), i): p for s in plan.segments for i, p in enumerate(s.passes)}
    by_seg: dict[int, list] = {}
    origin = {}
    for key, rem in todo.items():
        p = whole[key]
        for a, b in true_runs(rem, 2):
            for c in range(a, b - 1, PIECE_POINTS - 1):
                e = min(c + PIECE_POINTS, b)
                lst = by_seg.setdefault(key[0], [])
                origin[(key[0], len(lst))] = (key, c)
                lst.append(p.like(p.points[c:e], p.quats[c:e], p.scan[c:e]))
    return Plan(plan.probe, [SegmentPlan(sid, ps, {}) for sid, ps in by_seg.items()], {}), origin


def _write_setups(job: Job, out: Path, obstacles, plan, setups, left, why: str, name: str,
                  origin: dict | None = None) -> dict:
    """Each setup's plan, fitted by the robot fit in the cell as it will be (the part and
    its fixtures moved, the table kept), and its verified, collision-checked RAPID in
    ``setups/NN/``. A pass no single placement runs whole (``left``) is offered to
    every setup in turn: each takes, cut by its robot fit, the stretches of it still not
    taken, so every pass belongs to a setup, whole or in pieces. ``job.setup_plans``:
    the setups' fitted plans moved back onto the part where it lies. ``origin``: for a
    plan of pieces (:func:`_pieces`), each piece's pass and first point, so the setups
    name the passes they hold pieces of. Returns the offered passes' points no setup
    took, per pass."""
    from scipy.spatial import cKDTree

    from ..postproc.cell_check import PassCollider
    from ..postproc.obstacles import moved_obstacles
    from ..postproc.placement import transform_plan
    from ..postproc.post import post_process
    from ..postproc.robot_fit import fit_plan
    from ..types import Pass, SegmentPlan

    cell, verifier = job.cell, job.verifier
    whole = {(int(s.id), i): p for s in plan.segments for i, p in enumerate(s.passes)}
    todo = {key: np.ones(len(whole[key]), dtype=bool) for key in left}
    for st in setups:
        k = len(job.setups)
        d = st.to_dict(why)
        sub = transform_plan(plan, st.T, set(st.passes))
        r, t = np.asarray(st.T)[:3, :3], np.asarray(st.T)[:3, 3]
        pieces = []
        for key, rem in todo.items():
            for a, b in true_runs(rem, 2):
                p = whole[key]
                piece = p.like(p.points[a:b], p.quats[a:b], p.scan[a:b])
                pieces.append((key, transform_plan(Plan(plan.probe, [SegmentPlan(key[0], [piece])]), st.T)
                               .segments[0].passes[0]))
        if pieces:
            by_seg = {int(s.id): s for s in sub.segments}
            for (sid, _), piece in pieces:
                if sid not in by_seg:
                    by_seg[sid] = SegmentPlan(sid, [], {})
                by_seg[sid].passes.append(piece)
            sub = Plan(sub.probe, [by_seg[i] for i in sorted(by_seg, key=lambda i: [int(s.id) for s in
                                                                                    plan.segments].index(i))],
                       sub.extras)
        moved = moved_obstacles(obstacles, st.T) if obstacles is not None else None
        collider = PassCollider(cell, verifier.robot, moved) if moved is not None else None
        sub, fitrep = fit_plan(sub, verifier, collider=collider)
        # the stretches of the offered passes this setup took (its kept points, moved back)
        kept = [q.points for q in sub.passes()]
        if todo and kept:
            tree = cKDTree((np.vstack(kept) - t) @ r)
            for key, rem in todo.items():
                d_near, _ = tree.query(whole[key].points)
                rem &= d_near > 1e-3
        sdir = out / "setups" / f"{k + 1:02d}"
        if origin is None:
            d["passes"] = [[int(a), int(b)] for a, b in st.passes]
            d["pieces_of"] = [list(x) for x in sorted({(int(a), int(b)) for (a, b), _ in pieces})]
        else:
            d["passes"] = []
            d["pieces_of"] = [list(x) for x in sorted({origin[key][0] for key in list(st.passes)
                                                        + [key for key, _ in pieces]})]
        d["trimmed"] = fitrep.trimmed
        d["segments"] = sorted({int(a) for a, _ in st.passes} | {int(a) for (a, _), _ in pieces})
        d["scan_length_mm"] = round(st.scan_length_mm, 1)
        sub.extras.pop("metrics", None)  # the whole plan's figures, not this setup's
        sub.extras["setup"] = {k2: d[k2] for k2 in ("T", "instruction", "passes", "pieces_of")}
        d["plan"] = str(write_plan(sub, sdir / "plan.json").relative_to(out))
        try:
            pr = post_process(sub, cell, sdir, f"{name}_setup{k + 1}", source=f"setups/{k + 1:02d}/plan.json",
                              obstacles=moved)
            d["rapid"] = [str(Path(m).relative_to(out)) for m in pr.modules]
        except NdiError as e:
            d["rapid"] = None
            d["post_error"] = str(e)
        job.setups.append(d)
        job.setup_plans.append(transform_plan(sub, np.linalg.inv(st.T)))
    return todo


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
