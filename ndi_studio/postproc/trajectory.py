"""trajectory.csv per ``shared/coverage-model.md``: one row per robot target.

Header ``segment,pass,index,scan,x,y,z,qw,qx,qy,qz,j1,j2,j3,j4,j5,j6,cf1,cf4,cf6,cfx``.
x..qz are the TCP pose exactly as written in the robtarget (base frame, mm with 3
decimals, unit quaternion w first with 6); j1..j6 the joint solution in degrees (ABB
signs and zero), 6 decimals; cf* the robtarget's confdata; scan 1 where the probe
acquires on the move ending at the target. ``pass`` counts passes within the segment;
``index`` is the plan point index (-1 for the approach target, N for the retract); a
transit lifted over an obstacle adds its via targets: -3 and -2 before the approach
(above the previous pass's retract, above the approach), N+1 (and N+2) after the last
pass's retract on the way home.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..errors import NdiError

HEADER = ("segment", "pass", "index", "scan", "x", "y", "z", "qw", "qx", "qy", "qz",
          "j1", "j2", "j3", "j4", "j5", "j6", "cf1", "cf4", "cf6", "cfx")


def format_rows(segment: int, pass_index: int, index: np.ndarray, scan: np.ndarray, pos_text: list[str],
                quat_text: list[str], joints_deg: np.ndarray, conf: np.ndarray) -> list[str]:
    """CSV lines for one pass. ``pos_text``/``quat_text`` are the robtarget strings
    ("[x,y,z]", "[q1,q2,q3,q4]") so the CSV repeats them character for character."""
    lines = []
    for k in range(len(index)):
        j = ",".join(f"{v + 0.0:.6f}" for v in joints_deg[k])
        c = ",".join(str(int(v)) for v in conf[k])
        lines.append(f"{segment},{pass_index},{int(index[k])},{int(bool(scan[k]))},"
                     f"{pos_text[k][1:-1]},{quat_text[k][1:-1]},{j},{c}")
    return lines


def write_trajectory(path: str | Path, lines: list[str]) -> Path:
    """Write the header and ``lines`` atomically (LF endings)."""
    return write_text(path, ",".join(HEADER) + "\n" + "".join(line + "\n" for line in lines))


def read_trajectory(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a trajectory.csv as arrays (ints for ids, flags and confdata)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as e:
        raise NdiError(f"cannot read {path}: {e}") from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or tuple(rows[0]) != HEADER:
        raise NdiError(f"{path} is not a trajectory.csv (header {rows[0] if rows else 'missing'})")
    data = np.array(rows[1:], dtype=object).reshape(-1, len(HEADER))
    out: dict[str, np.ndarray] = {}
    ints = {"segment", "pass", "index", "scan", "cf1", "cf4", "cf6", "cfx"}
    for i, name in enumerate(HEADER):
        out[name] = data[:, i].astype(int if name in ints else float)
    return out
