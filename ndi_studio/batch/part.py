"""One part of the batch, run in a process of its own.

:func:`run_isolated` starts a fresh Python process for the part (``spawn``), waits at
most ``timeout`` s, then stops it (SIGTERM: the part's transaction removes its staging
folder; SIGKILL after a grace period, after which the staging folder and the lock
are removed here, as after a crash) and reports a crash of that process as the
part's failure. The same function runs on the local pool's threads and on dask
workers, so both paths give the same bytes. Inside, :func:`run_part` plans the part
with the one job (:func:`~ndi_studio.job.run.run_plan`) in one output transaction on
``OUTDIR/NAME`` (lock, staging, swap), with ``log.txt`` and ``batch.json`` (the part's
key: checksums of scan, options, cell and software version).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from .. import __version__
from ..atomic import write_text
from ..config import CellConfig, cell_to_dict, merge_cell
from ..errors import NdiError
from ..logfmt import ShortFormatter
from ..transaction import clean_after_stopped, failed_folder, output_folder

DONE_FILE = "batch.json"
#: the temporary folder of a part process: ndi-part-<batch pid>-…
TMP_PREFIX = "ndi-part-"
GRACE_S = 15.0


def part_cell(cell: CellConfig, overrides: dict[str, Any], name: str) -> CellConfig:
    """The batch's cell with the part's overrides (NdiError naming the part)."""
    return merge_cell(cell, overrides, f"part {name}: [part.cell]") if overrides else cell


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def part_key(scan_digest: str, options: dict[str, Any], cell: CellConfig) -> str:
    """What the part's result depends on: the scan's bytes, the options, the cell, the
    software version (and the true surface's bytes, if one is given), as one sha256."""
    doc = {"scan": scan_digest, "options": options, "cell": cell_to_dict(cell), "version": __version__}
    if options.get("truth"):
        doc["truth"] = file_digest(Path(options["truth"]))
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def done_record(folder: Path) -> dict[str, Any] | None:
    """The ``batch.json`` of a finished part (a complete result or a recorded failure)."""
    try:
        return json.loads((folder / DONE_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def run_part(task: dict[str, Any]) -> dict[str, Any]:
    """Plan one part into ``task['out']`` (see the module); returns its summary row."""
    from ..job.options import PlanOptions
    from ..job.run import run_plan

    out = Path(task["out"])
    row: dict[str, Any] = {"name": task["name"], "scan": task["scan"], "status": "failed", "key": task["key"]}
    t0 = time.perf_counter()
    root = logging.getLogger("ndi_studio")
    handler = None
    try:
        cell, options = task["cell"], PlanOptions(**task["options"])
        with output_folder(out, "batch") as stage:
            handler = logging.FileHandler(stage / "log.txt", encoding="utf-8")
            handler.setFormatter(ShortFormatter())
            root.addHandler(handler)
            root.setLevel(logging.INFO)
            try:
                job = run_plan(task["scan"], stage, cell, options, cores=int(task.get("cores", 1)))
            finally:
                root.removeHandler(handler)
                handler.close()
            row.update(status="ok", figures=job.figures, warnings=job.warnings,
                       rapid=bool(job.files.get("rapid")) or bool(job.setups), placement=job.placement,
                       setups=[s["instruction"] for s in job.setups])
            record = {"key": task["key"], "status": "ok", "tool": __version__, "figures": job.figures,
                      "warnings": job.warnings, "rapid": row["rapid"], "placement": job.placement}
            write_text(stage / DONE_FILE, json.dumps(record, indent=1, default=str) + "\n")
    except NdiError as e:
        row.update(reason=e.message.splitlines()[0], hint=e.hint)
        _record_failure(out, task["key"], row)
    except Exception as e:  # noqa: BLE001 - a bug in one part must not stop the others
        row.update(reason=f"internal error: {type(e).__name__}: {e}")
        _record_failure(out, task["key"], row)
    row["seconds"] = round(time.perf_counter() - t0, 1)
    return row


def failed_placement(out: Path) -> dict[str, Any] | None:
    """The suggested placement in the failed run's report (``OUT.failed/report.json``), if any."""
    try:
        rep = json.loads((failed_folder(out) / "report.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return rep.get("suggested_placement") if isinstance(rep, dict) else None


def _record_failure(out: Path, key: str, row: dict[str, Any]) -> None:
    """Beside the kept result: ``OUT.failed/batch.json`` with the key and the reason (and
    the suggested placement of a refused program, from its report.json)."""
    fold = failed_folder(out)
    placement = failed_placement(out)
    if placement:
        row["placement"] = placement
    if fold.is_dir():
        try:
            write_text(fold / DONE_FILE, json.dumps({"key": key, "status": "failed", "reason": row.get("reason"),
                                                     "tool": __version__}, indent=1) + "\n")
        except OSError:
            pass


def run_isolated(task: dict[str, Any], timeout: float | None) -> dict[str, Any]:
    """:func:`run_part` in a fresh Python process (:mod:`.child`; also from a dask
    worker, whose daemonic processes may not fork children of their own), stopped
    after ``timeout`` s (None: no limit); a timeout or a crash is the part's failure."""
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix=f"{TMP_PREFIX}{os.getpid()}-") as tmp:
        task_file, row_file, err_file = Path(tmp) / "task.pkl", Path(tmp) / "row.json", Path(tmp) / "stderr.txt"
        task_file.write_bytes(pickle.dumps(task))
        with open(err_file, "wb") as err:
            proc = subprocess.Popen([sys.executable, "-m", "ndi_studio.batch.child", str(task_file), str(row_file),
                                     str(os.getpid())],
                                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err)
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                proc.terminate()                   # SIGTERM: the part's staging folder is removed
                try:
                    proc.wait(GRACE_S)
                except subprocess.TimeoutExpired:
                    proc.kill()                    # stuck: its staging folder and lock stay...
                    proc.wait()
                clean_after_stopped(task["out"], "batch")   # ...and are removed here
                return _failed(task, f"timeout: stopped after {timeout:g} s", time.monotonic() - t0)
        if row_file.is_file():
            return json.loads(row_file.read_text(encoding="utf-8"))
        clean_after_stopped(task["out"], "batch")
        tail = [ln for ln in err_file.read_text(encoding="utf-8", errors="replace").splitlines() if ln.strip()]
        why = f": {tail[-1][:200]}" if tail else ""
        return _failed(task, f"the part's process crashed (exit code {proc.returncode}){why}", time.monotonic() - t0)


def sweep_stale_temp(root: str | None = None) -> list[Path]:
    """Remove the temporary folders of part processes whose batch is gone (named
    ``ndi-part-<batch pid>-…``; a batch killed outright cannot remove its own);
    returns what was removed."""
    import shutil

    gone = []
    for p in Path(root or tempfile.gettempdir()).glob(f"{TMP_PREFIX}*"):
        pid = p.name[len(TMP_PREFIX):].split("-", 1)[0]
        if not pid.isdigit() or not p.is_dir():
            continue
        try:
            os.kill(int(pid), 0)
            continue                                  # its batch still runs
        except ProcessLookupError:
            pass
        except PermissionError:
            continue                                  # another user's
        shutil.rmtree(p, ignore_errors=True)
        gone.append(p)
    return gone


def _failed(task: dict[str, Any], reason: str, seconds: float) -> dict[str, Any]:
    row = {"name": task["name"], "scan": task["scan"], "status": "failed", "key": task["key"], "reason": reason,
           "seconds": round(seconds, 1)}
    _record_failure(Path(task["out"]), task["key"], row)
    return row


def make_task(spec, out_root: Path, cell: CellConfig, base_options: dict[str, Any]) -> dict[str, Any]:
    """The picklable task of one part (its cell and options resolved, its key computed)."""
    cell = part_cell(cell, spec.cell, spec.name)
    options = dict(base_options, **spec.options)
    options.setdefault("name", spec.name)      # the RAPID program is named after the part (unique: inbox)
    key = part_key(file_digest(spec.scan), options, cell) if spec.scan.is_file() else "missing"
    return {"name": spec.name, "scan": str(spec.scan), "out": str(out_root / spec.name), "options": options,
            "cell": cell, "key": key}

