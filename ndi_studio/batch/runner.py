"""Run the parts of a batch: skip what is done, run the rest in parallel, collect rows.

Locally the parts run on ``jobs`` threads, each driving one part process
(:func:`~.part.run_isolated`); with a dask.distributed scheduler the same function
runs on the cluster's workers (``local:N`` starts a LocalCluster of N workers). A
part whose scan, options, cell and software version are unchanged (its key) and whose
result is complete is skipped; one that failed with the same key is not retried
unless ``retry_failed``. Rows come back in the inbox's order.
"""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Callable

from ..config import CellConfig
from ..errors import NdiError, quoted
from ..transaction import failed_folder
from .inbox import PartSpec
from .part import done_record, failed_placement, make_task, run_isolated, sweep_stale_temp


def not_a_scan(path: Path) -> str:
    """Why ``path`` (no regular file) cannot be planned."""
    if path.is_dir():
        return f"{path} is a folder, not a scan file"
    if path.exists():
        return f"{path} is not a regular file (a device, a pipe or a socket): not a scan"
    if os.path.islink(path):
        return f"{path} is a link that leads nowhere"
    return f"scan {path} not found"


def plan_tasks(parts: list[PartSpec], out_root: Path, cell: CellConfig, options: dict[str, Any],
               retry_failed: bool) -> tuple[list[dict], dict[str, dict]]:
    """(tasks to run, rows of the parts not to run: done, unchanged failures, missing scans)."""
    todo, rows = [], {}
    for spec in parts:
        if not spec.scan.is_file():
            rows[spec.name] = {"name": spec.name, "scan": str(spec.scan), "status": "failed",
                               "reason": not_a_scan(spec.scan)}
            continue
        task = make_task(spec, out_root, cell, options)
        folder = Path(task["out"])
        rec = done_record(folder)
        if rec and rec.get("key") == task["key"] and rec.get("status") == "ok" and (folder / "plan.json").is_file():
            rows[spec.name] = {"name": spec.name, "scan": task["scan"], "status": "skipped", "key": task["key"],
                               "reason": "unchanged since the last run: kept", "figures": rec.get("figures"),
                               "warnings": rec.get("warnings", []), "rapid": rec.get("rapid"),
                               "placement": rec.get("placement")}
            continue
        frec = done_record(failed_folder(folder))
        if not retry_failed and frec and frec.get("key") == task["key"] and frec.get("status") == "failed":
            rows[spec.name] = {"name": spec.name, "scan": task["scan"], "status": "failed", "key": task["key"],
                               "reason": f"{frec.get('reason')} (unchanged since it failed; --retry-failed runs it "
                                         "again)", "not_rerun": True, "placement": failed_placement(folder)}
            continue
        todo.append(task)
    return todo, rows


def run_tasks(tasks: list[dict], jobs: int, timeout: float | None, scheduler: str | None,
              on_done: Callable[[dict], None] = lambda row: None) -> dict[str, dict]:
    """Run the tasks (locally on ``jobs`` part processes at a time, or on a dask
    cluster); rows by part name."""
    if not tasks:
        return {}
    # a part's own worker processes only when the parts run one at a time: side by
    # side, the parts already use the cores (a dask worker runs several)
    cores = 0 if jobs <= 1 and not scheduler else 1
    tasks = [dict(t, cores=cores) for t in tasks]
    if scheduler:
        return _run_dask(tasks, timeout, scheduler, on_done)
    rows = {}
    with ThreadPoolExecutor(max_workers=max(1, jobs), thread_name_prefix="ndi-batch") as pool:
        futs = {pool.submit(run_isolated, t, timeout): t for t in tasks}
        for f in as_completed(futs):
            row = f.result()
            rows[row["name"]] = row
            on_done(row)
    return rows


def _run_dask(tasks: list[dict], timeout: float | None, scheduler: str, on_done) -> dict[str, dict]:
    try:
        from distributed import Client, LocalCluster, as_completed as dask_completed
    except ImportError as e:  # pragma: no cover - distributed is a dependency
        raise NdiError(f"--scheduler needs dask.distributed ({e})", "pip install distributed") from None
    cluster = None
    try:
        if scheduler.startswith("local:"):
            try:
                n = int(scheduler.split(":", 1)[1])
            except ValueError:
                raise NdiError(f"--scheduler {quoted(scheduler)}: give local:N with N workers, e.g. local:2") from None
            if n < 1:
                raise NdiError(f"--scheduler {quoted(scheduler)}: at least one worker")
            from ..workers import available_cores

            if n > available_cores():                 # each worker is a part's process: no more than the cores
                print(f"note: --scheduler {quoted(scheduler)}: more workers than the {available_cores()} cores "
                      f"this process may use: using {available_cores()}")
                n = available_cores()
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as e:
                raise NdiError(f"cannot reach the dask scheduler at {quoted(scheduler)}: {e}",
                               "start it with `dask scheduler` and workers with `dask worker ADDRESS`") from None
        rows = {}
        with client:
            futs = [client.submit(run_isolated, t, timeout, pure=False, key=f"ndi-part-{t['name']}-{time.time_ns()}")
                    for t in tasks]
            for f in dask_completed(futs):
                row = f.result()
                rows[row["name"]] = row
                on_done(row)
        return rows
    finally:
        if cluster is not None:
            cluster.close()


def run_batch(parts: list[PartSpec], out_root: Path, cell: CellConfig, options: dict[str, Any], *, jobs: int,
              timeout: float | None, scheduler: str | None = None, retry_failed: bool = False,
              progress: bool | None = None) -> list[dict]:
    """Every part of the batch; its rows in the inbox's order (see the module)."""
    out_root.mkdir(parents=True, exist_ok=True)
    sweep_stale_temp()
    todo, rows = plan_tasks(parts, out_root, cell, options, retry_failed)
    show = sys.stdout.isatty() if progress is None else progress
    if show and todo:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, \
            TimeRemainingColumn

        with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      TextColumn("ETA"), TimeRemainingColumn()) as bar:
            tid = bar.add_task("planning", total=len(todo))
            failed = [0]

            def done(row):
                failed[0] += row["status"] != "ok"
                bar.update(tid, advance=1, description=f"planning ({failed[0]} failed)")

            rows.update(run_tasks(todo, jobs, timeout, scheduler, done))
    else:
        rows.update(run_tasks(todo, jobs, timeout, scheduler))
    return [rows[p.name] for p in parts]
