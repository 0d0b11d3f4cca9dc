"""Planned samples built once per test run and shared by the files that only read them.

A build is a chain of ``ndi-studio`` command lines (each a tuple of words) run in one
folder: ``{d}`` in a word is that folder. The folder is named by a hash of the exact
command lines, so two files asking for the same commands get the same folder, and a
different flag is a different build. The folders lie beside the test run's basetemp:
under pytest-xdist, ``getbasetemp().parent`` is the run's basetemp, common to its
workers; without xdist, the run's own basetemp (never a folder shared between runs,
so no build outlives the code that made it).

A build runs under an exclusive ``fcntl.flock`` of its lock file, in its own folder (the
outputs may name where they were written), and is marked done (``.built.json``) when every
command has exited 0; a folder without the mark is removed and built again: two workers
never build the same thing twice and never read a half-written one. Tests must only read a build; a test
that writes or modifies takes a copy (:func:`copy_of`).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
from pathlib import Path

from ndi_studio.cli import main

Commands = tuple[tuple[str, ...], ...]


def build_root(tmp_path_factory) -> Path:
    """The folder holding this run's builds (common to the xdist workers of one run)."""
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "built"
    root.mkdir(parents=True, exist_ok=True)
    return root


def build_key(commands: Commands) -> str:
    return hashlib.sha256(json.dumps([list(c) for c in commands]).encode()).hexdigest()[:16]


def build(root: Path, commands: Commands) -> Path:
    """The folder where ``commands`` ran (in order, each exiting 0): built now unless
    this run has built it already."""
    commands = tuple(tuple(str(w) for w in c) for c in commands)
    key = build_key(commands)
    final = root / key
    with open(root / f"{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)            # released when the file closes
        if (final / ".built.json").is_file():
            return final
        shutil.rmtree(final, ignore_errors=True)    # a build that failed or whose worker died
        final.mkdir()
        for c in commands:
            rc = main([w.replace("{d}", str(final)) for w in c])
            if rc != 0:
                raise AssertionError(f"building {key}: `ndi-studio {' '.join(c)}` exited {rc}")
        (final / ".built.json").write_text(json.dumps([list(c) for c in commands], indent=1))
    return final


def copy_of(folder: Path, dest: Path) -> Path:
    """A private copy of a build (or a part of it) for a test that writes or modifies."""
    shutil.copytree(folder, dest, symlinks=True, ignore=shutil.ignore_patterns(".built.json"))
    return dest


#: the sample plate scanned at 2 mm (11574 points) with its true surface: plate.ply, plate_truth.ply
PLATE_SCAN = (("sample", "plate", "--out", "{d}/plate.ply", "--truth", "{d}/plate_truth.ply", "--spacing", "2.0"),)
#: the sample stiffener scanned at 2 mm: stiffener.ply
STIFFENER_SCAN = (("sample", "stiffener", "--out", "{d}/stiffener.ply", "--spacing", "2.0"),)
#: PLATE_SCAN planned without pictures, meshed at 2 mm: plan/
PLATE_PLAN = PLATE_SCAN + (("plan", "{d}/plate.ply", "--out", "{d}/plan", "--no-picture", "--mesh-spacing", "2"),)
