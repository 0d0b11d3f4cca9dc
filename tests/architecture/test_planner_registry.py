"""A new planner is one entry of the registry (``job/planners.PLANNERS``): the job reads
what a method offers from its entry, and the job's steps name no method."""

from __future__ import annotations

import json
import re

import pytest

from ndi_studio.baselines.raster import RasterParams, plan_raster
from ndi_studio.config import CellConfig
from ndi_studio.errors import NdiError
from ndi_studio.job import planners
from ndi_studio.job.options import PlanOptions
from ndi_studio.job.planners import Decisions, Planner, plan_with

from .imports import PACKAGE, graph

#: the job's step modules: they must read a method's abilities from its entry
JOB_STEPS = ("steps.py", "plan_modifiers.py", "pipeline.py", "run.py")


def _register(monkeypatch, *entries: Planner) -> None:
    monkeypatch.setattr(planners, "PLANNERS", planners.PLANNERS + entries)


def test_the_job_steps_name_no_method():
    names = [p.name for p in planners.PLANNERS]
    word = re.compile(r"\b(" + "|".join(map(re.escape, names)) + r")\b")
    for f in JOB_STEPS:
        text = (PACKAGE / "job" / f).read_text(encoding="utf-8")
        hits = [f"{text.count(chr(10), 0, m.start()) + 1}: {m.group(0)}" for m in word.finditer(text)]
        assert not hits, f"job/{f} names a planning method: {hits}"
        mod = f"ndi_studio.job.{f[:-3]}"
        direct = sorted(b for b in graph()[mod] if b.split(".")[1] in ("edgefit", "baselines"))
        assert not direct, f"{mod} imports a planner directly: {direct}"


def test_the_name_check_would_see_a_method_name():
    word = re.compile(r"\b(edgefit)\b")
    assert word.search('if o.method != "edgefit":') and not word.search("the edge-fit planner")


def test_what_an_entry_offers_decides_the_options(monkeypatch):
    from ndi_studio.job.steps import new_job

    _register(monkeypatch, Planner("strips", plan_raster, RasterParams, headlands=True),
              Planner("lines", plan_raster, RasterParams))
    cell = CellConfig()
    assert new_job("x.ply", cell, PlanOptions(method="strips", headlands=False)).options.method == "strips"
    with pytest.raises(NdiError, match="edgefit or strips method, not 'lines'"):
        new_job("x.ply", cell, PlanOptions(method="lines", headlands=False))
    with pytest.raises(NdiError, match="unknown planning method 'zigzag'.*"):
        new_job("x.ply", cell, PlanOptions(method="zigzag"))
    assert list(planners.METHODS)[-2:] == ["strips", "lines"] and planners.PARAMS["lines"] is RasterParams


def test_decisions_reach_only_a_method_that_takes_them(monkeypatch):
    seen = []

    def deciding(meshes, probe=None, params=None, decisions=None):
        seen.append(decisions)
        return plan_raster(meshes, probe, params)

    _register(monkeypatch, Planner("decider", deciding, RasterParams, decides=True))
    from tests.helpers.refine_kit import grid_mesh

    mesh = grid_mesh(0, 60, 0, 40, h=2.0)
    d = Decisions(pass_counts={0: 3})
    assert plan_with("decider", [mesh], decisions=d).segments and seen == [d]
    with pytest.raises(NdiError, match="takes no picked corners"):
        plan_with("raster", [mesh], decisions=d)
    with pytest.raises(ValueError, match="fewer_passes needs decides"):
        Planner("bad", plan_raster, RasterParams, fewer_passes=lambda diag, w: None)


@pytest.mark.slow
def test_a_planner_registered_as_one_entry_plans_a_part_end_to_end(monkeypatch, tmp_path):
    from ndi_studio.cli import main

    calls = []

    def zigzag(meshes, probe=None, params=None):
        calls.append(len(meshes))
        return plan_raster(meshes, probe, params)

    _register(monkeypatch, Planner("zigzag", zigzag, RasterParams))
    scan = tmp_path / "plate.ply"
    assert main(["sample", "plate", "--out", str(scan), "--spacing", "1.5"]) == 0
    out = tmp_path / "out"
    assert main(["plan", str(scan), "--out", str(out), "--method", "zigzag", "--no-picture", "--cores", "1"]) == 0
    assert calls and sum(calls) >= 1
    plan = json.loads((out / "plan.json").read_text())
    assert plan["segments"] and all(s["passes"] for s in plan["segments"])
    assert list((out / "rapid").glob("*.mod")) and (out / "trajectory.csv").is_file()
