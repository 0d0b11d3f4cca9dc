"""The package as a user installs it: a wheel built from the source ships the RAPID
templates and every data file, and ``ndi-studio post`` runs from the installed wheel
away from any checkout."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

from ndi_studio.planio import write_plan
from ndi_studio.postproc.sample_plans import flat_plate_plan
import pytest

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]


def test_a_wheel_install_writes_rapid_away_from_the_checkout(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for name in ("setup.cfg", "pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    shutil.copytree(ROOT / "ndi_studio", src / "ndi_studio", ignore=shutil.ignore_patterns("__pycache__"))
    wheels = tmp_path / "wheels"
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(src)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    (wheel,) = wheels.glob("ndi_studio-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {p.relative_to(ROOT).as_posix() for d in ("data", "templates")
               for p in (ROOT / "ndi_studio" / d).rglob("*") if p.is_file() and "__pycache__" not in p.parts}
    assert shipped and shipped <= names, f"not in the wheel: {sorted(shipped - names)}"
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    work = tmp_path / "elsewhere"
    work.mkdir()
    write_plan(flat_plate_plan(), work / "plan.json")
    env = dict(os.environ, PYTHONPATH=str(site))
    where = subprocess.run([sys.executable, "-c", "import ndi_studio; print(ndi_studio.__file__)"], cwd=work,
                           env=env, capture_output=True, text=True, timeout=120)
    assert where.returncode == 0 and where.stdout.strip().startswith(str(site)), where.stdout + where.stderr
    r = subprocess.run([sys.executable, "-m", "ndi_studio", "post", "plan.json", "--out", "out"], cwd=work, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    mods = list((work / "out" / "rapid").glob("*.mod"))
    assert mods and "TriggL" in mods[0].read_text() and (work / "out" / "trajectory.csv").is_file()
