"""No module-level state, in the forms a source read can see: no ``global`` statement
and no memoising cache (``functools.cache`` / ``lru_cache``) in the package."""

from __future__ import annotations

import ast
from pathlib import Path

from .imports import ROOT, modules

CACHES = {"cache", "lru_cache", "cached_property"}


def module_state(paths) -> list[str]:
    """``path:line what`` for each ``global`` statement and each memoising decorator
    (a ``cached_property`` keeps its value on the instance and is allowed)."""
    out = []
    for p in paths:
        found = []
        for node in ast.walk(ast.parse(Path(p).read_text(encoding="utf-8"))):
            if isinstance(node, ast.Global):
                found.append((node.lineno, f"global {', '.join(node.names)}"))
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for d in node.decorator_list:
                    f = d.func if isinstance(d, ast.Call) else d
                    name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
                    if name in CACHES - {"cached_property"}:
                        found.append((node.lineno, f"@{name} on {node.name}"))
        out += [f"{p}:{line} {what}" for line, what in sorted(found)]
    return out


def test_no_module_keeps_state():
    bad = module_state(modules().values())
    assert not bad, "module-level state (pass it in, or keep it on an object):\n" + "\n".join(
        s.replace(f"{ROOT}/", "") for s in bad)


def test_the_state_check_finds_a_global_and_a_cache(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("import functools\nN = 0\n\n\ndef bump():\n    global N\n    N += 1\n\n\n"
                 "@functools.lru_cache(maxsize=None)\ndef slow(x):\n    return x\n\n\n"
                 "@functools.cached_property\ndef fine(self):\n    return 1\n", encoding="utf-8")
    assert [s.split(" ", 1)[1] for s in module_state([f])] == ["global N", "@lru_cache on slow"]
