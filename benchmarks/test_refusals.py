"""How fast and how small a refusal of a hostile input is (target: within 2 s and 200 MB).

Each benchmark times the refusal and records the peak Python allocation of one refusal
(tracemalloc) in the benchmark's extra_info, printed in `make benchmark`'s JSON and table.
"""

from __future__ import annotations

import io
import json
import tracemalloc
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from harness.core.errors import HarnessError
from harness.core.scenario_file import load_scenario
from harness.core.trajectory import load_trajectory

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _peak_mb(fn: Callable[[], object]) -> float:
    tracemalloc.start()
    try:
        with pytest.raises(HarnessError):
            fn()
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def _refuse(benchmark, fn: Callable[[], object]) -> None:
    peak = _peak_mb(fn)
    benchmark.extra_info["peak_mb"] = round(peak, 2)
    print(f"\n{benchmark.name}: peak allocation {peak:.2f} MB")

    def run() -> None:
        try:
            fn()
        except HarnessError:
            return
        raise AssertionError("accepted")

    benchmark(run)


@pytest.fixture(scope="module")
def hostile(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("hostile")
    text = (SCENARIOS / "case2.toml").read_text(encoding="utf-8")
    files = {
        "big": text + "\n# " + "x" * (16 * 1024 * 1024) + "\n",
        "nested": text.replace("[arm]", "x = " + "[" * 100000 + "]" * 100000 + "\n[arm]", 1),
        "obstacles": text
        + "".join(
            f'\n[[obstacles]]\nshape = "circle"\ncenter = [{i % 90 - 45}, 48]\nradius = 0.1\n'
            for i in range(20000)
        ),
    }
    out = {}
    for name, body in files.items():
        (d / f"{name}.toml").write_text(body, encoding="utf-8")
        out[name] = d / f"{name}.toml"
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (10**12, 2)}
    )
    with zipfile.ZipFile(d / "huge.npz", "w") as zf:
        zf.writestr("format.npy", _npy(np.array("planar2r-trajectory")))
        zf.writestr("format_version.npy", _npy(np.array(1)))
        zf.writestr("time_s.npy", _npy(np.linspace(0, 1, 3)))
        zf.writestr("q_rad.npy", header.getvalue())
    with zipfile.ZipFile(d / "deep.npz", "w") as zf:
        zf.writestr("meta_json.npy", _npy(np.array(json.dumps({"a": 1})[:-1] + "[" * 10**6)))
    out["huge.npz"], out["deep.npz"] = d / "huge.npz", d / "deep.npz"
    return out


def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, array, allow_pickle=False)
    return buf.getvalue()


@pytest.mark.parametrize("name", ["big", "nested", "obstacles"])
def test_refuse_hostile_scenario(benchmark, hostile, name: str) -> None:
    _refuse(benchmark, lambda: load_scenario(hostile[name]))


@pytest.mark.parametrize("name", ["huge.npz", "deep.npz"])
def test_refuse_hostile_trajectory(benchmark, hostile, name: str) -> None:
    _refuse(benchmark, lambda: load_trajectory(hostile[name]))
