"""Number options checked at the door: finite and in a stated range, or argparse's
usage error (exit 2) naming the option and the range."""

from __future__ import annotations

import argparse
import math

from ..errors import quoted


def number(lo: float, hi: float, low_inclusive: bool = False, unit: str = "mm"):
    """An argparse ``type``: a float, finite, in (lo, hi] (or [lo, hi])."""
    span = f"{'[' if low_inclusive else '('}{lo:g}, {hi:g}]" + (f" {unit}" if unit else "")

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{quoted(text)} is not a number (want one in {span})") from None
        if not math.isfinite(v) or v > hi or (v < lo if low_inclusive else v <= lo):
            raise argparse.ArgumentTypeError(f"{quoted(text)} is out of range: want a finite number in {span}")
        return v

    parse.__name__ = f"number in {span}"
    return parse

