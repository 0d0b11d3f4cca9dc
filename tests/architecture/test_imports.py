"""The house's import rules, read from the source (imports inside functions count)."""

from __future__ import annotations

import collections

from .imports import cycles, graph


def _folder(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) > 2 else module


def test_no_import_cycle_between_modules():
    assert cycles(graph()) == []


def test_no_import_cycle_between_folders():
    folders: dict[str, set[str]] = collections.defaultdict(set)
    for a, targets in graph().items():
        for b in targets:
            if _folder(a) != _folder(b):
                folders[_folder(a)].add(_folder(b))
    assert cycles(folders) == []


def test_the_shared_surface_package_depends_on_no_step():
    steps = ("scan", "segment", "edgefit", "baselines", "refine", "coverage", "postproc", "job", "gui", "batch", "cli")
    for a, targets in graph().items():
        if a.startswith("ndi_studio.surface"):
            bad = [b for b in targets if b.split(".")[1] in steps]
            assert not bad, f"{a} imports the steps {bad}"


def test_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_every_module_imports():
    import importlib

    from .imports import modules

    for name in modules():
        if not name.endswith("__main__"):
            importlib.import_module(name)


def test_the_window_talks_only_to_the_pipeline_and_its_own_modules():
    steps = ("scan", "segment", "edgefit", "baselines", "refine", "coverage", "postproc", "calibration", "surface",
             "robots", "samples", "batch", "cli")
    for a, targets in graph().items():
        if a.startswith("ndi_studio.gui"):
            bad = sorted(b for b in targets if len(b.split(".")) > 1 and b.split(".")[1] in steps)
            assert not bad, f"{a} reaches past the pipeline into {bad}"


def test_no_folder_is_crowded():
    from .imports import PACKAGE

    for d in [PACKAGE, *sorted(p for p in PACKAGE.rglob("*") if p.is_dir() and (p / "__init__.py").is_file())]:
        n = len([p for p in d.glob("*.py") if p.name != "__init__.py"])
        assert n <= 14 or d == PACKAGE, f"{d.relative_to(PACKAGE.parent)} holds {n} modules: split it by meaning"


def test_no_module_imports_a_private_name_of_another():
    from .imports import modules, private_imports

    mods = modules()
    bad = [f"{mods[n].relative_to(mods[n].parents[len(n.split('.')) - 1])}:{x}"
           for n in mods for x in private_imports(n, mods[n], set(mods))]
    assert not bad, "private names reached for across modules (make them public, or move them):\n" + "\n".join(bad)


def test_the_private_name_check_finds_both_forms(tmp_path):
    from .imports import private_imports

    a = tmp_path / "a.py"
    a.write_text("from .b import _hidden, shown, __version__\n"
                 "def f():\n"
                 "    from . import b\n"
                 "    import pkg.b as bb\n"
                 "    return b._other(), bb.shown, b.__doc__, pkg_attr._nope\n", encoding="utf-8")
    assert private_imports("pkg.a", a, {"pkg", "pkg.a", "pkg.b"}) == ["1: pkg.b._hidden", "5: pkg.b._other"]
