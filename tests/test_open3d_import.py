"""Open3D's ML add-on is deferred (``ndi_studio.open3d_import``): importing NDI Studio
and then Open3D leaves scikit-learn unloaded, and ``open3d.ml`` still works when read."""

import subprocess
import sys

_SCRIPT = """
import sys
import ndi_studio
import open3d
import open3d.visualization.rendering
assert 'sklearn' not in sys.modules, 'Open3D-ML was imported'
open3d.geometry.TriangleMesh.create_box()
print(open3d.ml.vis.__name__)
assert 'sklearn' in sys.modules
assert type(sys.modules['open3d.ml']).__name__ == 'module'
print('ok')
"""


def test_open3d_ml_is_loaded_only_when_read():
    r = subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["open3d.ml.vis", "ok"]


def test_open3d_ml_when_asked_for():
    import os

    env = dict(os.environ, NDI_STUDIO_OPEN3D_ML="1")
    r = subprocess.run([sys.executable, "-c", "import sys, ndi_studio, open3d; print('sklearn' in sys.modules)"],
                       capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "True"
