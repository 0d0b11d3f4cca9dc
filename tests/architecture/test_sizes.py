"""The house's size rules, read from the source: a module under 600 lines, a function
(or method, nested ones too) under 80."""

from __future__ import annotations

import ast
from pathlib import Path

from .imports import ROOT, modules

MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80


def long_modules(paths, limit: int = MAX_MODULE_LINES) -> list[str]:
    """``path: n lines`` for each file of more than ``limit`` lines."""
    out = []
    for p in paths:
        n = len(Path(p).read_text(encoding="utf-8").splitlines())
        if n > limit:
            out.append(f"{p}: {n} lines")
    return out


def long_functions(paths, limit: int = MAX_FUNCTION_LINES) -> list[str]:
    """``path:line name: n lines`` for each function longer than ``limit`` lines (from
    its ``def`` to its last line, docstring included)."""
    out = []
    for p in paths:
        for node in ast.walk(ast.parse(Path(p).read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > limit:
                    out.append(f"{p}:{node.lineno} {node.name}: {n} lines")
    return out


def _package_files() -> list[Path]:
    return [p.relative_to(ROOT) for p in modules().values()]


def _relative(lines: list[str]) -> str:
    return "\n".join(s.replace(f"{ROOT}/", "") for s in lines)


def test_no_module_is_over_600_lines():
    bad = long_modules(ROOT / p for p in _package_files())
    assert not bad, "split by meaning (a module named for what it holds):\n" + _relative(bad)


def test_no_function_is_over_80_lines():
    bad = long_functions(ROOT / p for p in _package_files())
    assert not bad, "split by meaning (a helper named for the step it does):\n" + _relative(bad)


def test_the_size_checks_find_what_is_too_long(tmp_path):
    body = "\n".join(f"    x{k} = {k}" for k in range(80))
    long = tmp_path / "long.py"
    long.write_text(f"def f():\n{body}\n\n\nclass C:\n    def short(self):\n        return 1\n", encoding="utf-8")
    assert [s.split(" ", 1)[1] for s in long_functions([long])] == ["f: 81 lines"]
    assert long_functions([long], limit=81) == []
    assert long_modules([long], limit=85) == [f"{long}: 86 lines"]
    assert long_modules([long]) == []
