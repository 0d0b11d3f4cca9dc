"""The ``ndi-studio`` command line: one subcommand per step, each in its own module.

Every subcommand module defines ``NAME``, ``HELP`` (one line), ``EXAMPLE``,
``add_arguments(parser)`` and ``run(args) -> int``.

Exit status: 0 done; 2 a user error (:class:`NdiError`, or the system refusing a file:
permission, full disk, read-only) printed as what was wrong and what to do, without a
traceback; 1 an internal error (a bug: the traceback follows, please report it); 130
interrupted (Ctrl-C), 143 terminated (SIGTERM) — both after the command's output
transaction has removed its temporary files (:mod:`ndi_studio.transaction`).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys
import threading
import traceback

from ..errors import NdiError, clipped, shorten_quoted

# Subcommands in the order a user runs them.
COMMANDS = ("calibrate", "sample", "mesh", "segment", "plan", "batch", "evaluate", "post", "gui")


class Parser(argparse.ArgumentParser):
    """argparse, with every value its usage errors quote cut to its start and its length
    (``--units`` given 10 MB is named as ``'mmmm…' (10,485,760 characters)``, not echoed)."""

    def error(self, message: str):
        super().error(clipped(shorten_quoted(message), 1000))


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="ndi-studio",
        description="Plan robotic ultrasonic inspection of composite parts: scan → mesh → "
        "segments → coverage plan → verified ABB RAPID.",
        epilog="Run `ndi-studio COMMAND --help` for each step. Lengths are mm, angles degrees.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress and diagnostics")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        mod = importlib.import_module(f"{__name__}.{name}")
        p = sub.add_parser(
            mod.NAME,
            help=mod.HELP,
            description=f"{mod.HELP}\n\nexample:\n  {mod.EXAMPLE}",
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # a usage error: argparse has said why; --help exits as usual
        if e.code in (0, None):
            raise
        return 2
    from ..logfmt import configure

    configure(logging.INFO if args.verbose else logging.WARNING)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    from ..transaction import Interrupted

    previous = {}
    if threading.current_thread() is threading.main_thread():
        from ..interrupts import handler       # waits for worker threads, then raises

        previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        return int(args._run(args) or 0)
    except NdiError as e:
        print(f"ndi-studio {args.command}: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # the system refused a file: a user's matter, not a bug
        out = getattr(args, "out", None)
        where = f" {e.filename}" if e.filename else (f" under {out} (--out)" if out else "")
        print(f"ndi-studio {args.command}: error: cannot read or write{where}: {e.strerror or e}\n"
              "  hint: check the path, its permissions and the free disk space", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ndi-studio {args.command}: interrupted; nothing half-written was left", file=sys.stderr)
        return 130
    except Interrupted:
        print(f"ndi-studio {args.command}: terminated; nothing half-written was left", file=sys.stderr)
        return 143
    except RecursionError:
        print(f"ndi-studio {args.command}: error: an input file is nested too deeply to read\n"
              "  hint: check the JSON/TOML files given", file=sys.stderr)
        return 2
    except Exception:  # a bug: say so, with the traceback to report
        traceback.print_exc()
        print(f"ndi-studio {args.command}: internal error (a bug, not your input): please report the "
              "traceback above", file=sys.stderr)
        return 1
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
