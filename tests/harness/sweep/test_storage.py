"""The sweep folder: rows stored and read back whole, an unreadable part's runs missing, and an
``--out`` folder refused unless it is new, empty or a sweep of the same suite to resume."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from harness.bench.metrics import METRICS
from harness.sweep.runs import SweepError
from harness.sweep.storage import (
    MANIFEST,
    SWEEP_FORMAT,
    check_folder,
    columns,
    read_runs,
    stored_ids,
    write_manifest,
    write_part,
)
from harness.sweep.suite import Suite


def _suite(name: str = "s", digest: str = "ab" * 32) -> Suite:
    return Suite(name, "", 1, (("open", 2),), {"line": {"kind": "line"}}, Path("s.toml"), digest)


def _sweep(tmp_path: Path) -> Path:
    out = tmp_path / "sweep"
    write_manifest(out, _suite())
    return out


def test_rows_come_back_sorted_with_every_column_and_the_missing_ones_empty(tmp_path) -> None:
    out = _sweep(tmp_path)
    write_part(out / "runs", "part-b.parquet", [{"run_id": "z/line/0", "success": True}])
    write_part(out / "runs", "part-a.parquet", [{"run_id": "a/line/1", "length_cm": 3.5}])
    rows = read_runs(out).to_pylist()
    assert [r["run_id"] for r in rows] == ["a/line/1", "z/line/0"]
    assert list(rows[0]) == [name for name, _, _ in columns()]
    first, last = rows
    assert first["length_cm"] == 3.5 and math.isnan(last["length_cm"])
    assert last["success"] is True and first["success"] is False
    assert first["path_exists"] is False and first["iterations"] == 0
    assert first["failure_reason"] == "" and first["worker"] == ""


def test_an_unreadable_part_is_set_aside_and_its_runs_count_as_missing(tmp_path) -> None:
    out = _sweep(tmp_path)
    write_part(out / "runs", "part-1.parquet", [{"run_id": "a/line/0"}, {"run_id": "b/line/0"}])
    bad = write_part(out / "runs", "part-2.parquet", [{"run_id": "c/line/0"}])
    bad.write_bytes(bad.read_bytes()[:20])
    assert stored_ids(out) == {"a/line/0", "b/line/0"}
    assert not bad.exists() and (out / "runs" / "corrupt-part-2.parquet").is_file()
    assert [r["run_id"] for r in read_runs(out).to_pylist()] == ["a/line/0", "b/line/0"]


def test_the_manifest_names_the_suite_and_is_written_once(tmp_path) -> None:
    out = _sweep(tmp_path)
    found = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    assert (found["suite"], found["suite_sha256"], found["scenarios"]) == ("s", "ab" * 32, 2)
    assert found["planners"] == ["line"]
    write_manifest(out, _suite("other"))
    assert json.loads((out / MANIFEST).read_text(encoding="utf-8"))["suite"] == "s"


def test_a_folder_without_a_sweep_reads_as_an_error(tmp_path) -> None:
    with pytest.raises(SweepError, match="holds no sweep"):
        read_runs(tmp_path)


def test_only_a_new_or_empty_folder_or_a_resume_of_the_same_suite_is_accepted(tmp_path) -> None:
    check_folder(tmp_path / "new", _suite(), resume=False)
    (tmp_path / "empty").mkdir()
    check_folder(tmp_path / "empty", _suite(), resume=True)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine", encoding="utf-8")
    with pytest.raises(SweepError, match="holds no sweep"):
        check_folder(tmp_path / "full", _suite(), resume=False)
    out = _sweep(tmp_path)
    with pytest.raises(SweepError, match="pass --resume"):
        check_folder(out, _suite(), resume=False)
    check_folder(out, _suite(), resume=True)
    with pytest.raises(SweepError, match=r"suite 'other'.*refusing to mix"):
        check_folder(out, _suite("other"), resume=True)
    with pytest.raises(SweepError, match="holds a sweep of suite 's'"):
        check_folder(out, _suite(digest="cd" * 32), resume=True)
    # A sweep of an earlier format (no stored paths; no stored histories) is not resumed
    # into this one.
    assert SWEEP_FORMAT == 3
    manifest = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    for old in (1, 2):
        (out / MANIFEST).write_text(json.dumps({**manifest, "format": old}), encoding="utf-8")
        with pytest.raises(SweepError, match=rf"format {old}, .* format 3 .*remove"):
            check_folder(out, _suite(), resume=True)


#: The columns of every sweep stored so far, in order, with their Arrow types.
STORED = (
    *(("run_id", "string"), ("suite", "string"), ("scenario", "string")),
    *(("scenario_sha256", "string"), ("family", "string"), ("family_index", "int64")),
    *(("obstacle_count", "int64"), ("clutter", "double"), ("shapes", "string")),
    *(("link_radius_cm", "double"), ("elbow", "string"), ("path_exists", "bool")),
    *(("reference_length_cm", "double"), ("planner", "string"), ("planner_kind", "string")),
    *(("planner_options", "string"), ("budget_s", "double"), ("budget_checks", "int64")),
    *(("budget_iterations", "int64"), ("seed", "int64"), ("success", "bool")),
    *(("failure_reason", "string"), ("failure_detail", "string"), ("budget_ended", "string")),
    *(("length_cm", "double"), ("arc_length_cm", "double"), ("gap_pct", "double")),
    *(("min_clearance_cm", "double"), ("max_curvature_per_cm", "double")),
    *(("smoothness_per_cm", "double"), ("motion_time_s", "double")),
    *(("planning_time_s", "double"), ("simplification_time_s", "double")),
    *(("iterations", "int64"), ("states", "int64"), ("collision_checks", "int64")),
    ("path_xy_cm", "list<item: float>"),
    *(("history_time_s", "list<item: double>"), ("history_length_cm", "list<item: double>")),
    *(("run_time_s", "double"), ("worker", "string"), ("host", "string")),
    *(("machine", "string"), ("versions", "string"), ("finished_utc", "string")),
    # Registered metrics that are not fields of the run record, in the registry's order.
    *(("torque_margin", "double"), ("torque_motion_time_s", "double")),
)


def test_the_columns_are_those_of_every_stored_sweep_and_the_metrics_in_their_order() -> None:
    assert [(name, str(typ)) for name, typ, _ in columns()] == list(STORED)
    # The quality columns are the registered metrics in the registry's order, under the
    # sweep's names (it calls the integral of curvature squared smoothness_per_cm and keeps
    # no joint length), with the gap to the reference after the arc length.
    names = [name for name, _ in STORED]
    quality = names[names.index("budget_ended") + 1 : names.index("planning_time_s")]
    quality += names[names.index("finished_utc") + 1 :]
    sweep_name = {"curvature_sq_integral_per_cm": "smoothness_per_cm"}
    metrics = [sweep_name.get(m.name, m.name) for m in METRICS if m.name != "joint_length_rad"]
    assert quality == [*metrics[:2], "gap_pct", *metrics[2:]]


def test_a_stored_path_reads_back_whole_or_within_the_tolerance(tmp_path) -> None:
    from harness.core.polyline import polyline_length
    from harness.sweep.storage import PATH_TOLERANCE_CM, PATH_WHOLE_UP_TO, path_of, stored_path

    rng = np.random.default_rng(4)
    short = np.cumsum(rng.normal(size=(40, 2)), axis=0) + 20.0
    t = np.linspace(0.0, 2.0, 1001)
    dense = np.column_stack([10 + 25 * np.cos(t), 5 + 25 * np.sin(t)])
    assert len(dense) > PATH_WHOLE_UP_TO >= len(short)
    (tmp_path / "sweep.json").write_text(json.dumps({"format": SWEEP_FORMAT}), encoding="utf-8")
    rows = [
        {"run_id": "a", "path_xy_cm": stored_path(short)},
        {"run_id": "b", "path_xy_cm": stored_path(dense)},
        {"run_id": "c"},  # a failed run: no path
    ]
    write_part(tmp_path / "runs", "part-0.parquet", rows)
    back = {r["run_id"]: path_of(r) for r in read_runs(tmp_path).to_pylist()}
    np.testing.assert_array_equal(back["a"], short.astype(np.float32))
    assert back["c"].shape == (0, 2)
    kept = back["b"]
    assert 2 < len(kept) < len(dense) / 10
    # Each dense sample lies within the tolerance (and float32's rounding) of a stored segment.
    a, b = kept[:-1], kept[1:]
    ab = b - a
    tt = np.clip(((dense[:, None, :] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    dist = np.linalg.norm(dense[:, None, :] - (a + tt[..., None] * ab), axis=-1).min(axis=1)
    assert dist.max() <= PATH_TOLERANCE_CM + 1e-5
    # Chords are shorter than their arcs: by 2 um here, within 0.01 cm.
    assert polyline_length(kept) == pytest.approx(polyline_length(dense), abs=0.01)


def test_a_stored_history_keeps_every_change_and_thins_a_long_one_keeping_both_ends(
    tmp_path,
) -> None:
    from harness.sweep.storage import HISTORY_MAX_POINTS, history_of, stored_history

    # A best length that stays for a while, then improves, then (joint space) rises.
    history = [(0.1, 50.0), (0.2, 50.0), (0.3, 48.5), (0.4, 48.5), (0.5, 49.0)]
    assert stored_history(history) == ([0.1, 0.3, 0.5], [50.0, 48.5, 49.0])
    assert stored_history([]) == ([], [])
    n = 3 * HISTORY_MAX_POINTS + 7
    long = [(0.001 * (i + 1), 100.0 - 0.01 * i) for i in range(n)]
    times, lengths = stored_history(long)
    assert len(times) == len(lengths) == HISTORY_MAX_POINTS
    assert (times[0], lengths[0]) == long[0] and (times[-1], lengths[-1]) == long[-1]
    assert set(zip(times, lengths, strict=True)) <= set(long)
    assert np.all(np.diff(times) > 0.0)
    assert stored_history(long) == (times, lengths)  # the same entries every time
    (tmp_path / "sweep.json").write_text(json.dumps({"format": SWEEP_FORMAT}), encoding="utf-8")
    rows = [
        {"run_id": "a", "history_time_s": times, "history_length_cm": lengths},
        {"run_id": "b"},  # no history
    ]
    write_part(tmp_path / "runs", "part-0.parquet", rows)
    back = {r["run_id"]: history_of(r) for r in read_runs(tmp_path).to_pylist()}
    np.testing.assert_array_equal(back["a"][0], times)
    np.testing.assert_array_equal(back["a"][1], lengths)
    assert back["b"][0].shape == back["b"][1].shape == (0,)
