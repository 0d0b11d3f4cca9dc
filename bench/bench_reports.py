"""Reports a person reads: warnings per report and the longest log line, on every sample
part and on generated parts.

    python bench/bench_reports.py [--seeds 100-111] [--spacing 0.5] [--out docs/bench/reports.md]

Each part: ``ndi-studio sample NAME --spacing S`` (generated: ``sample random --seed N``),
then ``ndi-studio -v plan SCAN --out DIR`` (INFO logging); the table gives
``report.json: warnings`` (entries; target ≤ 20), the filled data gaps and pinholes,
and the longest line the run logged (target ≤ 1,000 characters).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ndi_studio.atomic import write_text  # noqa: E402

SAMPLES = ("plate", "airfoil", "nosecone", "stiffener", "taper", "plate_hole")


def _cli(*args) -> list[str]:
    return [sys.executable, "-m", "ndi_studio", *map(str, args)]


def _seeds(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b or a) + 1))


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="100-111", help="generated parts' seeds (a range)")
    ap.add_argument("--spacing", type=float, default=0.5)
    ap.add_argument("--noise", type=float, default=0.05)
    ap.add_argument("--out", default=str(ROOT / "docs" / "bench" / "reports.md"))
    a = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="bench_reports_"))
    parts = [(n, ["sample", n]) for n in SAMPLES] + [(f"random {s}", ["sample", "random", "--seed", s])
                                                     for s in _seeds(a.seeds)]
    rows = []
    for name, args in parts:
        scan = work / (name.replace(" ", "_") + ".ply")
        subprocess.run(_cli(*args, "--out", scan, "--spacing", a.spacing, "--noise", a.noise), check=True,
                       capture_output=True, cwd=ROOT)
        out = work / (name.replace(" ", "_") + "_plan")
        r = subprocess.run(_cli("-v", "plan", scan, "--out", out, "--no-picture"), capture_output=True, text=True,
                           cwd=ROOT)
        log = r.stdout + r.stderr
        longest = max((len(ln) for ln in log.splitlines()), default=0)
        rep_path = out / "report.json"
        if not rep_path.is_file():
            rep_path = out.parent / f"{out.name}.failed" / "report.json"
        rep = json.loads(rep_path.read_text()) if rep_path.is_file() else {}
        repair = (rep.get("pipeline") or {}).get("mesh", {}).get("repair", {})
        rows.append((name, r.returncode, len(rep.get("warnings", [])), len(rep.get("filled_gaps", [])),
                     repair.get("pinholes_filled"), longest))
        print(rows[-1], file=sys.stderr)
    worst_w = max(r[2] for r in rows)
    worst_l = max(r[5] for r in rows)
    lines = ["## Reports a person reads (`bench/bench_reports.py`)", "",
             f"Every sample part and generated parts (seeds {a.seeds}), scanned at {a.spacing:g} mm with "
             f"{a.noise:g} mm noise, planned by `ndi-studio -v plan`; "
             f"{platform.machine()}, {os.cpu_count()} cores.", "",
             "| part | exit | warnings | data gaps | pinholes filled | longest log line (chars) |",
             "| --- | ---: | ---: | ---: | ---: | ---: |"]
    lines += [f"| {n} | {c} | {w} | {g} | {p} | {ln} |" for n, c, w, g, p, ln in rows]
    lines += ["", f"Most warnings in one report: **{worst_w}** (target ≤ 20: {'met' if worst_w <= 20 else 'missed'}); "
              f"longest log line: **{worst_l}** characters (target ≤ 1,000: "
              f"{'met' if worst_l <= 1000 else 'missed'}).", ""]
    write_text(a.out, "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
