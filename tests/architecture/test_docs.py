"""The docs point at what exists: every cross-reference in a docstring
(``:func:`ndi_studio...```, ``:mod:`.steps```, …) names a module and an object that
are there, and every source path the README names exists."""

from __future__ import annotations

import dataclasses
import importlib
import re

from .imports import ROOT, modules

REF = re.compile(r":(?:func|mod|class|meth|data|attr|exc):`~?([.\w]+)`")


def _lookup(module: str, attrs: list[str]) -> bool:
    try:
        obj = importlib.import_module(module)
        for name in attrs:
            if dataclasses.is_dataclass(obj) and name in {f.name for f in dataclasses.fields(obj)}:
                return True                                  # a dataclass field
            obj = getattr(obj, name)
    except (ImportError, AttributeError):
        return False
    return True


def _resolve(target: str, module: str, names: list[str]) -> bool:
    """Sphinx's rules: ``ndi_studio.a.b`` is a full path; ``.a.b`` is looked up as the
    end of any module path (then attributes), the current module first."""
    if not target.startswith(("ndi_studio", ".")):
        return True                                   # a name of another library, or of this module
    parts = target.lstrip(".").split(".")
    if not target.startswith("."):
        return any(_lookup(".".join(parts[:k]), parts[k:]) for k in range(len(parts), 0, -1))
    if _lookup(module, parts):
        return True
    for k in range(len(parts), 0, -1):
        suffix = "." + ".".join(parts[:k])
        if any(n.endswith(suffix) and _lookup(n, parts[k:]) for n in names):
            return True
    return False


def test_every_docstring_reference_resolves():
    bad = []
    mods = modules()
    names = sorted(mods)
    for name, path in mods.items():
        text = path.read_text(encoding="utf-8")
        for m in REF.finditer(text):
            if not _resolve(m.group(1), name, names):
                line = text.count("\n", 0, m.start()) + 1
                bad.append(f"{path.relative_to(ROOT)}:{line}: {m.group(0)}")
    assert not bad, "references to nothing:\n" + "\n".join(bad)


def test_every_source_path_the_readme_names_exists():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    paths = set(re.findall(r"`((?:ndi_studio|tests|bench|docs|scripts|templates)/[\w./-]+)`", readme))
    missing = sorted(p for p in paths if not (ROOT / p).exists() and "*" not in p)
    assert not missing, f"the README names paths that do not exist: {missing}"
