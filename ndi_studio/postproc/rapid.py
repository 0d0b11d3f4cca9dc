"""ABB RAPID output: identifiers, number formats, module layout and rendering.

The text comes from the jinja2 templates in ``templates/rapid/`` at the repository
root (``module.mod.j2`` with the step macros of ``steps.j2``). This module decides
*what* goes in: names, formatted numbers, the instruction steps of each pass and how
the program is split into modules of at most ``max_targets`` robtargets.

RAPID rules kept here: identifiers start with a letter, use letters, digits and ``_``,
are at most 32 characters and never a reserved word; lengths in mm with 3 decimals,
quaternions with 6; ASCII only; LF line endings.

Pass procedure (per pass): MoveJ to the approach target (transit), MoveL down the
normal to the first point (transit, fine), water on + settle wait, then the pass: each
inspecting run starts with a TriggL whose trigger fires at its start point (the run's
first scan target) and ends with a TriggL whose trigger fires at its end point (the
run's last scan target); moves touching a skip-ahead point run at transit speed with
acquisition off; water off at the last point (fine); MoveL retract (transit).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import jinja2

from ..errors import NdiError, quoted

RESERVED = frozenset("""
ALIAS AND BACKWARD CASE CONNECT CONST DEFAULT DIV DO ELSE ELSEIF ENDFOR ENDFUNC ENDIF
ENDMODULE ENDPROC ENDRECORD ENDTEST ENDTRAP ENDWHILE ERROR EXIT FALSE FOR FROM FUNC GOTO
IF INOUT LOCAL MOD MODULE NOSTEPIN NOT NOVIEW OR OUTOF PERS PROC RAISE READONLY RECORD
RETRY RETURN STEP SYSMODULE TEST THEN TO TRAP TRUE TRYNEXT UNDO VAR VIEWONLY WHILE WITH XOR
""".split())
# predefined data, types and routine names a generated name must not shadow
PREDEFINED = frozenset(n.upper() for n in """
main tool0 wobj0 load0 fine vmax num bool string dnum byte pos orient pose confdata extjoint
robtarget jointtarget robjoint tooldata wobjdata loaddata speeddata zonedata triggdata
signaldo signaldi errnum intnum clock stoppointdata
""".split())
ZONES = ("fine", "z0", "z1", "z5", "z10", "z15", "z20", "z30", "z40", "z50", "z60", "z80",
         "z100", "z150", "z200")
MAX_ID = 32
_ID_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def is_identifier(name: str) -> bool:
    return bool(_ID_RE.match(name)) and len(name) <= MAX_ID and name.upper() not in RESERVED


def sanitize_identifier(name: str, max_len: int = MAX_ID, fallback: str = "NdiProgram") -> str:
    """A valid RAPID identifier made from any text (e.g. a part name).

    Non-ASCII letters are dropped, other characters become ``_``, runs of ``_`` are
    squeezed, a leading non-letter gets an ``N`` prefix, and the result is cut to
    ``max_len``; reserved and predefined names get a ``_`` suffix.
    """
    s = "".join(c if (c.isascii() and (c.isalnum() or c == "_")) else ("" if not c.isascii() else "_")
                for c in str(name))
    s = re.sub(r"_+", "_", s).strip("_")
    if not s:
        s = fallback
    if not s[0].isalpha():
        s = "N" + s
    s = s[:max_len].rstrip("_") or fallback[:max_len]
    if s.upper() in RESERVED or s.upper() in PREDEFINED:
        s = (s[: max_len - 1] + "_") if len(s) >= max_len else s + "_"
    return s


#: prefixes of the names ndi-studio generates inside a program (targets, procedures)
GENERATED_PREFIXES = ("T_S", "PASS_S", "VNDI", "TRNDI", "JNDI")


def module_name(name: str) -> str:
    """The RAPID module name made from a part or program name (room left for ``_NN``
    suffixes; never starting like a generated name). RAPID compares names ignoring
    case: compare results with ``.upper()``."""
    s = sanitize_identifier(name, max_len=MAX_ID - 4)
    if s.upper().startswith(GENERATED_PREFIXES):
        s = sanitize_identifier("M_" + s, max_len=MAX_ID - 4)
    return s


def check_identifier(name: str, what: str, allow: tuple[str, ...] = ()) -> str:
    """``name`` if it is a valid RAPID identifier for ``what`` (a cell-file key), else NdiError."""
    if name.upper() in {a.upper() for a in allow}:      # RAPID names ignore case
        return name
    if not is_identifier(name) or name.upper() in PREDEFINED:
        raise NdiError(f"{what} = {quoted(name)} is not a usable RAPID name",
                       "use a letter followed by letters, digits or _, at most 32 characters, "
                       "not a RAPID reserved word or predefined name")
    return name


def check_zone(name: str, what: str) -> str:
    if name not in ZONES:
        raise NdiError(f"{what} = {name!r} is not a predefined RAPID zone",
                       f"use one of {', '.join(ZONES)}")
    return name


def fmt_num(v: float, decimals: int) -> str:
    s = f"{float(v) + 0.0:.{decimals}f}"
    return "0." + "0" * decimals if s == "-0." + "0" * decimals else s


def fmt_vec(values, decimals: int) -> str:
    return "[" + ",".join(fmt_num(v, decimals) for v in values) + "]"


def fmt_conf(c) -> str:
    return "[" + ",".join(str(int(v)) for v in c) + "]"


def ascii_text(s: str) -> str:
    """Printable ASCII for comments and strings (others become '?', quotes dropped)."""
    return "".join(c if 32 <= ord(c) < 127 and c not in '"\\' else "?" for c in str(s))


# ---------------------------------------------------------------------- program
@dataclass(frozen=True)
class Names:
    """Identifiers used in the program (validated)."""

    tool: str
    wobj: str
    water: str
    trigger: str
    v_scan: str = "vNdiScan"
    v_transit: str = "vNdiTransit"
    home: str = "jNdiHome"
    trig_on: str = "trNdiOn"
    trig_off: str = "trNdiOff"


@dataclass
class Target:
    name: str
    pos: str    # "[x,y,z]"
    quat: str   # "[q1,q2,q3,q4]"
    conf: str   # "[cf1,cf4,cf6,cfx]"


@dataclass
class Step:
    """One instruction: kind in movej, movel, triggl, setdo, wait, call, comment."""

    kind: str
    target: str = ""
    speed: str = ""
    zone: str = ""
    trigs: tuple[str, ...] = ()
    signal: str = ""
    value: int = 0
    seconds: str = ""
    proc: str = ""
    text: str = ""


@dataclass
class Proc:
    name: str
    comments: list[str]
    steps: list[Step]
    targets: list[Target]
    continues: str = ""  # next piece of the same pass (when a pass is split across modules)
    is_first: bool = True


@dataclass
class Module:
    name: str
    number: int
    is_main: bool
    targets: list[Target] = field(default_factory=list)
    procs: list[Proc] = field(default_factory=list)


@dataclass(frozen=True)
class MotionSettings:
    """Formatted motion data for the templates."""

    scan_zone: str
    transit_zone: str
    settle_s: float
    trigger_distance_mm: float = 0.0


def pass_steps(names: Names, motion: MotionSettings, targets: list[Target], inspect: list[bool]) -> list[Step]:
    """Instruction steps for one pass: ``targets`` are approach, points…, retract;
    ``inspect[i]`` says whether the move from targets[i] to targets[i+1] inspects."""
    m = len(targets)
    steps = [Step("movej", targets[0].name, names.v_transit, motion.transit_zone)]
    last_point = m - 2
    steps.append(Step("movel", targets[1].name, names.v_transit, "fine"))
    water = any(inspect)
    if water:
        steps.append(Step("setdo", signal=names.water, value=1))
        steps.append(Step("wait", seconds=fmt_num(motion.settle_s, 3)))
    for k in range(2, m - 1):  # move from targets[k-1] to targets[k], both pass points
        insp = inspect[k - 1]
        zone = "fine" if k == last_point else motion.scan_zone
        speed = names.v_scan if insp else names.v_transit
        trigs: list[str] = []
        if insp and not inspect[k - 2]:
            trigs.append(names.trig_on)
        if insp and (k == last_point or not inspect[k]):
            trigs.append(names.trig_off)
        if trigs:
            steps.append(Step("triggl", targets[k].name, speed, zone, trigs=tuple(trigs)))
        else:
            steps.append(Step("movel", targets[k].name, speed, zone))
    if water:
        steps.append(Step("setdo", signal=names.water, value=0))
    steps.append(Step("movel", targets[-1].name, names.v_transit, motion.transit_zone))
    return steps


def layout(module_name: str, passes: list[tuple[str, list[str], list[Target], list[Step]]],
           max_targets: int) -> list[Module]:
    """Split passes into modules of at most ``max_targets`` robtargets.

    ``passes``: (proc name, comment lines, targets, steps). The first module is the
    main module. A pass that does not fit is continued in the next module by a
    procedure ``<proc>_<k>`` that the previous piece calls at its end.
    """
    if max_targets < 1:
        raise NdiError("[motion] max_targets_per_module must be at least 1")
    base = module_name[: MAX_ID - 4]
    modules = [Module(module_name, 1, True)]
    count = 0
    for proc_name, comments, targets, steps in passes:
        by_name = {t.name: t for t in targets}
        piece = 1
        cur = Proc(proc_name, comments, [], [])
        modules[-1].procs.append(cur)
        for st in steps:
            if st.target:
                if count >= max_targets:
                    nxt = f"{proc_name}_{piece + 1}"
                    if len(nxt) > MAX_ID:
                        raise NdiError(f"procedure name {nxt} is longer than 32 characters")
                    cur.continues = nxt
                    modules.append(Module(f"{base}_{len(modules) + 1}", len(modules) + 1, False))
                    count = 0
                    piece += 1
                    cur = Proc(nxt, [f"{proc_name} continued (part {piece})"], [], [], is_first=False)
                    modules[-1].procs.append(cur)
                cur.targets.append(by_name[st.target])
                modules[-1].targets.append(by_name[st.target])
                count += 1
            cur.steps.append(st)
    return modules


def template_dir() -> Path:
    """The RAPID templates: ``templates/rapid`` of the installed package (package data;
    the repository's top-level ``templates/`` is a link to it)."""
    d = Path(str(resources.files("ndi_studio").joinpath("templates", "rapid")))
    if not all((d / f).is_file() for f in ("module.mod.j2", "steps.j2")):
        raise NdiError(f"RAPID templates not found in {d}",
                       "reinstall NDI Studio: its package data (templates/rapid/*.j2) is missing")
    return d


def wrap_statement(line: str, indent: int = 4, width: int = 80) -> str:
    """Break a RAPID statement after ", " so that lines stay within ``width`` columns
    (continuation lines indented two more); a statement may span lines."""
    line = str(line)
    if indent + len(line) <= width:
        return line
    parts = line.split(", ")
    lines, cur = [], parts[0]
    for part in parts[1:]:
        col = indent + (2 if lines else 0)
        if col + len(cur) + 2 + len(part) <= width:
            cur = f"{cur}, {part}"
        else:
            lines.append(cur + ",")
            cur = part
    lines.append(cur)
    return ("\n" + " " * (indent + 2)).join(lines)


def environment(directory: Path | None = None) -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(directory or template_dir())),
        undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
        keep_trailing_newline=True, autoescape=False)
    env.filters["stmt"] = wrap_statement
    return env


def render_modules(modules: list[Module], context: dict[str, Any], env: jinja2.Environment | None = None) -> dict[str, str]:
    """{module name: text} for every module; the text is checked to be ASCII."""
    env = env or environment()
    tpl = env.get_template("module.mod.j2")
    main_calls = [p.name for m in modules for p in m.procs if p.is_first]
    out: dict[str, str] = {}
    for m in modules:
        text = tpl.render(module=m, n_modules=len(modules), main_calls=main_calls, **context)
        if not text.isascii():
            raise NdiError(f"RAPID module {m.name} is not ASCII", "remove non-ASCII characters from names")
        out[m.name] = text
    return out
