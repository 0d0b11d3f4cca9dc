"""Open3D's add-ons are deferred (``ndi_studio.open3d_import``): importing NDI Studio
and then Open3D leaves scikit-learn, plotly and Dash unloaded, and ``open3d.ml`` and
``open3d.visualization.draw_plotly`` still work when read."""

import subprocess
import sys

_SCRIPT = """
import sys
import ndi_studio
import open3d
import open3d.visualization.rendering
assert 'sklearn' not in sys.modules, 'Open3D-ML was imported'
assert 'dash' not in sys.modules and 'plotly' not in sys.modules, 'draw_plotly was imported'
dp = sys.modules['open3d.visualization.draw_plotly']
assert 'dash' not in sys.modules
assert callable(open3d.visualization.draw_plotly)
print(dp.get_plotly_fig.__name__)
assert 'dash' in sys.modules
open3d.geometry.TriangleMesh.create_box()
print(open3d.ml.vis.__name__)
assert 'sklearn' in sys.modules
assert type(sys.modules['open3d.ml']).__name__ == 'module'
print('ok')
"""


def test_open3d_ml_is_loaded_only_when_read():
    r = subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["get_plotly_fig", "open3d.ml.vis", "ok"]


def test_open3d_addons_when_asked_for():
    import os

    env = dict(os.environ, NDI_STUDIO_OPEN3D_ADDONS="1")
    r = subprocess.run([sys.executable, "-c", "import sys, ndi_studio, open3d; print('sklearn' in sys.modules)"],
                       capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "True"
