"""Shared fixtures of the suite (helper functions live in :mod:`tests.helpers`), and the
order the files run in under ``pytest -n 2 --dist loadfile`` (``make test``)."""

from __future__ import annotations

import os

import pytest

from tests.helpers import SHARED

# One core per job: xdist already runs a test file on each core, and a job's worker
# process (started for two segments or more) would only add its imports (~3 s of a core
# each). The tests of the workers ask for --cores 2 (or a pool) explicitly. Set before
# any job runs, so the commands the tests start inherit it.
os.environ.setdefault("NDI_STUDIO_CORES", "1")
from tests.helpers.built import build, build_root

#: the heaviest files, seconds each took (setup + call + teardown of its tests, summed;
#: --junitxml of a whole `-n 2` run on the 2-core machine, shared with other jobs, so
#: about 2x a quiet run's). They run first, longest first, so that the files left at the end of a
#: run are small ones and neither worker idles while the other finishes a long file
#: (xdist's own order, by the number of tests in a file, put the one-test files, some
#: of the longest, last). A file not named here runs after these, in collection order.
COST_S = {
    "tests/scan/test_meshing.py": 171,
    "tests/batch/test_batch.py": 130,
    "tests/gui/test_gui.py": 128,
    "tests/batch/test_batch_kills.py": 110,
    "tests/job/test_hardening.py": 100,
    "tests/segment/test_segmentation.py": 91,
    "tests/job/test_setups.py": 91,
    "tests/job/test_cell_shapes_plan.py": 81,
    "tests/scan/test_clean_table.py": 70,
    "tests/edgefit/test_planner_smoothness.py": 62,
    "tests/postproc/test_robot_aware.py": 54,
    "tests/refine/test_refine_fill.py": 52,
    "tests/gui/test_gui_session_store.py": 48,
    "tests/scan/test_data_gaps.py": 48,
    "tests/edgefit/test_planner_acceptance.py": 43,
    "tests/edgefit/test_planner_passes.py": 42,
    "tests/calibration/test_hand_eye_refine.py": 41,
    "tests/postproc/test_robots.py": 40,
    "tests/postproc/test_reachability.py": 39,
    "tests/job/test_fault_corpus.py": 37,
    "tests/job/test_job.py": 32,
    "tests/job/test_plan_job.py": 30,
    "tests/samples/test_samples.py": 27,
    "tests/gui/test_gui_window.py": 24,
    "tests/segment/test_segmentation_notches.py": 19,
    "tests/job/test_report_html.py": 18,
}


def pytest_configure(config):
    # xdist's load-by-file (and by group) schedulers reorder the files by their number of
    # tests unless told not to: keep the order of pytest_collection_modifyitems below
    if getattr(config.option, "dist", "no") in ("loadfile", "loadscope", "loadgroup"):
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(config, items):
    """The files of COST_S first, longest first; each file's tests in their own order."""
    def cost(item) -> float:
        return -COST_S.get(item.nodeid.split("::", 1)[0], 0)

    items.sort(key=cost)                 # stable: the rest keep their collection order


@pytest.fixture(scope="session")
def shared_data():
    """The shared data folder (real scans, ChArUco captures): the shared/ folder must
    sit beside the repository, so a missing one fails the test rather than skipping it."""
    d = SHARED / "data"
    if not d.is_dir():
        pytest.fail(f"shared data not found at {d}: the shared/ folder must sit beside the repo")
    return d


@pytest.fixture(scope="session")
def built(tmp_path_factory):
    """``built(*commands)``: the folder where the ``ndi-studio`` command lines ran, once
    per test run for all the files (and xdist workers) that ask for the same ones; read
    only (:mod:`tests.helpers.built`)."""
    root = build_root(tmp_path_factory)
    return lambda *commands: build(root, commands)
