"""Fixtures of the GUI tests: the sample plate's scan (2 mm spacing: small and fast;
built once per test run, read only) and private Xvfb screens (24-bit, and an 8-bit one
the window must refuse)."""

from __future__ import annotations

import os
import select
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.helpers.built import PLATE_SCAN


@pytest.fixture(scope="module")
def plate(built) -> Path:
    return built(*PLATE_SCAN) / "plate.ply"


def _xvfb(screen: str):
    """A private Xvfb with one screen of ``screen`` (WxHxDEPTH); yields its DISPLAY."""
    exe = shutil.which("Xvfb")
    if exe is None:
        pytest.fail("the Xvfb binary is missing: run `make setup`, which installs xvfb")
    r, w = os.pipe()
    proc = subprocess.Popen([exe, "-displayfd", str(w), "-screen", "0", screen, "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    try:
        ready, _, _ = select.select([r], [], [], 20.0)
        number = os.read(r, 64).decode().strip() if ready else ""
        if not number.isdigit():
            raise RuntimeError(f"Xvfb did not report a display number (got {number!r})")
        yield f":{number}"
    finally:
        os.close(r)
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


@pytest.fixture(scope="module")
def xvfb_display():
    yield from _xvfb("1600x1000x24")


@pytest.fixture(scope="module")
def xvfb_8bit_display():
    """An 8-bit (PseudoColor) X screen: the window's OpenGL renderer cannot use it."""
    yield from _xvfb("1280x800x8")
