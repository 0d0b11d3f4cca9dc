"""Atomic file output: write to a temporary name in the same folder, then rename.

A crash or an error half-way never leaves a truncated file under the final name.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path
from typing import Callable, Iterator


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    The temporary file keeps the suffix of ``path`` so writers that choose a format
    from the extension (Open3D, matplotlib) still work. On error it is removed.
    """
    path = Path(path)
    check_target(path, "the output file")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)  # mkstemp makes 0600; outputs are ordinary files
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def check_target(path: str | os.PathLike, what: str = "--out") -> None:
    """NdiError when ``path`` cannot be written as asked, before any work is done: a
    symbolic link that leads nowhere (a loop, a missing target), or a path under a
    file. (The system would say "File exists" or "Not a directory" at the end.)"""
    from .errors import NdiError

    path = Path(os.path.abspath(path))
    for p in (path, *path.parents):
        if os.path.islink(p) and not p.exists():
            raise NdiError(f"{what} {path}: {p} is a symbolic link that leads nowhere (a loop or a missing target)",
                           "give a real folder, or remove the link")
        if p != path and p.exists():
            if not p.is_dir():
                raise NdiError(f"{what} {path} lies under {p}, which is a file, not a folder",
                               "give a path in a folder")
            break


def write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (LF line endings, as given)."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding=encoding, newline="") as fh:
            fh.write(text)
    return Path(path)


def write_with(path: str | os.PathLike, writer: Callable[[Path], object],
               check: Callable[[Path], str | None] | None = None) -> Path:
    """Call ``writer(tmp_path)`` and rename the result onto ``path``.

    ``writer`` may return False (Open3D's convention) to signal failure. ``check(tmp)``
    reads what was written back and returns a problem (or None): Open3D's writers can
    report success for a file a full disk cut short, so nothing is renamed into place
    unverified.
    """
    from .errors import NdiError

    with atomic_path(path) as tmp:
        ok = writer(tmp)
        if ok is False or not tmp.exists() or tmp.stat().st_size == 0:
            raise NdiError(f"could not write {path}{_disk_state(tmp)}",
                           "check that the folder is writable, the disk not full, and the format supported")
        problem = check(tmp) if check is not None else None
        if problem:
            raise NdiError(f"could not write {path}{_disk_state(tmp)}: {problem}",
                           "free disk space and try again" if _disk_full(tmp) else
                           "check that the disk is not full and try again")
    return Path(path)


@contextlib.contextmanager
def native_stderr_silenced() -> Iterator[None]:
    """Send file descriptor 2 to /dev/null for the duration: Open3D's PLY writer (rply)
    prints one line per failed element on a full disk, hundreds of lines the
    read-back check of :func:`write_with` then sums up in one message."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
        null = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        yield
        return
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)


def _free_bytes(path: Path) -> int | None:
    try:
        st = os.statvfs(path.parent)
    except OSError:
        return None
    return st.f_bavail * st.f_frsize


def _disk_full(path: Path) -> bool:
    free = _free_bytes(path)
    return free is not None and free < 1 << 20


def _disk_state(path: Path) -> str:
    """' (No space left on device: 0 KB free)' when the disk is (nearly) full, else ''."""
    free = _free_bytes(path)
    if free is None or free >= 1 << 20:
        return ""
    return f" (No space left on device: {free // 1024} KB free)"
