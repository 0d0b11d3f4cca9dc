"""Property tests (hypothesis): every structure a user's file can hold — a wrong type
at any key of plan.json, captures.json or a cell file, NaN and huge numbers, cut-off
and flipped bytes — gives a user error (NdiError) or a valid result, never another
exception."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from ndi_studio.config import load_cell
from ndi_studio.errors import NdiError
from ndi_studio.planio import SCHEMA, plan_from_dict, read_plan

FUZZ = settings(max_examples=120, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

#: any JSON value: the wrong types a hand-edited file can hold
json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**12, 10**12)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=12)


def _good_plan() -> dict:
    q = [1.0, 0.0, 0.0, 0.0]
    return {"schema": SCHEMA, "units": "mm", "frame": "robot_base",
            "probe": {"scan_width": 32.0, "breadth": 10.0, "standoff": 10.0},
            "segments": [{"id": 0, "passes": [{"points": [[350.0, -20.0, 40.0], [350.0, 20.0, 40.0]],
                                               "quats": [q, q], "scan": [True, True]}]}]}


def _paths(doc, prefix=()):
    """Every key path of a JSON document (dict keys and list positions)."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


PLAN_PATHS = [p for p in _paths(_good_plan()) if p]


def _set(doc, path, value):
    d = doc
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    return doc


def _user_error_or_ok(fn, *args):
    try:
        fn(*args)
    except NdiError as e:
        assert str(e).strip()
        assert "Traceback" not in str(e)


@FUZZ
@given(path=st.sampled_from(PLAN_PATHS), value=json_values)
def test_any_value_at_any_plan_key(path, value):
    _user_error_or_ok(plan_from_dict, _set(copy.deepcopy(_good_plan()), path, value))


@FUZZ
@given(cut=st.floats(0.0, 1.0), flips=st.lists(st.tuples(st.floats(0, 1), st.integers(0, 255)), max_size=6))
def test_cut_and_flipped_plan_files(tmp_path, cut, flips):
    raw = bytearray(json.dumps(_good_plan()).encode())
    for where, byte in flips:
        raw[min(int(where * len(raw)), len(raw) - 1)] = byte
    f = tmp_path / "plan.json"
    f.write_bytes(bytes(raw[: int(math.ceil(cut * len(raw)))]))
    _user_error_or_ok(read_plan, f)


CELL_KEYS = {
    "probe": ["scan_width", "breadth", "standoff"],
    "tool": ["name", "tcp_xyz", "tcp_quat", "mass_kg", "cog_xyz"],
    "io": ["water_signal", "trigger_signal"],
    "speeds": ["scan", "transit", "pass_start_s"],
    "motion": ["settle_s", "clearance", "scan_zone", "transit_zone", "home_deg", "wobj", "max_targets_per_module"],
    "robot": ["model", "wrist_singularity_deg", "reach_margin"],
    "roi": ["box"],
}
toml_values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(lambda v: "nan" if math.isnan(v) else
                                                       ("inf" if v == math.inf else ("-inf" if v == -math.inf
                                                                                     else repr(v)))),
    st.integers(-10**15, 10**15).map(str), st.booleans().map(lambda b: "true" if b else "false"),
    st.text(alphabet="abcXYZ_ 0", max_size=6).map(json.dumps),
    st.lists(st.integers(-10**6, 10**6), max_size=7).map(lambda v: "[" + ", ".join(map(str, v)) + "]"))


@FUZZ
@given(section=st.sampled_from(sorted(CELL_KEYS)), data=st.data(), value=toml_values)
def test_any_value_at_any_cell_key(tmp_path, section, data, value):
    key = data.draw(st.sampled_from(CELL_KEYS[section]))
    f = tmp_path / "cell.toml"
    f.write_text(f"[{section}]\n{key} = {value}\n")
    try:
        cell = load_cell(f)
    except NdiError:
        return
    # what is accepted is finite and usable
    for sec in CELL_KEYS:
        for k in CELL_KEYS[sec]:
            v = getattr(getattr(cell, sec), k)
            for x in (v if isinstance(v, tuple) else (v,)):
                if isinstance(x, float):
                    assert math.isfinite(x), (sec, k, v)
    assert cell.probe.scan_width > 0 and cell.probe.breadth > 0 and cell.speeds.scan > 0
    assert cell.robot.reach_margin >= 0 and cell.robot.wrist_singularity_deg >= 0


@FUZZ
@given(content=st.binary(max_size=64) | json_values.map(lambda v: json.dumps(v).encode()))
def test_any_bytes_as_a_cell_file(tmp_path, content):
    f = tmp_path / "cell.toml"
    f.write_bytes(content)
    _user_error_or_ok(load_cell, f)


@FUZZ
@given(doc=json_values | st.fixed_dictionaries({"schema": st.just("ndi-studio/captures@1"), "camera": json_values,
                                                 "board": json_values, "views": json_values}))
def test_any_structure_as_captures_json(tmp_path, doc):
    from ndi_studio.calibration.hand_eye import load_captures

    (tmp_path / "captures.json").write_text(json.dumps(doc))
    _user_error_or_ok(load_captures, tmp_path)


@pytest.mark.parametrize("n", [0, 1])
def test_cut_off_binary_ply_anywhere(tmp_path, n):
    import open3d as o3d

    from ndi_studio.scan.importer import load_scan

    pts = np.random.default_rng(n).uniform(0, 100, (2000, 3))
    f = tmp_path / "full.ply"
    o3d.io.write_point_cloud(str(f), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)))
    raw = f.read_bytes()
    for cut in np.linspace(0, len(raw) - 1, 9).astype(int)[1:]:
        g = tmp_path / f"cut{cut}.ply"
        g.write_bytes(raw[:cut])
        with pytest.raises(NdiError):
            load_scan(g, units="mm", hand_eye=np.eye(4))
