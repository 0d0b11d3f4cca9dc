"""One output transaction per command: ``--out`` holds the old complete result or the
new complete result, never a mix, and two runs never write one folder.

:func:`output_folder` is a context manager around a command that writes a folder:

1. **Lock.** ``.<name>.lock`` beside ``--out`` is locked (``flock``, exclusive, not
   waiting): a second run on the same ``--out`` stops at once with a clear message.
   The kernel drops the lock when its process dies (kill -9, power cut), so a lock is
   never stale; the file is removed when the run ends.
2. **Clean up after killed runs.** Staging folders ``.<name>.staging.*`` left by a
   killed run are removed; an ``.<name>.old.*`` left between the two renames of a
   swap is put back as ``--out`` (or removed, when ``--out`` is in place).
3. **Stage.** The command writes into a fresh ``.<name>.staging.<pid>.<token>``
   folder beside ``--out`` (same file system), which it receives as the path to
   write to. ``carry=True`` (``post`` adds its program to a folder that holds the
   plan) starts the staging folder with hard links to the files already in ``--out``.
4. **Commit or keep.** On success the staging folder is swapped in (``--out`` →
   ``.old``, staging → ``--out``, ``.old`` removed) and a stale ``<name>.failed``
   is removed. On a user error or a crash ``--out`` is not touched: what the run
   wrote goes to ``<name>.failed/`` beside it with ``failed_run.json`` (the command,
   the error and what to do), so the suggestion of a refused run (a placement, the
   plan) can be read without losing the previous good program; the files ``carry``
   brought over and the run did not rewrite are left out of it (they are the previous
   run's, still in ``--out``). On Ctrl-C or SIGTERM
   the staging folder is removed and nothing is left behind.

A folder that holds files ndi-studio did not write is never replaced (a typo in
``--out`` must not swap away someone's documents): ndi-studio's folders carry a
``.ndi-studio`` marker, or hold its known outputs.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import re
import secrets
import shutil
import sys
import traceback
from pathlib import Path
from typing import Iterator

from .atomic import check_target
from .errors import NdiError, clipped

MARKER = ".ndi-studio"
#: files that show a folder was written by ndi-studio (before the marker existed)
KNOWN_OUTPUTS = ("plan.json", "report.json", "segments.json", "post_report.json", "trajectory.csv")
FAILED_SUFFIX = ".failed"


def _os_error(e: OSError, what: str, path: Path) -> NdiError:
    reason = e.strerror or str(e)
    hint = {errno.ENOSPC: "free disk space, or give --out on another disk",
            errno.EROFS: "the file system is read-only: give --out on a writable disk",
            errno.EACCES: "you may not write there: give --out in a folder you own",
            errno.EPERM: "the folder is protected (immutable?): give --out elsewhere",
            errno.ENOTDIR: "a part of the path is a file, not a folder: give another --out"}.get(
        e.errno, "give --out in a writable folder")
    return NdiError(f"cannot {what} {path}: {reason}", hint)


#: names ndi-studio writes into an output folder (all of a folder's entries matching
#: these also mark it as ndi-studio's)
_OUTPUT_NAME = re.compile(r"^(segment_\d+\.ply|mesh\.ply|scanmap\.png|rapid|segments|setups|parts|report\.html|environment\.json|obstacles|"
                          r"log\.txt|\..*\.tmp.*)$")


def _is_ours(folder: Path) -> bool:
    try:
        names = {p.name for p in folder.iterdir()}
    except OSError:
        return False
    return (not names or MARKER in names or any(n in names for n in KNOWN_OUTPUTS)
            or all(_OUTPUT_NAME.match(n) for n in names))


def _rmtree(p: Path) -> None:
    shutil.rmtree(p, ignore_errors=True)
    with contextlib.suppress(OSError):
        p.unlink()  # a file or a dangling link under that name


def _link_tree(src: Path, dst: Path) -> dict[Path, tuple[int, int]]:
    """Hard-link every file of ``src`` into ``dst`` (copy where linking is refused);
    returns the files made in ``dst`` with their (device, inode)."""
    made: dict[Path, tuple[int, int]] = {}
    for root, dirs, files in os.walk(src):
        rel = Path(root).relative_to(src)
        (dst / rel).mkdir(parents=True, exist_ok=True)
        for f in files:
            if f.startswith(".") and ".tmp" in f:
                continue  # a temporary file of a killed run
            s, d = Path(root) / f, dst / rel / f
            try:
                os.link(s, d)
            except OSError:
                shutil.copy2(s, d)
            st = os.lstat(d)
            made[d] = (st.st_dev, st.st_ino)
    return made


def _drop_carried(stage: Path, carried: dict[Path, tuple[int, int]]) -> None:
    """Remove from ``stage`` the files :func:`_link_tree` carried over that the run did
    not replace (same inode: the previous run's output), and the folders left empty:
    a failed run's folder holds only what that run wrote. (Outputs are written by
    rename, so a file the run wrote is a new inode.)"""
    for path, key in carried.items():
        try:
            st = os.lstat(path)
        except OSError:
            continue                         # the run removed it
        if (st.st_dev, st.st_ino) == key:
            with contextlib.suppress(OSError):
                path.unlink()
    for d in sorted({p.parent for p in carried}, key=lambda p: len(p.parts), reverse=True):
        while d != stage and stage in d.parents:
            try:
                d.rmdir()                    # only when empty
            except OSError:
                break
            d = d.parent


class _Lock:
    def __init__(self, path: Path, out: Path, command: str):
        self.path, self.fd = path, None
        for _ in range(5):
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as e:
                raise _os_error(e, "write in", path.parent) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = ""
                with contextlib.suppress(OSError, ValueError):
                    holder = os.pread(fd, 512, 0).decode("utf-8", "replace").strip()
                os.close(fd)
                raise NdiError(f"another ndi-studio run is writing {out}" + (f" ({holder})" if holder else ""),
                               "wait for it to finish, or give another --out") from None
            # the file may have been removed by the run that held it: lock the one in place
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except OSError:
                same = False
            if same:
                self.fd = fd
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"pid {os.getpid()}: ndi-studio {command}\n".encode(), 0)
                return
            os.close(fd)
        raise NdiError(f"could not lock {out}", "try again")

    def release(self) -> None:
        if self.fd is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.path)
            os.close(self.fd)
            self.fd = None


class Interrupted(BaseException):
    """SIGTERM, raised in the main thread so that cleanup runs (exit status 143)."""


def _recover(out: Path) -> None:
    parent, name = out.parent, out.name
    for p in sorted(parent.glob(f".{name}.old.*")):
        if not out.exists():
            os.rename(p, out)   # a swap was cut between its two renames
        else:
            _rmtree(p)
    for p in sorted(parent.glob(f".{name}.staging.*")):
        _rmtree(p)


@contextlib.contextmanager
def output_folder(out: str | os.PathLike, command: str, carry: bool = False) -> Iterator[Path]:
    """Run a command's writes as one transaction on the folder ``out`` (module
    docstring); yields the staging folder to write into. NdiError for an ``out`` that
    cannot be used (a file, under a file, read-only, locked by another run, holding
    files ndi-studio did not write)."""
    out = Path(os.path.abspath(out))
    check_target(out)
    if out.exists() and not out.is_dir():
        raise NdiError(f"--out {out} exists and is not a folder", "give a folder for the results")
    if out.exists() and not _is_ours(out):
        raise NdiError(f"--out {out} holds files ndi-studio did not write; it would be replaced",
                       "give a new or empty folder, or one an earlier ndi-studio run wrote")
    blocker = next((a for a in out.parents if a.exists()), None)
    if blocker is not None and not blocker.is_dir():
        raise NdiError(f"--out {out} lies under {blocker}, which is a file, not a folder",
                       "give --out in a folder")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise _os_error(e, "create", out.parent) from None
    lock = _Lock(out.parent / f".{out.name}.lock", out, command)
    stage, carried = None, {}
    try:
        try:
            _recover(out)
            stage = out.parent / f".{out.name}.staging.{os.getpid()}.{secrets.token_hex(4)}"
            stage.mkdir()
            if carry and out.is_dir():
                carried = _link_tree(out, stage)
        except OSError as e:
            raise _os_error(e, "write in", out.parent) from None
        try:
            yield stage
        except (KeyboardInterrupt, Interrupted):
            _rmtree(stage)
            raise
        except NdiError as e:
            failed = failed_folder(out)
            _drop_carried(stage, carried)
            kept = _keep_failed(stage, out, command, e)
            sub = (lambda t: t.replace(str(stage), str(failed)) if t else t) if kept else (lambda t: t)
            more = f"the previous result in {out} is kept" if out.exists() else None
            hint = "; ".join(h for h in (sub(e.hint), more) if h) or None
            raise NdiError(sub(e.message), hint) from None
        except BaseException as e:
            _drop_carried(stage, carried)
            _keep_failed(stage, out, command, e)
            raise
        try:
            (stage / MARKER).write_text(json.dumps({"command": command}) + "\n", encoding="utf-8")
            _swap(stage, out)
        except OSError as e:
            _rmtree(stage)
            raise _os_error(e, "write", out) from None
        _rmtree(out.parent / f"{out.name}{FAILED_SUFFIX}")
    finally:
        if stage is not None and stage.exists() and stage.name.startswith(f".{out.name}.staging."):
            _rmtree(stage)
        lock.release()


def clean_after_stopped(out: str | os.PathLike, command: str) -> bool:
    """Remove what a run on ``out`` that was killed (or crashed) left beside it: its
    staging folder, an ``.old`` cut between the renames of a swap (put back) and its
    lock file. Only when no run holds the lock now (False then: nothing touched); for
    a parent that stopped the run (the batch after a part's timeout)."""
    out = Path(os.path.abspath(out))
    if not out.parent.is_dir():
        return True
    try:
        lock = _Lock(out.parent / f".{out.name}.lock", out, command)
    except NdiError:
        return False                          # another run is writing it: its own
    try:
        _recover(out)
    except OSError:
        pass
    finally:
        lock.release()
    return True


def failed_folder(out: str | os.PathLike) -> Path:
    """Where a failed run on ``out`` leaves what it wrote (with failed_run.json)."""
    out = Path(os.path.abspath(out))
    return out.parent / f"{out.name}{FAILED_SUFFIX}"


def _swap(stage: Path, out: Path) -> None:
    if out.exists():
        old = out.parent / f".{out.name}.old.{os.getpid()}.{secrets.token_hex(4)}"
        os.rename(out, old)
        os.rename(stage, out)
        _rmtree(old)
    else:
        os.rename(stage, out)


def _keep_failed(stage: Path, out: Path, command: str, e: BaseException) -> bool:
    """Move what a failed run wrote to ``<out>.failed/`` with its failure report;
    best effort (a full disk may refuse even that: then the staging folder goes)."""
    failed = failed_folder(out)
    user = isinstance(e, (NdiError, OSError))   # the system refused a file: the CLI exits 2 for it too
    if isinstance(e, OSError) and not isinstance(e, NdiError):
        where = f" {e.filename}" if e.filename else f" under {out}"
        error, hint = f"cannot read or write{where}: {e.strerror or e}", "check the path, its permissions and the free disk space"
    else:
        error, hint = getattr(e, "message", str(e)), getattr(e, "hint", None)
    here = (lambda t: t.replace(str(stage), str(failed)) if t else t)     # where the files will be
    doc = {"command": command, "argv": [clipped(a, 1000) for a in sys.argv[1:]], "out": str(out),
           "error": clipped(here(error)), "hint": clipped(here(hint)) if hint else hint,
           "kind": "user error" if user else f"internal error ({type(e).__name__})"}
    if not user:
        doc["traceback"] = traceback.format_exception(type(e), e, e.__traceback__)[-6:]
    try:
        (stage / "failed_run.json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        _rmtree(failed)
        os.rename(stage, failed)
        return True
    except OSError:
        _rmtree(stage)
        return False


def final_path(path: str | os.PathLike, stage: Path, out: str | os.PathLike) -> str:
    """A path the command wrote under its staging folder, as it reads after the commit."""
    p = str(path)
    return str(Path(os.path.abspath(out))) + p[len(str(stage)):] if p.startswith(str(stage)) else p
