"""The docs point at what exists: every cross-reference in a docstring
(``:func:`ndi_studio...```, ``:mod:`.steps```, …) names a module and an object that
are there; every link and every repository path in README.md and docs/*.md exists; the
README stays a user's guide (at most 300 lines, every doc under docs/ linked from it, its
commands table the commands ``ndi-studio --help`` lists, with options they take)."""

from __future__ import annotations

import dataclasses
import importlib
import os
import re
import subprocess
import sys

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


README = ROOT / "README.md"
#: the hand-written docs (docs/bench/*.md are the benchmark scripts' output)
DOCS = sorted((ROOT / "docs").glob("*.md"))
MAX_README_LINES = 300

#: a repository path: from a top-level folder of the checkout, or a module path
#: relative to the package (``edgefit/headlands.py``)
TOP = r"(?:ndi_studio|tests|bench|docs|scripts|templates)"
TOP_PATH = re.compile(rf"(?<![\w/.-]){TOP}/[\w./*-]*[\w*]")
SUBPACKAGES = "|".join(sorted(d.name for d in (ROOT / "ndi_studio").iterdir() if (d / "__init__.py").exists()))
PACKAGE_PATH = re.compile(rf"(?<![\w/.-])(?:{SUBPACKAGES})(?:/\w+)*/\w+\.py\b")
LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^)\s]+)\)")
CODE_SPAN = re.compile(r"`([^`\n]+)`")


def _prose(text: str) -> list[tuple[int, str]]:
    """The lines outside fenced code blocks, numbered from 1."""
    out, fenced = [], False
    for n, line in enumerate(text.splitlines(), 1):
        if line.lstrip().startswith("```"):
            fenced = not fenced
        elif not fenced:
            out.append((n, line))
    return out


def _slug(heading: str) -> str:
    """GitHub's anchor for a heading."""
    text = re.sub(r"[`*_]|\[([^\]]*)\]\([^)]*\)", lambda m: m.group(1) or "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(path) -> set[str]:
    return {_slug(line.lstrip("#")) for _, line in _prose(path.read_text(encoding="utf-8"))
            if re.match(r"#{1,6} ", line)}


def _links(path) -> list[tuple[int, str]]:
    return [(n, m.group(1)) for n, line in _prose(path.read_text(encoding="utf-8"))
            for m in LINK.finditer(CODE_SPAN.sub("", line))]


def _exists(rel: str) -> bool:
    return any(ROOT.glob(rel)) if "*" in rel else (ROOT / rel).exists()


def test_the_readme_is_a_users_guide_of_at_most_300_lines():
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n <= MAX_README_LINES, f"README.md has {n} lines (at most {MAX_README_LINES}): move the rest to docs/"


def test_the_readme_starts_with_the_two_commands_ci_relies_on():
    text = README.read_text(encoding="utf-8")
    first = text.index("make demo")
    assert first < text.index("make test"), "the README's first command is `make demo`, its second `make test`"
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    assert re.search(r"^demo:", makefile, re.M) and re.search(r"^test:", makefile, re.M)


def test_every_relative_link_in_the_readme_and_docs_leads_somewhere():
    bad = []
    for path in [README, *DOCS, *sorted((ROOT / "docs" / "bench").glob("*.md"))]:
        for n, target in _links(path):
            if re.match(r"[a-z]+:", target):           # https:, mailto:
                continue
            file, _, anchor = target.partition("#")
            dest = (path.parent / file).resolve() if file else path
            where = f"{path.relative_to(ROOT)}:{n}: {target}"
            if not dest.exists():
                bad.append(where)
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
                bad.append(where + " (no such heading)")
    assert not bad, "links to nothing:\n" + "\n".join(bad)


def test_every_repository_path_the_readme_and_docs_name_exists():
    bad = []
    for path in [README, *DOCS]:
        for n, line in _prose(path.read_text(encoding="utf-8")):
            for span in CODE_SPAN.findall(line):
                for p in TOP_PATH.findall(span):
                    if not _exists(p):
                        bad.append(f"{path.relative_to(ROOT)}:{n}: {p}")
                for p in PACKAGE_PATH.findall(span):
                    if not _exists(f"ndi_studio/{p}"):
                        bad.append(f"{path.relative_to(ROOT)}:{n}: {p}")
    assert not bad, "paths that do not exist:\n" + "\n".join(bad)


def test_every_doc_is_linked_from_the_readme():
    linked = {(README.parent / t.partition("#")[0]).resolve() for _, t in _links(README)}
    missing = [d.relative_to(ROOT).as_posix() for d in DOCS if d.resolve() not in linked]
    assert not missing, f"docs the README does not link: {missing}"


def test_the_markdown_tables_are_whole():
    """Every row of a table has as many cells as its header (an unescaped | in a cell
    breaks the rendered table)."""
    bad = []
    for path in [README, *DOCS]:
        header = None
        for n, line in _prose(path.read_text(encoding="utf-8")):
            s = line.strip()
            if not s.startswith("|"):
                header = None
                continue
            cells = len(re.findall(r"(?<!\\)\|", s.strip("|"))) + 1
            if header is None:
                header = cells
            elif cells != header:
                bad.append(f"{path.relative_to(ROOT)}:{n}: {cells} cells, the header {header}")
    assert not bad, "broken tables:\n" + "\n".join(bad)


def _commands_table() -> list[str]:
    text = README.read_text(encoding="utf-8")
    section = text[text.index("\n## Commands\n"):]
    section = section[: section.find("\n## ", 1)]
    return [line for line in section.splitlines() if line.startswith("| `ndi-studio ")]


def _subparsers() -> dict:
    from ndi_studio.cli import build_parser

    parser = build_parser()
    (sub,) = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    return sub.choices


def _options(parser) -> set[str]:
    return {o for a in parser._actions for o in a.option_strings}


def test_the_readme_commands_table_is_what_ndi_studio_help_lists():
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "ndi_studio", "--help"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    listed = re.findall(r"^ {4}(\w+) ", r.stdout, re.M)
    assert listed, r.stdout
    rows = _commands_table()
    in_table = [re.match(r"\| `ndi-studio (\w+)", row).group(1) for row in rows]
    assert sorted(in_table) == sorted(listed), (
        f"README commands table {in_table} against `ndi-studio --help` {listed}")
    parsers = _subparsers()
    bad = [f"{name}: {opt}" for name, row in zip(in_table, rows)
           for opt in re.findall(r"--[\w-]+", row.split("|")[1]) if opt not in _options(parsers[name])]
    assert not bad, f"options in the README's commands table that the commands do not take: {bad}"


def test_the_options_docs_commands_md_names_exist():
    text = (ROOT / "docs" / "commands.md").read_text(encoding="utf-8")
    parsers = _subparsers()
    sections = re.split(r"^## `ndi-studio (\w+)`$", text, flags=re.M)[1:]
    named = sections[0::2]
    assert sorted(named) == sorted(parsers), f"docs/commands.md: {named} against {sorted(parsers)}"
    bad = [f"{name}: {opt}" for name, body in zip(named, sections[1::2])
           for opt in set(re.findall(r"(?<![\w-])--[a-z][\w-]*", body)) if opt not in _options(parsers[name])]
    assert not bad, f"options docs/commands.md names that the commands do not take: {bad}"
