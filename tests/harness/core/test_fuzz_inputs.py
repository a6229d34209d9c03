"""Property-based fuzz of the two readers users feed by hand: scenario files and trajectories.

Valid files are mutated (types, sizes, nesting, encodings, truncation, damaged bytes); the
contract is that a reader either accepts the file or raises its own error, whose one-line
message starts with the file's name, and never anything else (no traceback reaches a user).
"""

from __future__ import annotations

import io
import json
import re
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from harness.core.errors import ScenarioError, TrajectoryFileError
from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario
from harness.core.trajectory import Trajectory, load_trajectory
from tests.conftest import SCENARIOS

T = TypeVar("T")

# Derandomised: the same examples on every run, so that a failure is found again, not by luck.
SETTINGS = settings(
    max_examples=150,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
SOURCES = [(SCENARIOS / name).read_text(encoding="utf-8") for name in ("case2.toml", "shapes.toml")]
VALUE_LINE = re.compile(r"^(\s*[A-Za-z_]+\s*=\s*)(.+?)\s*(#.*)?$", re.M)

# ---- scenario files ----------------------------------------------------------------------

scalars = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70).map(str),
    st.sampled_from(["nan", "inf", "-inf", "-0.0", "1e308", "1e-320", "0", "2", "3"]),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.text(max_size=30).map(json.dumps),
    st.sampled_from(['"../../x"', '"elbow-down"', '"circle"', '"polygon"', '"uniform"']),
    st.booleans().map(lambda b: str(b).lower()),
    st.just("1979-05-27T07:32:00Z"),
)
toml_values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=6).map(lambda xs: "[" + ", ".join(xs) + "]"),
        st.dictionaries(st.from_regex(r"[a-z]{1,6}", fullmatch=True), inner, max_size=3).map(
            lambda d: "{" + ", ".join(f"{k} = {v}" for k, v in d.items()) + "}"
        ),
    ),
    max_leaves=20,
)


@st.composite
def mutated_scenarios(draw: st.DrawFn) -> bytes:
    text = draw(st.sampled_from(SOURCES))
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["value", "value", "value", "drop", "dup", "nest", "cut"]))
        lines = text.split("\n")
        spots = list(VALUE_LINE.finditer(text))
        if kind == "value" and spots:
            m = draw(st.sampled_from(spots))
            text = text[: m.start(2)] + draw(toml_values) + text[m.end(2) :]
        elif kind == "drop" and lines:
            del lines[draw(st.integers(0, len(lines) - 1))]
            text = "\n".join(lines)
        elif kind == "dup":
            i = draw(st.integers(0, len(lines) - 1))
            lines.insert(i, lines[i])
            text = "\n".join(lines)
        elif kind == "nest":
            depth = draw(st.integers(1, 3000))
            text = text.replace("[arm]", f"x = {'[' * depth}{']' * depth}\n[arm]", 1)
        else:
            text = text[: draw(st.integers(0, len(text)))]
    raw = text.encode("utf-8")
    encoding = draw(st.sampled_from(["utf-8", "utf-8", "utf-8", "utf-16", "latin-1", "bytes"]))
    if encoding == "bytes":
        pos = draw(st.integers(0, len(raw)))
        raw = raw[:pos] + draw(st.binary(min_size=1, max_size=8)) + raw[pos:]
    elif encoding != "utf-8":
        raw = text.encode(encoding, "replace")
    return raw


def _load_or_refusal(raw: bytes, suffix: str, load: Callable[[Path], T], error: type) -> T | None:
    """Load ``raw`` from a file: the result, or None after checking the refusal's one line.

    A refusal must start with the file's path, fit on one line and show no numpy repr;
    anything but ``error`` propagates and fails the test.
    """
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"fuzzed{suffix}"
        path.write_bytes(raw)
        try:
            return load(path)
        except error as e:
            message = str(e)
            assert message.startswith(f"{path}"), message
            assert "\n" not in message, message
            assert "np.float64" not in message and "np.int64" not in message, message
            return None


@SETTINGS
@given(raw=mutated_scenarios())
def test_a_mutated_scenario_loads_or_is_refused_by_name(raw: bytes) -> None:
    scenario = _load_or_refusal(raw, ".toml", load_scenario, ScenarioError)
    assert scenario is None or isinstance(scenario, Scenario)


# ---- trajectory files --------------------------------------------------------------------


def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, array, allow_pickle=False)
    return buf.getvalue()


def _valid_members() -> dict[str, np.ndarray]:
    t = np.linspace(0.0, 1.0, 11)
    q = np.stack([np.linspace(0.5, 0.6, 11), np.linspace(-0.5, -0.6, 11)], axis=1)
    meta = {"planner": "x", "scenario_file": "case.toml", "scenario_sha256": "ab"}
    return {
        "format": np.array("planar2r-trajectory"),
        "format_version": np.array(1),
        "time_s": t,
        "q_rad": q,
        "xy_cm": q * 10.0,
        "meta_json": np.array(json.dumps(meta)),
    }


dtypes = st.sampled_from(["<f8", "<f4", "<i8", "|u1", "|b1", "<c16", "<U5", "|S3", ">f8"])
shapes = st.lists(st.integers(0, 12), max_size=3).map(tuple)
json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=30,
)


@st.composite
def mutated_trajectories(draw: st.DrawFn) -> bytes:
    members = {k: _npy(v) for k, v in _valid_members().items()}
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["array", "drop", "extra", "header", "meta", "deep"]))
        name = draw(st.sampled_from(sorted(_valid_members())))
        if kind == "array":
            dtype = np.dtype(draw(dtypes))
            shape = draw(shapes)
            members[name] = _npy(np.zeros(shape, dtype=dtype))
        elif kind == "drop":
            members.pop(name, None)
        elif kind == "extra":
            members[draw(st.from_regex(r"[a-z]{1,8}", fullmatch=True))] = _npy(np.zeros(3))
        elif kind == "header":
            dims = draw(st.lists(st.integers(0, 2**62), min_size=1, max_size=3))
            buf = io.BytesIO()
            header = {
                "descr": draw(dtypes),
                "fortran_order": draw(st.booleans()),
                "shape": tuple(dims),
            }
            np.lib.format.write_array_header_1_0(buf, header)
            members[name] = buf.getvalue() + draw(st.binary(max_size=64))
        elif kind == "meta":
            members["meta_json"] = _npy(np.array(json.dumps(draw(json_values))))
        else:
            depth = draw(st.integers(1, 20000))
            members["meta_json"] = _npy(np.array('{"a": ' + "[" * depth + "]" * depth + "}"))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=draw(st.sampled_from([0, 8]))) as zf:
        for name, data in members.items():
            zf.writestr(f"{name}.npy", data)
    raw = bytearray(buf.getvalue())
    damage = draw(st.sampled_from(["none", "none", "flip", "cut"]))
    if damage == "flip" and raw:
        for _ in range(draw(st.integers(1, 4))):
            raw[draw(st.integers(0, len(raw) - 1))] ^= draw(st.integers(1, 255))
    elif damage == "cut":
        raw = raw[: draw(st.integers(0, len(raw)))]
    return bytes(raw)


@SETTINGS
@given(raw=mutated_trajectories())
def test_a_mutated_trajectory_loads_or_is_refused_by_name(raw: bytes) -> None:
    trajectory = _load_or_refusal(raw, ".npz", load_trajectory, TrajectoryFileError)
    if trajectory is not None:
        assert isinstance(trajectory, Trajectory)
        assert trajectory.q_rad.shape == (trajectory.time_s.size, 2)
        assert np.all(np.isfinite(trajectory.q_rad))
