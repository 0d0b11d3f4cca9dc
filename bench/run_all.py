"""Run every benchmark script in bench/ and collect their tables into docs/benchmarks.md.

Each ``bench/bench_<topic>.py`` writes ``docs/bench/<topic>.md``; this script runs them
in name order (or only those named on the command line) and concatenates the tables
under a header that records the machine. Figures are as measured, never edited.
"""

from __future__ import annotations

import os
import platform
import posixpath
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ndi_studio.atomic import write_text  # noqa: E402


LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s]+)(\))")


def relinked(text: str) -> str:
    """A docs/bench/*.md table's relative links as they read from docs/benchmarks.md."""
    def fix(m: re.Match) -> str:
        target = m.group(2)
        if re.match(r"[a-z]+:|#|/", target):
            return m.group(0)
        return m.group(1) + posixpath.normpath(posixpath.join("bench", target)) + m.group(3)
    return LINK.sub(fix, text)


def main(argv: list[str]) -> int:
    scripts = sorted((ROOT / "bench").glob("bench_*.py"))
    if argv == ["--collect"]:  # only gather the tables the scripts wrote last
        scripts = []
    elif argv:
        scripts = [s for s in scripts if s.stem.removeprefix("bench_") in argv]
    failed = []
    for s in scripts:
        print(f"== {s.name}", flush=True)
        t = time.perf_counter()
        r = subprocess.run([sys.executable, str(s)], cwd=ROOT)
        print(f"   {s.name}: exit {r.returncode} in {time.perf_counter() - t:.1f} s", flush=True)
        if r.returncode:
            failed.append(s.name)
    parts = [
        "# Benchmarks\n",
        "Measured by `make bench` (`bench/run_all.py`), which runs every `bench/bench_*.py`.",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"{platform.system()} {platform.release()}.\n",
    ]
    for md in sorted((ROOT / "docs" / "bench").glob("*.md")):
        parts.append(relinked(md.read_text(encoding="utf-8")).rstrip() + "\n")
    write_text(ROOT / "docs" / "benchmarks.md", "\n".join(parts))
    print(f"wrote {ROOT / 'docs' / 'benchmarks.md'}")
    if failed:
        print("failed: " + ", ".join(failed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
