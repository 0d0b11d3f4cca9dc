"""``ndi-studio gui``: the technician's desktop window (Open3D gui).

Opens the window of :mod:`ndi_studio.gui.window.app` on SCAN (optional) with the cell of
``--cell``. ``--script mesh,segment,plan,refine,export`` runs those steps as if their
buttons were pressed (``scan`` is run first when SCAN is given; ``calibrate`` needs
``--captures``); ``--screenshot PNG`` then captures the window and quits — the headless
mode the tests and the docs use, under a virtual screen::

    xvfb-run -a -s "-screen 0 1600x1000x24" ndi-studio gui scan.ply --script mesh,segment,plan \\
        --screenshot gui.png

Exit status: 0 when every scripted step succeeded, 2 when one failed (its message is
printed; an unsafe plan still leaves plan.json), when there is no display (or $DISPLAY
names an X server that does not answer, or an 8- or 16-bit screen: the renderer needs
24-bit colour), or when the window did not finish within ``--timeout`` (a software
renderer can stall on large scenes; the process then leaves by itself rather than hang).
"""

from __future__ import annotations

import argparse
import faulthandler
import os
import sys
import threading
from pathlib import Path

from ..errors import NdiError
from .numbers import number

NAME = "gui"
HELP = "open the technician's window: calibrate, scan, mesh, segment, plan, refine, export"
EXAMPLE = "ndi-studio gui scan.ply --cell cell.toml --out out/part"


def add_arguments(p) -> None:
    p.add_argument("scan", nargs="?", help="scan to load at start (PLY, PCD, XYZ, PTS cloud or PLY, STL, OBJ mesh)")
    p.add_argument("--cell", metavar="cell.toml", help="cell configuration overriding the built-in one")
    p.add_argument("--out", default="out/gui", metavar="DIR", help="export folder (default out/gui)")
    p.add_argument("--method", help="planner (default edgefit)")
    p.add_argument("--captures", metavar="DIR", help="ChArUco capture folder for the Calibrate step")
    p.add_argument("--calibration-out", metavar="hand_eye.json", help="where Calibrate writes "
                   "(default calibration/hand_eye.json)")
    p.add_argument("--script", metavar="STEPS", help="comma-separated steps to run at start: "
                   "calibrate, scan, mesh, segment, plan, refine, robot, export; and operator actions "
                   "select:ID, edges:v1|v2|auto, corner:X;Y;Z, move:K;X;Y;Z, delete:K, undo, robot_at:I, "
                   "save:DIR, open:DIR, cancel:STEP, cell:FILE, plan_one")
    p.add_argument("--shots", metavar="DIR", help="scripted mode: save a PNG of the window after every script item")
    p.add_argument("--screenshot", metavar="PNG", help="after the script, save the window as PNG and quit")
    p.add_argument("--size", default="1440x900", metavar="WxH", help="window size in pixels (default 1440x900)")
    p.add_argument("--timeout", type=number(0, 1e6, unit="s"), default=600.0, metavar="S",
                   help="scripted mode: give up after this many seconds (default 600)")


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise NdiError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 1440x900") from None
    if not (320 <= w <= 8192 and 240 <= h <= 8192):
        raise NdiError(f"--size {text}: between 320x240 and 8192x8192, please")
    return w, h


def run(args) -> int:
    from ..gui.window.actions import parse_script
    from ..gui.window.app import run_window
    from ..gui.session import STEPS, Session
    from ..job.options import PlanOptions

    width, height = _size(args.size)
    items = parse_script(args.script or "", STEPS)
    steps = [name for name, _ in items]
    if "calibrate" in steps and not args.captures:
        raise NdiError("--script calibrate needs --captures DIR (the ChArUco capture folder)")
    if args.scan and "scan" not in steps and any(s in steps for s in STEPS[2:]):
        items.insert(1 if steps[:1] == ["calibrate"] else 0, ("scan", {}))
    if args.screenshot and Path(args.screenshot).suffix.lower() != ".png":
        raise NdiError(f"--screenshot {args.screenshot}: must be a .png file")
    session = Session(cell_path=args.cell, options=PlanOptions(picture=False), out_dir=args.out)
    if args.method:
        session.set_options(method=args.method)
    if args.scan:
        session.scan_path = Path(args.scan)
    if args.timeout <= 0:
        raise NdiError(f"--timeout {args.timeout} must be positive")
    scripted = bool(items or args.screenshot)
    timers = []
    if scripted:  # a stalled software renderer must not hang a scripted run for ever
        timers.append(_watchdog(args.timeout, lambda: _exit_now(
            session.results, None, args.screenshot, f"the GUI did not finish within --timeout {args.timeout:g} s")))
        # the last resort needs no GIL (native code may hold it while it hangs): dump
        # the threads' stacks to stderr and exit 1
        faulthandler.dump_traceback_later(args.timeout + QUIT_GRACE_S, exit=True)

    def finished(results, shot):
        # everything is written: leave now. Tearing the window down can hang in the
        # software renderer's destructor with the GIL held (seen on CI), where no Python
        # watchdog thread can run any more.
        _exit_now(results, shot, args.screenshot, None)

    try:
        results, shot = run_window(session, script=items, screenshot=args.screenshot,
                                   width=width, height=height, captures=args.captures,
                                   calibration_out=args.calibration_out, on_finish=finished if scripted else None,
                                   shots=args.shots)
    finally:
        for t in timers:
            t.cancel()
    _report(results, shot, args.screenshot)
    return 0


QUIT_GRACE_S = 20.0


def _watchdog(seconds: float, fn) -> threading.Timer:
    t = threading.Timer(seconds, fn)
    t.daemon = True
    t.start()
    return t


def _report(results, shot, screenshot) -> None:
    """Print the steps' outcome; raise NdiError when one failed or the screenshot is bad."""
    for r in list(results):
        state = "ok" if r.ok else ("cancelled" if r.cancelled else "FAILED")
        print(f"{r.step}: {state}: {r.summary if r.ok else r.error.splitlines()[0]}")
    if screenshot:
        print(f"screenshot: {screenshot}: {shot}")
    if (screenshot and shot is None) or (shot is not None and (shot.startswith("screenshot failed")
                                                               or "did not reach" in shot)):
        raise NdiError(f"no up-to-date screenshot was written: {shot}",
                       "the software renderer is overloaded: try a smaller --size or a coarser scan")
    failed = [r for r in results if not r.ok and not r.cancelled]   # a cancel was asked for
    if failed:
        raise NdiError(f"step {failed[0].step} failed: {failed[0].error}")


def _exit_now(results, shot, screenshot, problem: str | None) -> None:
    """Leave the process from a watchdog thread (the GUI thread is stuck in the renderer)."""
    code = 0
    try:
        if problem:
            raise NdiError(problem, "the software renderer stalled; try a smaller --size or a coarser scan")
        _report(results, shot, screenshot)
    except NdiError as e:
        print(f"ndi-studio gui: error: {e}", file=sys.stderr)
        code = 2
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def main(argv: list[str] | None = None) -> int:
    """``python -m ndi_studio.cli.gui …``: the same as ``ndi-studio gui …``."""
    import logging

    parser = argparse.ArgumentParser(prog="ndi-studio gui", description=HELP)
    add_arguments(parser)
    args = parser.parse_args(argv)
    from ..logfmt import configure

    configure(logging.WARNING)
    try:
        return run(args)
    except NdiError as e:
        print(f"ndi-studio gui: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
