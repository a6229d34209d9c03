"""Property-based fuzz of what ``python -m hw.replay`` reads from a user: the trajectory file.

A valid trajectory (a short, collision-checked move in case 1) is mutated: arrays dropped,
retyped or reshaped, NaN and infinite values, times that do not increase, other units (ms,
degrees, mm, in the arrays or in ``meta_json``), a broken scenario reference, damaged or
truncated zip bytes. The contract is the scenario loader's (tests/harness/core/): either
every check passes, or the command refuses before any port is opened, with exit status 1
and one line on stderr that starts with the file's name, no traceback, and nothing written.
"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
import zipfile
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from harness.core.kinematics import Arm, forward_kinematics
from harness.core.scenario_file import load_scenario
from harness.core.trajectory import TRAJECTORY_FORMAT, TRAJECTORY_VERSION, load_trajectory
from hw import replay, session
from hw.plan import rest_to_rest
from tests.hw.simboard import CONFIG

SETTINGS = settings(
    max_examples=120,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
ARRAYS = ("time_s", "q_rad", "xy_cm")
MEMBERS = ("format", "format_version", *ARRAYS, "meta_json")


class PortReached(BaseException):
    """Raised where hw.replay would open the port: every check passed (not an Exception,
    so that no handler in the command takes it for a failure of its own)."""


@pytest.fixture(scope="module")
def base(planned) -> tuple[dict[str, np.ndarray], dict, Arm]:
    """The arrays and the metadata of a valid trajectory (a short rest-to-rest move from the
    start of case 1's Bezier path, its scenario named by absolute path) and the arm."""
    start = load_trajectory(planned["case1_bezier"])
    scenario = load_scenario(start.scenario_file)
    q0 = start.q_rad[0]
    t, q = rest_to_rest(CONFIG, q0, q0 + np.array([0.04, -0.04]))
    _, tip = forward_kinematics(scenario.arm, q)
    meta = {
        "scenario": "case1",
        "planner": "fuzz",
        "scenario_file": str(start.scenario_file),
        "scenario_sha256": scenario.digest,
        "dt_s": float(t[1] - t[0]),
        "units": {"time_s": "s", "q_rad": "rad", "xy_cm": "cm"},
    }
    return {"time_s": t, "q_rad": q, "xy_cm": tip}, meta, scenario.arm


def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, array, allow_pickle=False)
    return buf.getvalue()


def _npz(arrays: dict[str, np.ndarray], meta: dict | None, compression: int) -> bytes:
    members = {
        "format": np.array(TRAJECTORY_FORMAT),
        "format_version": np.array(TRAJECTORY_VERSION),
        **arrays,
    }
    if meta is not None:
        members["meta_json"] = np.array(json.dumps(meta))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=compression) as zf:
        for name, array in members.items():
            zf.writestr(f"{name}.npy", _npy(array))
    return buf.getvalue()


UNIT_SCALES = {
    "time_s": [1e3, 1e-3, 60.0],  # ms, ks, minutes
    "q_rad": [180.0 / np.pi, 1.0 / (2 * np.pi), 1e3],  # degrees, turns, mrad
    "xy_cm": [10.0, 0.01, 1.0 / 2.54],  # mm, m, inches
}
dtypes = st.sampled_from(["<f4", "<i8", "|u1", "|b1", "<c16", "<U5", "|S3", ">f8"])


@st.composite
def mutated(draw: st.DrawFn, base: tuple[dict[str, np.ndarray], dict, Arm]) -> bytes:
    """A trajectory file made from ``base`` with one to three changes, some of them kept
    consistent (the tip path follows a changed joint path, ``dt_s`` a changed time grid) so
    that the later checks are reached: the limits, the collision check, the plan."""
    arrays = {k: v.copy() for k, v in base[0].items()}
    meta: dict | None = json.loads(json.dumps(base[1]))
    arm = base[2]
    for _ in range(draw(st.integers(1, 3))):
        # Hypothesis leans towards the first choices: the ones that reach the later checks.
        kind = draw(
            st.sampled_from(
                [
                    "jump",
                    "units",
                    "meta",
                    "extra",
                    "time",
                    "nonfinite",
                    "retype",
                    "reshape",
                    "drop",
                ]
            )
        )
        name = draw(st.sampled_from(ARRAYS))
        floats = name in arrays and arrays[name].dtype.kind == "f"
        if kind == "drop":
            if draw(st.integers(0, 3)):
                arrays.pop(name, None)
            else:
                meta = None
        elif kind == "extra":  # harmless: another member, another key
            arrays[draw(st.sampled_from(["notes", "speed", "q_deg"]))] = np.zeros(3)
            if meta is not None:
                meta[draw(st.sampled_from(["comment", "operator"]))] = "x"
        elif kind == "retype" and name in arrays:
            arrays[name] = base[0][name].astype(np.dtype(draw(dtypes)))
        elif kind == "reshape" and name in arrays:
            shape = tuple(draw(st.lists(st.integers(0, 50), max_size=3)))
            arrays[name] = np.zeros(shape)
        elif kind == "nonfinite" and floats and arrays[name].size:
            flat = arrays[name].reshape(-1).astype(float)
            flat[draw(st.integers(0, flat.size - 1))] = draw(
                st.sampled_from([np.nan, np.inf, -np.inf])
            )
            arrays[name] = flat.reshape(arrays[name].shape)
        elif kind == "time" and "time_s" in arrays and arrays["time_s"].dtype.kind == "f":
            t = arrays["time_s"].astype(float)
            how = draw(st.sampled_from(["swap", "repeat", "reverse", "shift", "negative"]))
            i = draw(st.integers(0, t.size - 2))
            if how == "swap":
                t[i], t[i + 1] = t[i + 1], t[i]
            elif how == "repeat":
                t[i + 1] = t[i]
            elif how == "reverse":
                t = t[::-1].copy()
            elif how == "shift":
                t = t + draw(st.sampled_from([0.5, -0.5, 1e-9]))
            else:
                t = -t
            arrays["time_s"] = t
        elif kind == "units" and floats:
            scale = draw(st.sampled_from(UNIT_SCALES[name]))
            arrays[name] = arrays[name] * scale
            if name == "time_s" and meta is not None and draw(st.booleans()):
                meta["dt_s"] = float(base[1]["dt_s"]) * scale  # the file agrees with itself
            if name == "q_rad" and arrays[name].shape[-1:] == (2,) and draw(st.booleans()):
                arrays["xy_cm"] = forward_kinematics(arm, arrays["q_rad"])[1]
        elif kind == "jump" and "q_rad" in arrays and arrays["q_rad"].shape[-1:] == (2,):
            q = arrays["q_rad"].astype(float).reshape(-1, 2)
            if not q.size:
                continue
            q[draw(st.integers(0, q.shape[0] - 1)), draw(st.integers(0, 1))] += draw(
                st.sampled_from([0.001, 0.01, -0.3, 2.0, 1e6])
            )
            arrays["q_rad"] = q
            if draw(st.booleans()):
                arrays["xy_cm"] = forward_kinematics(arm, q)[1]
        elif kind == "meta" and meta is not None:
            key, value = draw(
                st.sampled_from(
                    [
                        ("units", {"time_s": "ms", "q_rad": "rad", "xy_cm": "cm"}),
                        ("units", {"time_s": "s", "q_rad": "deg", "xy_cm": "cm"}),
                        ("units", "SI"),
                        ("dt_s", 0.0),
                        ("dt_s", -0.01),
                        ("dt_s", "10 ms"),
                        ("dt_s", 10.0),
                        ("dt_s", None),
                        ("scenario_file", "no/such/scenario.toml"),
                        ("scenario_file", 42),
                        ("scenario_sha256", "0" * 64),
                        ("scenario_file", None),
                    ]
                )
            )
            if value is None:
                meta.pop(key, None)
            else:
                meta[key] = value
    raw = bytearray(_npz(arrays, meta, draw(st.sampled_from([zipfile.ZIP_STORED, 8]))))
    damage = draw(st.sampled_from(["none"] * 8 + ["flip", "cut"]))
    if damage == "flip":
        for _ in range(draw(st.integers(1, 4))):
            raw[draw(st.integers(0, len(raw) - 1))] ^= draw(st.integers(1, 255))
    elif damage == "cut":
        raw = raw[: draw(st.integers(0, len(raw) - 1))]
    return bytes(raw)


def _replay_or_refusal(raw: bytes) -> str | None:
    """Run ``hw.replay FILE --port ...`` on ``raw``: None if it got as far as the port, else
    the refusal's line, after checking the contract."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = folder / "fuzzed.npz"
        path.write_bytes(raw)
        out, err = io.StringIO(), io.StringIO()
        opened = mock.patch.object(session, "open_board", side_effect=PortReached)
        try:
            with opened, contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = replay.main([str(path), "--port", "/dev/planar2r-fuzz", "--quiet"])
        except PortReached:
            code = None
        assert sorted(p.name for p in folder.iterdir()) == ["fuzzed.npz"]  # nothing written
        assert path.read_bytes() == raw
    text = err.getvalue()
    if code is None:
        assert text == "", text
        return None
    assert code == 1, (code, text)
    assert text.startswith(f"error: {path}: ") and text.count("\n") == 1, text
    assert "Traceback" not in text and "np.float64" not in text, text
    return text


def test_the_base_trajectory_passes_every_check(base) -> None:
    assert _replay_or_refusal(_npz(base[0], base[1], zipfile.ZIP_DEFLATED)) is None


@pytest.mark.parametrize(
    ("member", "fragment"),
    [(m, f": {m}: ") for m in MEMBERS],
)
def test_each_missing_member_is_named(base, member, fragment) -> None:
    arrays = {k: v for k, v in base[0].items() if k != member}
    raw = _npz(arrays, None if member == "meta_json" else base[1], zipfile.ZIP_STORED)
    if member in ("format", "format_version"):
        buf = io.BytesIO()
        with zipfile.ZipFile(io.BytesIO(raw)) as src, zipfile.ZipFile(buf, "w") as dst:
            for info in src.infolist():
                if info.filename != f"{member}.npy":
                    dst.writestr(info, src.read(info))
        raw = buf.getvalue()
    refusal = _replay_or_refusal(raw)
    assert refusal is not None and fragment in refusal, refusal


@SETTINGS
@given(data=st.data())
def test_a_mutated_trajectory_runs_only_if_valid_and_is_refused_by_name(base, data) -> None:
    raw = data.draw(mutated(base))
    refusal = _replay_or_refusal(raw)
    if refusal is None:
        # It reached the port: the file must be what the harness reads as a trajectory.
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "valid.npz"
            path.write_bytes(raw)
            trajectory = load_trajectory(path)
        assert np.all(np.diff(trajectory.time_s) > 0) and np.all(np.isfinite(trajectory.q_rad))
