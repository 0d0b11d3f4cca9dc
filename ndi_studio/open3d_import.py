"""Open3D without its machine-learning add-on: ``import open3d`` in about 0.7 s, not 2 s.

Open3D 0.19's ``open3d/__init__.py`` ends with ``import open3d.ml``, whose dataset
readers import scikit-learn: about 1.2 s of every process's start-up (measured on this
project's machine: ``import open3d`` 1.7–2.0 s, 0.66–0.72 s without), on every
``ndi-studio`` command and every test process, for a package NDI Studio never uses
(Open3D issue isl-org/Open3D#5124 reports the same start-up).

:func:`defer_open3d_ml` puts a stand-in for ``open3d.ml`` into ``sys.modules`` before
Open3D is first imported, so ``import open3d`` finds it and skips the add-on. The
stand-in is lazy, not a stub: the first attribute anyone reads from it (``open3d.ml.torch``,
``open3d.ml.vis`` …) imports the real ``open3d.ml`` and answers from it, so code that does
use Open3D-ML still works, paying the import when it does.

Nothing is deferred when Open3D is already imported, or when the environment sets
``NDI_STUDIO_OPEN3D_ML=1``.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import os
import sys
import types

_NAME = "open3d.ml"


class _DeferredModule(types.ModuleType):
    """``open3d.ml`` until someone reads from it; then the real module answers."""

    def __getattr__(self, attr: str):
        if attr.startswith("__") and attr not in ("__file__", "__all__"):
            raise AttributeError(attr)
        if sys.modules.get(_NAME) is self:
            del sys.modules[_NAME]
        real = importlib.import_module(_NAME)
        parent = sys.modules.get("open3d")
        if parent is not None and getattr(parent, "ml", None) is self:
            parent.ml = real
        return getattr(real, attr)


class _Finder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Answers the first import of ``open3d.ml`` with the lazy stand-in, then leaves."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != _NAME:
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec):
        module = _DeferredModule(spec.name, "deferred by ndi_studio.open3d_import: read an attribute to load it")
        parent = sys.modules.get("open3d")
        module.__path__ = [os.path.join(p, "ml") for p in getattr(parent, "__path__", [])]
        return module

    def exec_module(self, module):
        pass


def defer_open3d_ml() -> bool:
    """Make Open3D's first ``import open3d.ml`` lazy, unless Open3D is already imported.

    Returns True if the deferral was set up. Harmless to call again.
    """
    if "open3d" in sys.modules or _NAME in sys.modules:
        return False
    if os.environ.get("NDI_STUDIO_OPEN3D_ML", "").strip() not in ("", "0"):
        return False
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())
    return True
