"""The X screen the window opens on: checked before any window opens (it must be
reachable and have 24-bit colour), and grabbed for a scripted run's screenshot (the
window's pixels from the X server, panel included, or the 3-D view alone where there is
no X11; the PNG written atomically)."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from pathlib import Path
from typing import Any

import numpy as np

from ...atomic import atomic_path
from ...errors import NdiError


class _XImage(ctypes.Structure):
    _fields_ = [("width", ctypes.c_int), ("height", ctypes.c_int), ("xoffset", ctypes.c_int),
                ("format", ctypes.c_int), ("data", ctypes.POINTER(ctypes.c_ubyte)),
                ("byte_order", ctypes.c_int), ("bitmap_unit", ctypes.c_int), ("bitmap_bit_order", ctypes.c_int),
                ("bitmap_pad", ctypes.c_int), ("depth", ctypes.c_int), ("bytes_per_line", ctypes.c_int),
                ("bits_per_pixel", ctypes.c_int), ("red_mask", ctypes.c_ulong), ("green_mask", ctypes.c_ulong),
                ("blue_mask", ctypes.c_ulong)]


class _XVisualInfo(ctypes.Structure):
    _fields_ = [("visual", ctypes.c_void_p), ("visualid", ctypes.c_ulong), ("screen", ctypes.c_int),
                ("depth", ctypes.c_int), ("c_class", ctypes.c_int), ("red_mask", ctypes.c_ulong),
                ("green_mask", ctypes.c_ulong), ("blue_mask", ctypes.c_ulong), ("colormap_size", ctypes.c_int),
                ("bits_per_rgb", ctypes.c_int)]


TRUE_COLOR = 4            # X11's TrueColor visual class
COLOUR_DEPTHS = (24, 32)  # the window's OpenGL renderer needs one of these TrueColor depths
GOOD_SCREEN = 'xvfb-run -a -s "-screen 0 1600x1000x24" ndi-studio gui ... (or Xvfb :99 -screen 0 1600x1000x24)'


def _xlib() -> ctypes.CDLL | None:
    """libX11 with the prototypes used here, or None when it is not installed."""
    name = ctypes.util.find_library("X11")
    if not name:
        return None
    xl = ctypes.CDLL(name)
    xl.XOpenDisplay.restype = ctypes.c_void_p
    xl.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xl.XDefaultRootWindow.restype = ctypes.c_ulong
    xl.XDefaultRootWindow.argtypes = [ctypes.c_void_p]
    xl.XDefaultScreen.argtypes = [ctypes.c_void_p]
    xl.XDefaultDepth.argtypes = [ctypes.c_void_p, ctypes.c_int]
    xl.XMatchVisualInfo.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int,
                                    ctypes.POINTER(_XVisualInfo)]
    xl.XGetImage.restype = ctypes.POINTER(_XImage)
    xl.XGetImage.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_int, ctypes.c_int, ctypes.c_uint,
                             ctypes.c_uint, ctypes.c_ulong, ctypes.c_int]
    xl.XFree.argtypes = [ctypes.c_void_p]
    xl.XCloseDisplay.argtypes = [ctypes.c_void_p]
    return xl


def probe_x11_screen() -> str:
    """What the X server of $DISPLAY offers, as one word: ``ok`` (a 24- or 32-bit
    TrueColor visual), ``unreachable``, ``depth N`` (no such visual; N the default
    screen's depth) or ``no-xlib``. Run in a child process by :func:`check_x11_screen`."""
    xl = _xlib()
    if xl is None:
        return "no-xlib"
    d = xl.XOpenDisplay(None)
    if not d:
        return "unreachable"
    try:
        screen = xl.XDefaultScreen(d)
        info = _XVisualInfo()
        if any(xl.XMatchVisualInfo(d, screen, k, TRUE_COLOR, ctypes.byref(info)) for k in COLOUR_DEPTHS):
            return "ok"
        return f"depth {int(xl.XDefaultDepth(d, screen))}"
    finally:
        xl.XCloseDisplay(d)


def check_x11_screen() -> None:
    """Raise :class:`NdiError` when $DISPLAY names an X server that cannot be reached, or
    whose default screen has no 24-bit TrueColor visual (an 8- or 16-bit screen: the
    window's OpenGL renderer crashes on it with a raw X error). Nothing is checked
    without $DISPLAY (Wayland, Windows, macOS) or without libX11.

    The display is opened in a short child process (:func:`probe_x11_screen`, 0.2 s), so
    that this process's first Xlib call stays the window toolkit's own (GLFW calls
    XInitThreads first). With the display opened in this process, scripted runs under
    load crashed (exit -11) in 1 of 16: suspected, the child removes the doubt."""
    import subprocess
    import sys

    display = os.environ.get("DISPLAY")
    if not display:
        return
    code = "from ndi_studio.gui.window.screen import probe_x11_screen; print(probe_x11_screen())"
    try:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return                                  # the window's own start reports what is wrong
    words = (r.stdout.strip().splitlines() or [""])[-1]
    if words == "unreachable":
        raise NdiError(f"cannot open the X display {display!r} (DISPLAY): no X server answers there",
                       f"set DISPLAY to a running X server, or start a virtual one: {GOOD_SCREEN}")
    if words.startswith("depth "):
        raise NdiError(f"the X screen {display} is {words.split()[1]}-bit and has no 24-bit colour (TrueColor) "
                       "visual: the window's OpenGL renderer needs 24-bit colour",
                       f"set DISPLAY to a 24-bit display, or give Xvfb a 24-bit screen (-screen 0 WIDTHxHEIGHTx24): "
                       f"{GOOD_SCREEN}")


def grab_x11(x: int, y: int, width: int, height: int) -> np.ndarray | None:
    """(H, W, 3) uint8 RGB of a screen rectangle from the X server of $DISPLAY (what is
    on screen there: the window and its widgets), or None when there is no X11."""
    xl = _xlib() if os.environ.get("DISPLAY") else None
    if xl is None:
        return None
    d = xl.XOpenDisplay(None)
    if not d:
        return None
    try:
        ptr = xl.XGetImage(d, xl.XDefaultRootWindow(d), int(x), int(y), int(width), int(height),
                           ctypes.c_ulong(0xFFFFFFFF), 2)  # ZPixmap
        if not ptr:
            return None
        im = ptr.contents
        if im.bits_per_pixel != 32:
            return None
        raw = np.ctypeslib.as_array(im.data, shape=(im.height * im.bytes_per_line,)).copy()
        px = raw.reshape(im.height, im.bytes_per_line)[:, : 4 * im.width].reshape(im.height, im.width, 4)
        # 24-bit TrueColor, little-endian: bytes are B, G, R, pad
        rgb = px[:, :, [2, 1, 0]].copy()
        xl.XFree(ctypes.cast(im.data, ctypes.c_void_p))
        xl.XFree(ctypes.cast(ptr, ctypes.c_void_p))
        return rgb
    finally:
        xl.XCloseDisplay(d)


def grab_window(win: Any) -> tuple[np.ndarray, str]:
    """(H, W, 3) RGB of the whole window from the X server, or of the 3-D view alone
    (rendered offscreen) where there is no X11; and a note saying which."""
    f = win.window.os_frame
    img = grab_x11(f.x, f.y, f.width, f.height)
    if img is not None:
        return img, f"window {img.shape[1]}x{img.shape[0]} (X11)"
    r = win.scene.frame
    img = np.asarray(win.app.render_to_image(win.scene.scene, r.width, r.height))[:, :, :3]
    return img, f"3-D view only {img.shape[1]}x{img.shape[0]} (no X11 capture)"


def write_png(path: str | Path, rgb: np.ndarray) -> Path:
    """Write an RGB image as PNG, atomically."""
    import cv2

    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), np.ascontiguousarray(rgb[:, :, ::-1])):
            raise NdiError(f"could not write {path}", "check the folder")
    return Path(path)


def has_display() -> bool:
    """True when a window can be opened (a display server is named in the environment)."""
    if os.name == "nt" or os.uname().sysname == "Darwin":
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
