"""Cell configuration: probe, tool, I/O names, speeds, motion and robot settings.

The package embeds ``data/cell_default.toml``; ``load_cell(path)`` reads a user's TOML
(Python's ``tomllib``) and overrides only the keys it names. Every key is validated
into the dataclasses below; an unknown key or a wrong type raises :class:`NdiError`
naming the key. Units: mm, degrees, seconds, mm/s.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, Sequence, get_type_hints

from .errors import NdiError, quoted
from .geometry import quat_to_matrix
from .robots import robot_spec
from .types import DEFAULT_BREADTH, DEFAULT_SCAN_WIDTH, DEFAULT_STANDOFF, ProbeSpec


#: where a cell's working folder keeps its hand-eye calibration
HAND_EYE_PATH = Path("calibration") / "hand_eye.json"


@dataclass(frozen=True)
class ProbeConfig:
    scan_width: float = DEFAULT_SCAN_WIDTH
    breadth: float = DEFAULT_BREADTH
    standoff: float = DEFAULT_STANDOFF


@dataclass(frozen=True)
class ToolConfig:
    """The probe tool in the flange frame (tool0), mm. ``face_xyz``: the probe face's
    centre; ``tcp_xyz``: the TCP, the on-surface point one water column (``[probe]
    standoff``) beyond the face along the tool's z — derived from the face and the
    standoff unless a cell file gives it (then the face is derived from it, and a file
    giving both must agree: :func:`merge_cell`)."""

    name: str = "tPaProbe"
    face_xyz: tuple[float, ...] = (0.0, 0.0, 150.0)
    tcp_xyz: tuple[float, ...] = (0.0, 0.0, 160.0)
    tcp_quat: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0)
    mass_kg: float = 0.8
    cog_xyz: tuple[float, ...] = (0.0, 0.0, 70.0)
    body_radius: float = 22.0


@dataclass(frozen=True)
class IoConfig:
    water_signal: str = "doWaterOn"
    trigger_signal: str = "doProbeTrig"


@dataclass(frozen=True)
class SpeedConfig:
    scan: float = 50.0
    transit: float = 250.0
    pass_start_s: float = 2.0


@dataclass(frozen=True)
class MotionConfig:
    settle_s: float = 1.5
    clearance: float = 50.0
    scan_zone: str = "z1"
    transit_zone: str = "z10"
    home_deg: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 30.0, 0.0)
    wobj: str = "wobj0"
    max_targets_per_module: int = 2000


@dataclass(frozen=True)
class RobotConfig:
    model: str = "irb120"
    wrist_singularity_deg: float = 5.0
    reach_margin: float = 10.0


@dataclass(frozen=True)
class CollisionConfig:
    margin: float = 5.0
    water_margin: float = 1.0
    via_step: float = 50.0
    via_max_height: float = 400.0


@dataclass(frozen=True)
class RoiConfig:
    box: tuple[float, ...] = (-10000.0, -10000.0, -10000.0, 10000.0, 10000.0, 10000.0)


@dataclass(frozen=True)
class CellConfig:
    probe: ProbeConfig = field(default_factory=ProbeConfig)
    tool: ToolConfig = field(default_factory=ToolConfig)
    io: IoConfig = field(default_factory=IoConfig)
    speeds: SpeedConfig = field(default_factory=SpeedConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    roi: RoiConfig = field(default_factory=RoiConfig)
    collision: CollisionConfig = field(default_factory=CollisionConfig)

    def probe_spec(self) -> ProbeSpec:
        return ProbeSpec(self.probe.scan_width, self.probe.breadth, self.probe.standoff)


# fixed lengths of vector keys
_VECTOR_LEN = {
    ("tool", "tcp_xyz"): 3,
    ("tool", "face_xyz"): 3,
    ("tool", "tcp_quat"): 4,
    ("tool", "cog_xyz"): 3,
    ("motion", "home_deg"): 6,
    ("roi", "box"): 6,
}
#: (low, high, low inclusive) of every number, per key; a vector key bounds each element
_RANGE: dict[tuple[str, str], tuple[float, float, bool]] = {
    ("probe", "scan_width"): (0.0, 500.0, False), ("probe", "breadth"): (0.0, 200.0, False),
    ("probe", "standoff"): (0.0, 200.0, False),
    ("tool", "tcp_xyz"): (-1000.0, 1000.0, True), ("tool", "face_xyz"): (-1000.0, 1000.0, True), ("tool", "tcp_quat"): (-1.0, 1.0, True),
    ("tool", "mass_kg"): (0.0, 50.0, True), ("tool", "cog_xyz"): (-1000.0, 1000.0, True),
    ("speeds", "scan"): (0.0, 1000.0, False), ("speeds", "transit"): (0.0, 2000.0, False),
    ("speeds", "pass_start_s"): (0.0, 600.0, True),
    ("motion", "settle_s"): (0.0, 600.0, True), ("motion", "clearance"): (0.0, 500.0, True),
    ("motion", "home_deg"): (-400.0, 400.0, True), ("motion", "max_targets_per_module"): (1, 100000, True),
    ("robot", "wrist_singularity_deg"): (0.0, 45.0, True), ("robot", "reach_margin"): (0.0, 200.0, True),
    ("roi", "box"): (-1e5, 1e5, True),
    ("tool", "body_radius"): (0.0, 300.0, False),
    ("collision", "margin"): (0.0, 100.0, True), ("collision", "water_margin"): (0.0, 50.0, True), ("collision", "via_step"): (1.0, 500.0, True),
    ("collision", "via_max_height"): (0.0, 2000.0, True),
}


_UNITS = {"probe": " mm", "tool": "", "speeds": "", "motion": "", "robot": "", "roi": " mm", "collision": " mm"}


def _coerce(section: str, key: str, typ: Any, value: Any, source: str) -> Any:
    where = f"[{section}] {key}"
    bad = lambda want: NdiError(  # noqa: E731
        f"{source}: {where} must be {want}, got {quoted(value)}", "fix the value in the cell file")
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad("a number")
        value = float(value)
    elif typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("an integer")
    elif typ is str:
        if not isinstance(value, str) or not value:
            raise bad("a non-empty string")
    else:  # tuple of floats
        n = _VECTOR_LEN[(section, key)]
        if (not isinstance(value, list) or len(value) != n
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
            raise bad(f"a list of {n} numbers")
        value = tuple(float(v) for v in value)
    rng = _RANGE.get((section, key))
    if rng is not None:
        lo, hi, incl = rng
        nums = value if isinstance(value, tuple) else (value,)
        for v in nums:
            if not math.isfinite(v) or v > hi or (v < lo if incl else v <= lo):
                unit = _UNITS.get(section, "")
                span = f"{'[' if incl else '('}{lo:g}, {hi:g}]{unit}"
                raise bad(f"a finite number in {span}" if not isinstance(value, tuple)
                          else f"a list of finite numbers, each in {span}")
    return value


def merge_cell(base: CellConfig, doc: dict[str, Any], source: str) -> CellConfig:
    """``base`` with the sections and keys of ``doc`` (a parsed cell file) applied, each
    checked (NdiError naming the key and its range)."""
    sections = {f.name: f for f in fields(CellConfig)}
    updates = {}
    for sec, table in doc.items():
        if sec not in sections:
            raise NdiError(f"{source}: unknown section [{sec}]", f"known sections: {', '.join(sections)}")
        if not isinstance(table, dict):
            raise NdiError(f"{source}: [{sec}] must be a table")
        current = getattr(base, sec)
        hints = get_type_hints(type(current))
        known = {f.name for f in fields(current)}
        vals = {}
        for key, value in table.items():
            if key not in known:
                raise NdiError(f"{source}: unknown key [{sec}] {key}", f"known keys in [{sec}]: {', '.join(sorted(known))}")
            typ = hints[key]
            if typ not in (float, int, str):
                typ = tuple
            vals[key] = _coerce(sec, key, typ, value, source)
        updates[sec] = dataclasses.replace(current, **vals)
    cfg = dataclasses.replace(base, **updates)
    q = cfg.tool.tcp_quat
    if sum(v * v for v in q) < 1e-12:
        raise NdiError(f"{source}: [tool] tcp_quat must not be zero")
    cfg = _tool_from_face(cfg, doc.get("tool") or {}, source)
    try:
        spec = robot_spec(cfg.robot.model)
    except NdiError as e:
        raise NdiError(f"{source}: {e.message}", e.hint) from None
    if cfg.tool.mass_kg > spec.payload_kg:
        raise NdiError(f"{source}: [tool] mass_kg = {cfg.tool.mass_kg:g} is more than the {spec.title}'s "
                       f"payload of {spec.payload_kg:g} kg",
                       "check the probe's mass, or choose a robot that carries it in [robot] model")
    return dataclasses.replace(cfg, robot=dataclasses.replace(cfg.robot, model=spec.model))


#: how far a cell file's TCP may lie from its probe face plus the standoff, mm
TCP_TOLERANCE_MM = 0.01


def _tool_from_face(cfg: CellConfig, tool_doc: dict[str, Any], source: str) -> CellConfig:
    """The standoff stated once: the TCP is the probe face plus ``[probe] standoff``
    along the tool's z. A file that gives ``tcp_xyz`` alone keeps it (the face follows);
    one that gives both must agree within :data:`TCP_TOLERANCE_MM`; otherwise the TCP is
    derived from the face."""
    tool, standoff = cfg.tool, cfg.probe.standoff
    z = quat_to_matrix(_unit(tool.tcp_quat))[:, 2]
    face, tcp = tool.face_xyz, tool.tcp_xyz
    from_face = tuple(round(f + standoff * float(c), 9) for f, c in zip(face, z))
    if "tcp_xyz" in tool_doc and "face_xyz" in tool_doc:
        off = math.dist(tcp, from_face)
        if off > TCP_TOLERANCE_MM:
            raise NdiError(f"{source}: [tool] tcp_xyz {list(tcp)} is {off:.3f} mm from the probe face {list(face)} plus "
                           f"the {standoff:g} mm standoff along the tool's z ({list(from_face)})",
                           "give the probe face (face_xyz) and the standoff, and leave tcp_xyz out: it is derived")
        return cfg
    if "tcp_xyz" in tool_doc:
        face = tuple(round(t - standoff * float(c), 9) for t, c in zip(tcp, z))
        return dataclasses.replace(cfg, tool=dataclasses.replace(tool, face_xyz=face))
    return dataclasses.replace(cfg, tool=dataclasses.replace(tool, tcp_xyz=from_face))


def _unit(q: tuple[float, ...]) -> tuple[float, ...]:
    n = math.sqrt(sum(v * v for v in q))
    return tuple(v / n for v in q)


def _read_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise NdiError(f"{source} is not valid TOML: {e}", "check the syntax of the cell file") from None


def default_cell() -> CellConfig:
    """The embedded default cell configuration."""
    text = resources.files("ndi_studio").joinpath("data/cell_default.toml").read_text(encoding="utf-8")
    return merge_cell(CellConfig(), _read_toml(text, "default cell"), "default cell")


def load_cell(path: str | Path | None = None) -> CellConfig:
    """The default cell, overridden by the keys in ``path`` (if given)."""
    cfg = default_cell()
    if path is None:
        return cfg
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise NdiError(f"cannot read cell file {path}: {e.strerror or e}", "give an existing TOML file with --cell") from None
    except UnicodeDecodeError:
        raise NdiError(f"cell file {path} is not UTF-8 text (a binary file?)",
                       "give the cell's TOML file with --cell") from None
    if "\x00" in text:
        raise NdiError(f"cell file {path} holds binary data", "give the cell's TOML file with --cell")
    return merge_cell(cfg, _read_toml(text, str(path)), str(path))


def cell_to_dict(cfg: CellConfig) -> dict[str, Any]:
    """Plain dict of the whole configuration (for provenance in plan.json)."""
    return {
        sec: {k: (list(v) if isinstance(v, tuple) else v) for k, v in vals.items()}
        for sec, vals in dataclasses.asdict(cfg).items()
    }


def parse_roi(text: str | Sequence[float] | None) -> tuple[float, ...] | None:
    """ROI box from "xmin,ymin,zmin,xmax,ymax,zmax" (mm) or a 6-sequence; None passes."""
    if text is None:
        return None
    if isinstance(text, str):
        try:
            vals = [float(x) for x in text.replace(" ", "").split(",") if x != ""]
        except ValueError:
            raise NdiError(f"--roi {text!r}: not six numbers", "write --roi xmin,ymin,zmin,xmax,ymax,zmax (mm)") from None
    else:
        vals = [float(x) for x in text]
    if len(vals) != 6 or not all(math.isfinite(v) for v in vals):
        raise NdiError(f"ROI {text!r}: need six finite numbers", "write xmin,ymin,zmin,xmax,ymax,zmax (mm, base frame)")
    lo, hi = vals[:3], vals[3:]
    if any(h <= l for l, h in zip(lo, hi)):
        raise NdiError(f"ROI {vals}: every max must exceed its min", "order: xmin,ymin,zmin,xmax,ymax,zmax")
    return tuple(vals)
