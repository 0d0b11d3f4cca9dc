"""Filament must resolve its OpenGL backend, headless and in the window.

Open3D 0.20 has only Filament's Vulkan backend, which stalls on Mesa's software Vulkan
driver (llvmpipe) under load; 0.19 resolves OpenGL on Mesa's llvmpipe (setup.cfg pins
it). The engine prints the backend it resolved ("FEngine resolved backend: OpenGL")
to stdout when it starts: these tests read that line, so a release or a driver that
falls back to Vulkan fails here rather than stalling a technician's window.
"""

from __future__ import annotations

import os
import subprocess
import sys

from ndi_studio.render_child import render_env

OFFSCREEN = """
import open3d.visualization.rendering as rendering
r = rendering.OffscreenRenderer(64, 48)
img = r.render_to_image()
print("image", img.get_max_bound())
"""

WINDOW = """
import os, sys
import open3d.visualization.gui as gui
app = gui.Application.instance
app.initialize()
w = app.create_window("backend", 320, 240)

def tick():
    print("window drawn", flush=True)
    sys.stdout.flush()
    os._exit(0)

w.set_on_tick_event(tick)
app.run()
"""


def _backend(out: str) -> str:
    """The backend the engine's start-up lines name: "FEngine resolved backend: X" (a
    window), or the context's "OpenGL(4.5)" line (EGL headless)."""
    lines = out.splitlines()
    resolved = [ln.split(":")[-1].strip() for ln in lines if "resolved backend" in ln]
    if resolved:
        return resolved[-1]
    if any(ln.startswith("OpenGL(") for ln in lines) and "vulkan" not in out.lower():
        return "OpenGL"
    raise AssertionError(f"the engine named no backend:\n{out[-2000:]}")


def test_offscreen_pictures_resolve_opengl():
    r = subprocess.run([sys.executable, "-c", OFFSCREEN], env=render_env(), capture_output=True, text=True,
                       timeout=120, stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert _backend(r.stdout) == "OpenGL"


def test_window_resolves_opengl(xvfb_display):
    env = dict(os.environ, DISPLAY=xvfb_display)
    r = subprocess.run([sys.executable, "-c", WINDOW], env=env, capture_output=True, text=True, timeout=120,
                       stdin=subprocess.DEVNULL)
    assert r.returncode == 0 and "window drawn" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    assert _backend(r.stdout) == "OpenGL"
