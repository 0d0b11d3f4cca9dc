"""Scale: one part scanned at four densities, scan → RAPID, time per stage and peak memory.

    python bench/bench_scale.py [--part airfoil] [--sizes 50000,200000,800000,3000000]
                                [--repeats 3] [--out docs/bench/scale.md]
    python bench/bench_scale.py --profile 200000     # the profile section only

The scans: ``ndi-studio sample PART --seed 0`` at the scanner spacing that gives about
each size (the count at 0.5 mm, measured, scaled by the square of the spacing). Each
is planned ``--repeats`` times by a whole ``ndi-studio plan SCAN --out DIR`` (the
command a technician runs: import, clean, mesh, segment, plan, refine, judge, robot
fit, IK, RAPID, pictures), each in a fresh process whose peak resident memory is read
from the kernel (``getrusage(RUSAGE_CHILDREN)`` of a one-child wrapper). Stage times
are the run's own (``report.json: seconds``); the table gives their medians, and each
stage's growth exponent: the slope of log(time) against log(points) over the sizes (1
is linear; n log n reads about 1.1 over this range; 0 is a stage that does not grow
with the scan, because the scan is thinned to the mesh spacing before meshing).

Then the judge alone (``ndi-studio evaluate``): the part's true surface subdivided to
over 1,000,000 triangles with a plan of 10,000 points (the largest scan's plan, each
pass resampled at equal arc length), and with one pass of 1,000,000 points.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ndi_studio.atomic import write_text  # noqa: E402

#: report.json seconds keys → the stage names of the table, in pipeline order
STAGES = (("import_s", "import"), ("clean_s", "clean"), ("mesh_s", "mesh"), ("segment_s", "segment"),
          ("plan_s", "plan"), ("refine_s", "refine"), ("judge_s", "judge"), ("robot_fit_s", "robot fit"),
          ("post_ik_s", "IK"), ("post_rapid_s", "RAPID"), ("picture_s", "pictures"))

#: run a command as the only child and print its wall seconds and peak RSS (KiB)
_WRAP = ("import os, resource, subprocess, sys, time\n"
         "t = time.perf_counter()\n"
         "try:\n"
         "    r = subprocess.run(sys.argv[1:], capture_output=True, timeout=float(os.environ['BENCH_TIMEOUT']))\n"
         "    code, err = r.returncode, r.stderr\n"
         "except subprocess.TimeoutExpired:\n"
         "    code, err = 'timeout', b''\n"
         "dt = time.perf_counter() - t\n"
         "sys.stderr.buffer.write(err[-4000:])\n"
         "print(code, dt, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n")


def _measured(cmd: list, timeout: float = 1800.0) -> tuple[int | str, float, float]:
    """(exit code or "timeout", wall seconds, peak resident MB) of ``cmd`` run in a fresh
    process, killed after ``timeout`` seconds."""
    r = subprocess.run([sys.executable, "-c", _WRAP, *map(str, cmd)], capture_output=True, text=True, cwd=ROOT,
                       env=dict(os.environ, BENCH_TIMEOUT=str(timeout)))
    code, dt, kib = r.stdout.split()
    if code != "0":
        print(r.stderr, file=sys.stderr)
    return (int(code) if code.lstrip("-").isdigit() else code), float(dt), int(kib) / 1024.0


def _cli(*args) -> list:
    return [sys.executable, "-m", "ndi_studio", *map(str, args)]


def _points_in(ply: Path) -> int:
    with open(ply, "rb") as f:
        for line in f:
            if line.startswith(b"element vertex"):
                return int(line.split()[2])
    raise ValueError(f"{ply}: no vertex count")


def _sample(part: str, spacing: float, out: Path, truth: Path | None = None) -> int:
    extra = ["--truth", truth] if truth else []
    r = subprocess.run(_cli("sample", part, "--out", out, "--spacing", f"{spacing:.6f}", "--seed", 0, *extra),
                       capture_output=True, text=True, cwd=ROOT)
    if r.returncode:
        raise SystemExit(f"sample failed: {r.stderr}")
    return _points_in(out)


def _exponent(ns: list[float], ts: list[float]) -> float | None:
    ok = [(n, t) for n, t in zip(ns, ts) if t > 0]
    if len(ok) < 2:
        return None
    x, y = np.log([n for n, _ in ok]), np.log([t for _, t in ok])
    return float(np.polyfit(x, y, 1)[0])


def _resampled(plan: dict, total: int) -> dict:
    """``plan`` with every pass resampled at equal arc length so that the plan holds
    about ``total`` points (poses and scan flags of the nearest earlier point)."""
    passes = [p for s in plan["segments"] for p in s["passes"]]
    lengths = [float(np.linalg.norm(np.diff(np.asarray(p["points"]), axis=0), axis=1).sum()) for p in passes]
    step = sum(lengths) / max(total - len(passes), 1)
    for s in plan["segments"]:
        for p in s["passes"]:
            pts = np.asarray(p["points"], dtype=float)
            c = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
            u = np.linspace(0.0, c[-1], max(2, int(round(c[-1] / step)) + 1))
            j = np.clip(np.searchsorted(c, u, side="right") - 1, 0, len(pts) - 1)
            p["points"] = np.column_stack([np.interp(u, c, pts[:, a]) for a in range(3)]).tolist()
            p["quats"] = [p["quats"][k] for k in j]
            p["scan"] = [p["scan"][k] for k in j]
    return plan


def _one_long_pass(plan: dict, n: int) -> dict:
    """The plan's longest pass alone, resampled to ``n`` points."""
    best = max((p for s in plan["segments"] for p in s["passes"]), key=lambda p: len(p["points"]))
    seg = dict(plan["segments"][0], passes=[best])
    one = dict(plan, segments=[seg])
    return _resampled(json.loads(json.dumps(one)), n)


def _plan_points(plan: dict) -> int:
    return sum(len(p["points"]) for s in plan["segments"] for p in s["passes"])


def _scale_rows(part: str, sizes: list[int], repeats: int, tmp: Path):
    ref = _sample(part, 0.5, tmp / "ref.ply")
    rows, last_out = [], None
    for target in sizes:
        scan = tmp / f"scan_{target}.ply"
        n = _sample(part, 0.5 * math.sqrt(ref / target), scan)
        runs = []
        for k in range(repeats):
            out = tmp / f"out_{target}_{k}"
            code, wall, mb = _measured(_cli("plan", scan, "--out", out))
            rep = json.loads((out / "report.json").read_text()) if (out / "report.json").is_file() else {}
            runs.append((code, wall, mb, rep.get("seconds", {})))
            last_out = out
        med = {key: statistics.median(r[3].get(key, 0.0) for r in runs) for key, _ in STAGES}
        rows.append({"target": target, "points": n, "codes": [r[0] for r in runs],
                     "wall": statistics.median(r[1] for r in runs), "wall_min": min(r[1] for r in runs),
                     "wall_max": max(r[1] for r in runs), "peak_mb": statistics.median(r[2] for r in runs),
                     "stages": med, "rapid": (last_out / "rapid").is_dir()})
        print(f"{n:>9,} points: {rows[-1]['wall']:.1f} s, {rows[-1]['peak_mb']:.0f} MB", flush=True)
    return rows, last_out


def _judge_rows(part: str, plan_dir: Path, repeats: int, tmp: Path, timeout: float):
    import open3d as o3d

    _sample(part, 0.5, tmp / "truth_scan.ply", truth=tmp / "truth.ply")
    truth = o3d.io.read_triangle_mesh(str(tmp / "truth.ply"))
    fine = truth.subdivide_midpoint(number_of_iterations=2)
    o3d.io.write_triangle_mesh(str(tmp / "truth_fine.ply"), fine)
    plan = json.loads((plan_dir / "plan.json").read_text())
    cases = [("10,000-point plan", _resampled(json.loads(json.dumps(plan)), 10_000)),
             ("one pass of 1,000,000 points", _one_long_pass(plan, 1_000_000))]
    rows = []
    for label, p in cases:
        path = tmp / f"plan_{len(rows)}.json"
        path.write_text(json.dumps(p))
        runs = [_measured(_cli("evaluate", tmp / "truth_fine.ply", path), timeout) for _ in range(repeats)]
        rows.append({"case": label, "triangles": len(fine.triangles), "points": _plan_points(p),
                     "codes": [r[0] for r in runs], "wall": statistics.median(r[1] for r in runs),
                     "peak_mb": statistics.median(r[2] for r in runs)})
        print(f"judge, {label}: {rows[-1]['wall']:.1f} s {rows[-1]['codes']}", flush=True)
    return rows


def _commit() -> str:
    """The checkout's commit (with "+changes" when its tree differs), or "unknown"."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, cwd=ROOT).stdout.strip()
        return head + ("+changes" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _table(part: str, rows, judge_rows, repeats: int) -> str:
    ns = [r["points"] for r in rows]
    head = ["stage"] + [f"{n:,} pts" for n in ns] + ["growth exponent"]
    lines = [
        "# Scale benchmark",
        "",
        f"`bench/bench_scale.py` at commit {_commit()} on {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}: the {part} sample scanned at {len(rows)} densities, each planned "
        f"{repeats} times by a whole `ndi-studio plan SCAN --out DIR` in a fresh process. Seconds are the "
        "median of the runs (stage times from `report.json: seconds`); peak memory is the process's "
        "maximum resident set. Growth exponent: slope of log(time) against log(points).",
        "",
        "| " + " | ".join(head) + " |",
        "| --- | " + " | ".join("---:" for _ in head[1:]) + " |",
    ]
    for key, name in STAGES:
        ts = [r["stages"][key] for r in rows]
        e = _exponent(ns, ts)
        lines.append(f"| {name} | " + " | ".join(f"{t:.2f}" for t in ts) + f" | {'' if e is None else f'{e:.2f}'} |")
    walls = [r["wall"] for r in rows]
    e = _exponent(ns, walls)
    lines.append("| **scan → RAPID, whole command (s)** | " + " | ".join(
        f"**{r['wall']:.1f}** ({r['wall_min']:.1f}–{r['wall_max']:.1f})" for r in rows) + f" | {'' if e is None else f'{e:.2f}'} |")
    pk = [r["peak_mb"] for r in rows]
    lines.append("| **peak memory (MB)** | " + " | ".join(f"**{m:,.0f}**" for m in pk) +
                 f" | {'' if _exponent(ns, pk) is None else f'{_exponent(ns, pk):.2f}'} |")
    lines.append("| RAPID written, exit codes | " + " | ".join(
        f"{'yes' if r['rapid'] else 'no'}, {r['codes']}" for r in rows) + " | |")
    lines += ["", "The judge alone (`ndi-studio evaluate`, whole command, median of the runs):", "",
              "| case | surface triangles | plan points | seconds | peak memory (MB) | exit codes |",
              "| --- | ---: | ---: | ---: | ---: | --- |"]
    for r in judge_rows:
        lines.append(f"| {r['case']} | {r['triangles']:,} | {r['points']:,} | {r['wall']:.1f} | "
                     f"{r['peak_mb']:,.0f} | {r['codes']} |")
    return "\n".join(lines) + "\n"


#: the stage functions of the job (``report.json: seconds`` names them too)
_STAGE_FUNCS = (("steps.py", "load"), ("steps.py", "mesh"), ("steps.py", "segment"), ("steps.py", "plan"),
                ("steps.py", "refine"), ("steps.py", "fit"), ("steps.py", "judge"), ("export.py", "export"),
                ("export.py", "draw_pictures"), ("export.py", "_post"))
PROFILE_HEADING = "## Profile"


def _profile(part: str, n: int, tmp: Path, top: int = 25) -> str:
    """One whole ``ndi-studio plan`` of the ~n-point scan under cProfile: per stage its
    cumulative seconds, and the functions with the most cumulative and own time."""
    import pstats

    spacing = 0.5 * math.sqrt(_points_in(_scan(part, 0.5, tmp)) / n)
    scan = tmp / f"prof_{n}.ply"
    pts = _sample(part, spacing, scan)
    prof = tmp / "plan.prof"
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "cProfile", "-o", str(prof), "-m", "ndi_studio", "plan", str(scan),
                        "--out", str(tmp / "prof_out")], capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t
    st = pstats.Stats(str(prof))
    rows = st.stats  # (file, line, name) -> (cc, nc, tt, ct, callers)
    total = max(v[3] for v in rows.values())

    def short(key):
        f, line, name = key
        f = f.replace(str(ROOT) + "/", "")
        f = f.split("site-packages/")[-1]
        return f"{f}:{line} {name}"

    stage_lines = []
    for fname, func in _STAGE_FUNCS:
        hits = [(k, v) for k, v in rows.items() if k[0].endswith(f"job/{fname}") and k[2] == func]
        if hits:
            k, v = max(hits, key=lambda kv: kv[1][3])
            stage_lines.append(f"| {func} | {v[3]:.2f} | {v[1]} |")
    cum = sorted(((v[3], k) for k, v in rows.items() if "ndi_studio" in k[0]), reverse=True)[:top]
    own = sorted(((v[2], k) for k, v in rows.items()), reverse=True)[:top]
    out = [PROFILE_HEADING, "",
           f"`bench/bench_scale.py --profile {n}` at commit {_commit()}: one `ndi-studio plan` of the {part} scan "
           f"at {pts:,} points under "
           f"cProfile (exit {r.returncode}; {wall:.1f} s wall under the profiler, {total:.1f} s profiled; "
           "the profiler slows Python-heavy code more than native code). Time spent in a child process "
           "(the render child of the pictures, a worker) or in a thread (the pictures are drawn in threads) is not profiled: only the waits for it.", "",
           "| stage function | cumulative s | calls |", "| --- | ---: | ---: |", *stage_lines, "",
           f"The {top} functions of NDI Studio with the most cumulative time:", "",
           "| cumulative s | function |", "| ---: | --- |", *[f"| {c:.2f} | `{short(k)}` |" for c, k in cum], "",
           f"The {top} functions (any library) with the most own time:", "",
           "| own s | function |", "| ---: | --- |", *[f"| {c:.2f} | `{short(k)}` |" for c, k in own], ""]
    return "\n".join(out)


def _scan(part: str, spacing: float, tmp: Path) -> Path:
    out = tmp / f"probe_{spacing:.3f}.ply"
    if not out.exists():
        _sample(part, spacing, out)
    return out


def _with_section(path: Path, section: str) -> str:
    """The file's text with its profile section replaced by ``section`` (appended when absent)."""
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    head = text.split(PROFILE_HEADING)[0].rstrip("\n")
    return (head + "\n\n" if head else "") + section


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", type=int, metavar="POINTS",
                    help="only profile one plan of a scan of about this many points, into the --out file's "
                         "profile section")
    ap.add_argument("--part", default="airfoil")
    ap.add_argument("--sizes", default="50000,200000,800000,3000000")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--judge-repeats", type=int, default=1)
    ap.add_argument("--judge-timeout", type=float, default=600.0, help="seconds before an evaluate run is killed")
    ap.add_argument("--out", default=str(ROOT / "docs" / "bench" / "scale.md"))
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    if a.profile:
        with tempfile.TemporaryDirectory() as tmp:
            section = _profile(a.part, a.profile, Path(tmp))
        write_text(a.out, _with_section(Path(a.out), section))
        print(section)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        rows, last = _scale_rows(a.part, [int(s) for s in a.sizes.split(",")], a.repeats, Path(tmp))
        judge_rows = _judge_rows(a.part, last, a.judge_repeats, Path(tmp), a.judge_timeout)
    text = _table(a.part, rows, judge_rows, a.repeats)
    old = Path(a.out).read_text(encoding="utf-8") if Path(a.out).exists() else ""
    if "\n## " in old:                               # keep every later section (the profile, notes)
        text = text.rstrip("\n") + "\n\n## " + old.split("\n## ", 1)[1]
    write_text(a.out, text)
    print(text)
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
