"""What the batch plans: the parts of an inbox folder or a ``batch.toml`` manifest.

A folder: every scan file in it (the supported extensions), one part each, named after
the file's stem. A part's RAPID program (module) is named after the part, so no two
parts may give one module name (RAPID ignores case). A manifest (``batch.toml``)::

    [[part]]
    name = "plate_07"            # folder name under OUTDIR (letters, digits, _ - .)
    scan = "scans/plate_07.ply"  # relative to the manifest
    roi = [200, -150, -10, 500, 150, 200]   # optional, mm, base frame
    units = "mm"                 # optional: "mm" | "m"
    method = "edgefit"           # optional
    truth = "cad/plate_07.ply"   # optional: true surface mesh, relative to the manifest
    [part.cell]                  # optional overrides of the cell file
    probe = { scan_width = 28.0 }

Every part is checked here (NdiError naming the part and the key), before anything runs.
"""

from __future__ import annotations

import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import NdiError, quoted
from ..scan.importer import SUPPORTED

NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,79}$")
PART_KEYS = {"name", "scan", "roi", "units", "method", "truth", "cell"}


@dataclass(frozen=True)
class PartSpec:
    """One part of the batch: its name (the output folder), its scan, the plan options
    it overrides (``roi``, ``units``, ``method``) and its cell overrides (cell-file
    sections)."""

    name: str
    scan: Path
    options: dict[str, Any] = field(default_factory=dict)
    cell: dict[str, Any] = field(default_factory=dict)


def read_inbox(path: str | Path) -> list[PartSpec]:
    """The parts of a folder of scans or of a ``batch.toml`` manifest (see the module)."""
    p = Path(path)
    if not p.exists():
        raise NdiError(f"inbox {p} does not exist", "give a folder of scans or a batch.toml manifest")
    parts = _from_manifest(p) if p.is_file() else _from_folder(p)
    if not parts:
        raise NdiError(f"inbox {p} holds no scan", f"put scans ({', '.join(SUPPORTED)}) in it, or list them in batch.toml")
    names = [s.name for s in parts]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise NdiError(f"inbox {p}: the part name(s) {', '.join(dup)} appear more than once",
                       "give every part its own name (two scans with the same stem need a manifest)")
    _check_module_names(p, names)
    return parts


def _check_module_names(inbox: Path, names: list[str]) -> None:
    """NdiError when two parts would get one RAPID module name: a part's program is
    named after it (:func:`~ndi_studio.postproc.rapid.module_name`: letters, digits and
    ``_``), and RAPID ignores case, so ``part`` and ``PART`` (or ``plate-1`` and
    ``plate_1``) would be one module on the controller (and ``part``/``PART`` one
    folder on a case-insensitive disk)."""
    from ..postproc.rapid import module_name

    by_module: dict[str, list[str]] = {}
    for n in names:
        by_module.setdefault(module_name(n).upper(), []).append(n)
    clash = next((v for v in by_module.values() if len(v) > 1), None)
    if clash:
        raise NdiError(f"inbox {inbox}: the parts {' and '.join(quoted(n) for n in clash)} would get the same RAPID "
                       f"module name {module_name(clash[0])} (RAPID ignores case, and a name keeps letters, digits "
                       "and _ only)",
                       "rename one of the scans, or give the parts distinct names in a batch.toml manifest")


def _from_folder(folder: Path) -> list[PartSpec]:
    manifest = folder / "batch.toml"
    if manifest.is_file():
        return _from_manifest(manifest)
    # every entry named like a scan is a part, a folder or a device too: the runner
    # fails it with its reason, so nothing named like a scan is left out unsaid
    scans = sorted(f for f in folder.iterdir() if f.suffix.lower() in SUPPORTED)
    out = []
    for f in scans:
        if not NAME.match(f.stem):
            raise NdiError(f"scan {f.name}: its name {quoted(f.stem)} cannot name an output folder",
                           "rename it to letters, digits, _ - . (or list it in batch.toml with a name)")
        out.append(PartSpec(f.stem, f.resolve() if f.is_file() else Path(os.path.abspath(f))))
    return out


def ignored_entries(path: str | Path) -> list[dict[str, str]]:
    """The entries of an inbox folder that are no part, each with why: other files
    (not a scan format), folders; none for a manifest (it names its parts)."""
    p = Path(path)
    if not p.is_dir() or (p / "batch.toml").is_file():
        return []
    out = []
    for f in sorted(p.iterdir()):
        if f.suffix.lower() in SUPPORTED:
            continue
        what = "a folder" if f.is_dir() else f"not a scan format ({f.suffix or 'no extension'})"
        out.append({"entry": f.name, "reason": f"ignored: {what}; scans are {', '.join(SUPPORTED)}"})
    return out


def _from_manifest(path: Path) -> list[PartSpec]:
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise NdiError(f"cannot read manifest {path}: {e}", "give a UTF-8 batch.toml") from None
    except tomllib.TOMLDecodeError as e:
        raise NdiError(f"manifest {path} is not valid TOML: {e}", "check its syntax") from None
    rows = doc.get("part")
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise NdiError(f"manifest {path}: expected [[part]] tables", "see `ndi-studio batch --help` for the format")
    return [_part(path, k, r) for k, r in enumerate(rows)]


def _part(path: Path, k: int, r: dict[str, Any]) -> PartSpec:
    where = f"manifest {path}, part {k + 1}"
    unknown = set(r) - PART_KEYS
    if unknown:
        raise NdiError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}", f"known: {', '.join(sorted(PART_KEYS))}")
    name, scan = r.get("name"), r.get("scan")
    if not isinstance(scan, str) or not scan:
        raise NdiError(f"{where}: 'scan' must be the path of a scan file")
    scan_path = (path.parent / scan).resolve()
    name = Path(scan).stem if name is None else name
    if not isinstance(name, str) or not NAME.match(name):
        raise NdiError(f"{where}: name {name!r} cannot name an output folder", "use letters, digits, _ - .")
    opts: dict[str, Any] = {}
    if "roi" in r:
        roi = r["roi"]
        if not (isinstance(roi, list) and len(roi) == 6 and all(isinstance(x, (int, float)) for x in roi)):
            raise NdiError(f"{where} ({name}): roi must be six numbers xmin, ymin, zmin, xmax, ymax, zmax (mm)")
        opts["roi"] = tuple(float(x) for x in roi)
    if "units" in r:
        if r["units"] not in ("mm", "m"):
            raise NdiError(f"{where} ({name}): units must be \"mm\" or \"m\", got {r['units']!r}")
        opts["units"] = r["units"]
    if "method" in r:
        if not isinstance(r["method"], str):
            raise NdiError(f"{where} ({name}): method must be a name (edgefit, raster, propagate)")
        opts["method"] = r["method"]
    if "truth" in r:
        from ..meshio import MESH_EXTENSIONS

        truth = (path.parent / str(r["truth"])).resolve() if isinstance(r["truth"], str) and r["truth"] else None
        if truth is None or not truth.is_file() or truth.suffix.lower() not in MESH_EXTENSIONS:
            raise NdiError(f"{where} ({name}): truth {r['truth']!r} is not a mesh file "
                           f"({', '.join(MESH_EXTENSIONS)}) relative to the manifest")
        opts["truth"] = str(truth)
    cell = r.get("cell", {})
    if not isinstance(cell, dict):
        raise NdiError(f"{where} ({name}): [part.cell] must be a table of cell-file sections")
    return PartSpec(name, scan_path, opts, cell)
