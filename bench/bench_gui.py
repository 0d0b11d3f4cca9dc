"""The window on a software renderer: is it responsive, and what does it cost?

    python bench/bench_gui.py [--parts plate,plate_hole] [--spacing 0.5] [--repeats 3] [--out docs/bench/gui.md]

The scans: ``ndi-studio sample PART --spacing 0.5`` (full-resolution 0.5 mm scans).
Two runs of the same steps — scan, mesh, segment, plan, refine, robot, export — each
in a fresh process, ``--repeats`` times:

* **window**: ``ndi-studio gui SCAN --script mesh,segment,plan,refine,robot,export
  --shots DIR`` on a virtual screen (Xvfb; Filament's OpenGL backend on Mesa's
  llvmpipe). After every
  step the window waits until a screen grab shows the frame drawn after the step's
  result was uploaded (the status bar's marker shade) and saves that picture;
  ``DIR/shots.json`` gives, per step, its own compute time and the seconds from its
  end until its result was on the screen.
* **no window**: the same steps through the same session object
  (:class:`ndi_studio.gui.session.Session`) in a plain process.

Targets (issue 26): no stalled run; each step's result on screen within 5 s of the
step's own compute; the scripted window run at most 1.3 × the run without a window.
Medians of the repeats; wall seconds from outside the process.

A window run that does not finish within ``--run-timeout`` (no new frame reaches the
screen) is counted as stalled after the last step whose picture was saved; the table
gives per step how many runs got its picture, and the wall-time ratio is over the runs
that finished.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ndi_studio.atomic import write_text  # noqa: E402

STEPS = ("mesh", "segment", "plan", "refine", "robot", "export")
SHOWN_TARGET_S = 5.0
RATIO_TARGET = 1.3


def headless(scan: str, out: str) -> None:
    """The steps without a window (run in a child process by :func:`main`)."""
    from ndi_studio.gui.session import Session
    from ndi_studio.job.options import PlanOptions

    s = Session(options=PlanOptions(picture=False), out_dir=out)
    for step, kw in (("scan", {"path": scan}), *((st, {}) for st in STEPS)):
        r = s.run(step, **kw)
        if not r.ok:
            raise SystemExit(f"{step} failed: {r.error}")


def _xvfb() -> tuple[subprocess.Popen, str]:
    exe = shutil.which("Xvfb")
    if exe is None:
        raise SystemExit("Xvfb is missing: run `make setup`")
    r, w = os.pipe()
    proc = subprocess.Popen([exe, "-displayfd", str(w), "-screen", "0", "1600x1000x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    number = os.read(r, 64).decode().strip()
    os.close(r)
    return proc, f":{number}"


def _timed(cmd: list[str], env: dict, cwd: Path, timeout: float) -> tuple[float, subprocess.CompletedProcess]:
    t = time.monotonic()
    r = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    return time.monotonic() - t, r


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", default="plate,plate_hole", help="comma-separated sample parts")
    ap.add_argument("--spacing", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--size", default="1440x900")
    ap.add_argument("--run-timeout", type=float, default=600.0, help="seconds a window run may take")
    ap.add_argument("--out", default=str(ROOT / "docs" / "bench" / "gui.md"))
    ap.add_argument("--headless", nargs=2, metavar=("SCAN", "OUT"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.headless:
        headless(*a.headless)
        return 0
    work = Path(tempfile.mkdtemp(prefix="bench_gui_"))
    print(f"working in {work}", file=sys.stderr)
    import open3d

    lines = ["## The window on a software renderer (`bench/bench_gui.py`)", "",
             f"Open3D {open3d.__version__}, Filament's OpenGL backend on Mesa's llvmpipe; window {a.size} on "
             f"Xvfb; {platform.processor() or platform.machine()}, {os.cpu_count()} cores; {a.repeats} runs per "
             "part, medians.", ""]
    stalled_all = 0
    xvfb, display = _xvfb()
    try:
        for part in a.parts.split(","):
            part_lines, stalled = _bench_part(a, part, work, display)
            lines += part_lines
            stalled_all += stalled
    finally:
        xvfb.terminate()
    n_runs = a.repeats * len(a.parts.split(","))
    lines += [f"Stalled window runs, all parts: **{stalled_all} of {n_runs}** (target 0).", "",
              "The window run includes a screen grab after every step (waiting for the frame that shows "
              "it), which a technician's run does not.", ""]
    write_text(a.out, "\n".join(lines))
    print("\n".join(lines))
    return 0


def _bench_part(a, part: str, work: Path, display: str) -> tuple[list[str], int]:
    """Window and headless runs of one sample part; its table lines and stalled runs."""
    scan = work / f"{part}.ply"
    subprocess.run([sys.executable, "-m", "ndi_studio", "sample", part, "--out", str(scan), "--spacing",
                    str(a.spacing)], check=True, capture_output=True)
    env = dict(os.environ, DISPLAY=display)
    walls: dict[str, list[float]] = {"window": [], "no window": []}
    shown: dict[str, list[float]] = {s: [] for s in STEPS}
    compute: dict[str, list[float]] = {s: [] for s in STEPS}
    stalls: list[str] = []
    for k in range(a.repeats):
        shots = work / f"{part}_shots{k}"
        dt, r = _timed([sys.executable, "-m", "ndi_studio.cli.gui", str(scan), "--out", str(work / f"{part}_w{k}"),
                        "--script", ",".join(STEPS), "--shots", str(shots), "--size", a.size,
                        "--timeout", f"{a.run_timeout:g}"], env, work, a.run_timeout + 120)
        records = json.loads((shots / "shots.json").read_text()) if (shots / "shots.json").is_file() else []
        for rec in records:
            if rec["item"] in shown:
                shown[rec["item"]].append(rec["seconds_to_shown"] if rec["shown"] else float("inf"))
                compute[rec["item"]].append(rec["step_seconds"])
        if r.returncode == 0:
            walls["window"].append(dt)
        elif any(k in r.stdout + r.stderr for k in ("did not finish within", "did not reach the screen")):
            done = [rec["item"] for rec in records if rec["shown"]]
            stalls.append(done[-1] if done else "start")
            print(f"{part} run {k + 1}: the window stalled after {stalls[-1]}", file=sys.stderr)
        else:
            print(r.stdout[-3000:], r.stderr[-3000:], file=sys.stderr)
            raise SystemExit(f"the window run failed (exit {r.returncode})")
        dt, r = _timed([sys.executable, str(Path(__file__).resolve()), "--headless", str(scan),
                        str(work / f"{part}_h{k}")], env, work, 1600)
        if r.returncode != 0:
            raise SystemExit(f"the run without a window failed: {r.stderr[-2000:]}")
        walls["no window"].append(dt)
        print(f"{part} run {k + 1}: window {walls['window'][-1:]} s, no window {dt:.1f} s", file=sys.stderr)
    return _table(a, part, scan, walls, shown, compute, stalls), len(stalls)


def _table(a, part: str, scan: Path, walls: dict, shown: dict, compute: dict, stalls: list[str]) -> list[str]:
    """The markdown tables of one part's measurements."""
    med = {k: (statistics.median(v) if v else float("nan")) for k, v in walls.items()}
    ratio = med["window"] / med["no window"]
    lines = [f"### `ndi-studio sample {part} --spacing {a.spacing:g}` ({_points(scan):,} points)", "",
             "| step | runs with its picture | its compute (s) | then on screen after (s) | target ≤ 5 s |",
             "| --- | ---: | ---: | ---: | --- |"]
    for s in STEPS:
        ok = [w for w in shown[s] if w != float("inf")]
        if not compute[s]:
            lines.append(f"| {s} | 0 of {a.repeats} | – | – | not measured |")
            continue
        c = statistics.median(compute[s])
        w = f"{statistics.median(ok):.1f} (max {max(ok):.1f})" if ok else "never (stalled)"
        met = bool(ok) and len(ok) == len(shown[s]) and max(ok) <= SHOWN_TARGET_S
        lines.append(f"| {s} | {len(ok)} of {a.repeats} | {c:.1f} | {w} | {'met' if met else 'missed'} |")
    verdict = "not measured: no window run finished" if not walls["window"] else \
        f"{'met' if ratio <= RATIO_TARGET else 'missed'}: target ≤ {RATIO_TARGET}"
    lines += ["", "| run of scan → export | runs | wall (s) |", "| --- | ---: | ---: |",
              f"| scripted window (`ndi-studio gui --script … --shots`) | {len(walls['window'])} finished | "
              f"{med['window']:.1f} |",
              f"| same steps, no window | {len(walls['no window'])} | {med['no window']:.1f} |",
              f"| ratio | | {ratio:.2f} ({verdict}) |", ""]
    if stalls:
        lines += [f"Stalled window runs (no new frame on the screen within 120 s, or the run not done within "
                  f"--run-timeout {a.run_timeout:g} s): "
                  f"{len(stalls)} of {a.repeats}, after " + ", ".join(stalls) + ".", ""]
    else:
        lines += [f"Stalled window runs: 0 of {a.repeats}.", ""]
    return lines


def _points(path: Path) -> int:
    import open3d as o3d

    return len(o3d.io.read_point_cloud(str(path)).points)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
