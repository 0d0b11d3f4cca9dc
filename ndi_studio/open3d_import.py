"""Open3D without the add-ons NDI Studio never uses: ``import open3d`` in about 0.4 s, not 2 s.

Open3D 0.19's ``import open3d`` also imports two add-ons:

- ``open3d.ml`` (the last line of ``open3d/__init__.py``), whose dataset readers import
  scikit-learn: about 1.2 s;
- ``open3d.visualization.draw_plotly`` (from ``open3d/visualization/__init__.py``), which
  imports plotly and Dash: about 0.35 s.

Measured on this project's machine: ``import open3d`` 1.7–2.0 s with both, 0.66–0.72 s
without the first, about 0.4 s without either — on every ``ndi-studio`` command, every
render child and every test process (Open3D issue isl-org/Open3D#5124 reports the same
start-up).

:func:`defer_open3d_addons` makes the first import of each lazy, before Open3D is
imported: a meta-path finder answers it with a stand-in module. A stand-in is not a
stub. The first attribute anyone reads from it (``open3d.ml.torch``,
``open3d.ml.vis`` …) imports the real module and answers from it; the functions
Open3D itself takes from it at import (``draw_plotly``, ``draw_plotly_server``) are
wrappers that import the real module when called. Code that does use an add-on works,
and pays its import when it does.

Nothing is deferred when Open3D is already imported, or when the environment sets
``NDI_STUDIO_OPEN3D_ADDONS=1``.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import os
import sys
import types

#: the add-on modules deferred → the names Open3D's own ``__init__`` imports from each
DEFERRED: dict[str, tuple[str, ...]] = {
    "open3d.ml": (),
    "open3d.visualization.draw_plotly": ("draw_plotly", "draw_plotly_server"),
}


def _load(name: str, stand_in: types.ModuleType) -> types.ModuleType:
    """The real module ``name`` (imported now, in place of ``stand_in``)."""
    if sys.modules.get(name) is stand_in:
        del sys.modules[name]
    real = importlib.import_module(name)
    parent_name, _, child = name.rpartition(".")
    parent = sys.modules.get(parent_name)
    if parent is not None and getattr(parent, child, None) is stand_in:
        setattr(parent, child, real)
    return real


class _DeferredModule(types.ModuleType):
    """An add-on until someone reads from it; then the real module answers."""

    def __getattr__(self, attr: str):
        if attr.startswith("__") and attr not in ("__file__", "__all__"):
            raise AttributeError(attr)
        return getattr(_load(self.__name__, self), attr)


def _deferred_function(module: _DeferredModule, attr: str):
    def call(*args, **kwargs):
        return getattr(_load(module.__name__, module), attr)(*args, **kwargs)

    call.__name__ = call.__qualname__ = attr
    call.__doc__ = f"{module.__name__}.{attr}, imported when first called (ndi_studio.open3d_import)"
    return call


class _Finder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Answers the first import of each deferred add-on with its stand-in, then leaves."""

    def __init__(self):
        self.pending = set(DEFERRED)

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in self.pending:
            return None
        self.pending.discard(fullname)
        if not self.pending and self in sys.meta_path:
            sys.meta_path.remove(self)
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec):
        module = _DeferredModule(spec.name, "deferred by ndi_studio.open3d_import: read an attribute to load it")
        parent = sys.modules.get(spec.name.rpartition(".")[0])
        dirs = [os.path.join(p, spec.name.rpartition(".")[2]) for p in getattr(parent, "__path__", [])]
        if any(os.path.isdir(d) for d in dirs):          # a package: its submodules stay importable
            module.__path__ = [d for d in dirs if os.path.isdir(d)]
        for attr in DEFERRED[spec.name]:
            setattr(module, attr, _deferred_function(module, attr))
        return module

    def exec_module(self, module):
        pass


def defer_open3d_addons() -> bool:
    """Make Open3D's imports of its add-ons lazy, unless Open3D is already imported.

    Returns True if the deferral was set up. Harmless to call again.
    """
    if "open3d" in sys.modules or any(n in sys.modules for n in DEFERRED):
        return False
    if os.environ.get("NDI_STUDIO_OPEN3D_ADDONS", "").strip() not in ("", "0"):
        return False
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())
    return True
