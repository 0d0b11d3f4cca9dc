"""The nightly batch on one machine: 12 sample scans through ``ndi-studio batch`` with
``--jobs 1``, ``--jobs 2`` and a two-worker LocalCluster (``--scheduler local:2``).

    python bench/bench_batch.py [--spacing 1.0] [--out docs/bench/batch.md]

The scans: the six samples at two scanner seeds (``sample NAME --seed S --spacing``).
Each configuration runs once into a fresh output folder (a whole command, wall clock);
the table gives the time, the parts planned and failed, and the speed-up over
``--jobs 1``. Also checks that the three configurations wrote the same plan.json bytes.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ("plate", "airfoil", "nosecone", "stiffener", "taper", "plate_hole")
CONFIGS = (("--jobs 1", ["--jobs", "1"]), ("--jobs 2", ["--jobs", "2"]),
           ("LocalCluster, 2 workers", ["--scheduler", "local:2"]))


def _commit() -> str:
    from bench_scale import _commit as commit   # this folder is on sys.path when a bench runs

    return commit()


def _cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ndi_studio", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT)


def _plans(out: Path) -> dict[str, str]:
    return {p.parent.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(out.glob("*/plan.json"))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, default=1.0, help="scan point spacing, mm")
    ap.add_argument("--out", default=str(ROOT / "docs" / "bench" / "batch.md"))
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        inbox = Path(tmp) / "inbox"
        inbox.mkdir()
        for name in SAMPLES:
            for seed in (0, 1):
                r = _cli("sample", name, "--out", inbox / f"{name}_s{seed}.ply", "--seed", seed, "--spacing", a.spacing)
                assert r.returncode == 0, r.stderr
        rows, plans = [], {}
        for label, flags in CONFIGS:
            out = Path(tmp) / label.replace(" ", "_").replace(",", "")
            t0 = time.perf_counter()
            r = _cli("batch", inbox, "--out", out, *flags)
            dt = time.perf_counter() - t0
            doc = json.loads((out / "summary.json").read_text())
            rows.append((label, dt, doc["ok"], doc["failed"], r.returncode))
            plans[label] = _plans(out)
            print(f"{label}: {dt:.1f} s, {doc['ok']} ok, {doc['failed']} failed", flush=True)
    same = all(p == plans[CONFIGS[0][0]] for p in plans.values())
    base = rows[0][1]
    lines = ["# The nightly batch on one machine", "",
             f"12 sample scans (the six samples, scanner seeds 0 and 1, {a.spacing:g} mm spacing) through "
             "`ndi-studio batch`, each configuration once into a fresh folder (wall clock of the whole command; "
             f"{os.cpu_count()} cores, {platform.processor() or platform.machine()}; commit {_commit()}). "
             f"`python bench/bench_batch.py --spacing {a.spacing:g}`.", "",
             "| configuration | time | planned | failed | speed-up |", "| --- | --- | --- | --- | --- |"]
    for label, dt, ok, failed, _ in rows:
        lines.append(f"| {label} | {dt:.1f} s | {ok} | {failed} | {base / dt:.2f} |")
    lines += ["", f"plan.json of every part byte-identical across the three: **{'yes' if same else 'NO'}**.", ""]
    Path(a.out).write_text("\n".join(lines))
    print("\n".join(lines))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
