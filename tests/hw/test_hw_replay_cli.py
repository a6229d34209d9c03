"""``python -m hw.replay``: dry run, clear errors, and nothing sent before every check passes."""

from __future__ import annotations

import os
import struct
import threading
import tty

import numpy as np
import pytest

from hw import preflight, replay, session
from hw import protocol as p
from tests.conftest import ROOT
from tests.hw.simboard import FAST_SIM, edited_config, step_plan


@pytest.fixture
def traj(planned):
    """A trajectory planned by this checkout, with its scenario beside it."""
    return planned["case1_bezier"]


@pytest.mark.parametrize(
    ("options", "fragment"),
    [
        (["--sim-speed", "2", "--port", "/dev/null"], "--sim-speed needs --sim"),
        (["--sim", "--sim-speed", "0"], "--sim-speed must be in (0, 4] (got 0.0)"),
        (["--sim", "--sim-speed", "4.5"], "--sim-speed must be in (0, 4] (got 4.5)"),
    ],
)
def test_a_fast_simulated_clock_is_refused_off_the_simulator_or_out_of_range(
    traj, options, fragment, capsys
) -> None:
    assert replay.main([str(traj), "--set-start", "--quiet", *options]) == 1
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err


def test_dry_run_prints_the_plan_without_a_port(traj, capsys) -> None:
    assert replay.main([str(traj), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "shoulder:" in out and "elbow:" in out and "peak" in out and "moves" in out


@pytest.mark.parametrize(
    ("make", "fragment"),
    [
        (lambda d: d.joinpath("x.npz").write_bytes(b"not a zip") and d / "x.npz", "not a readable"),
        (
            lambda d: (np.savez(d / "y.npz", a=np.zeros(3)), d / "y.npz")[1],
            "not a planar2r trajectory",
        ),
    ],
)
def test_a_bad_file_fails_before_any_port_is_opened(
    tmp_path, capsys, monkeypatch, make, fragment
) -> None:
    opened = []
    monkeypatch.setattr(session, "open_board", lambda *a: opened.append(a))
    path = make(tmp_path)
    assert replay.main([str(path), "--port", "/dev/null"]) == 1
    assert fragment in capsys.readouterr().err
    assert opened == []


def test_a_trajectory_beyond_a_limit_is_refused_before_any_port(
    traj, tmp_path, capsys, monkeypatch
) -> None:
    config = (
        (ROOT / "hw" / "steppers.toml")
        .read_text()
        .replace("max_velocity_rad_s = 2.0", "max_velocity_rad_s = 0.3")
    )
    (tmp_path / "c.toml").write_text(config)
    opened = []
    monkeypatch.setattr(session, "open_board", lambda *a: opened.append(a))
    assert (
        replay.main([str(traj), "--config", str(tmp_path / "c.toml"), "--port", "/dev/null"]) == 1
    )
    err = capsys.readouterr().err
    assert "elbow speed" in err and "breaks the limit 0.3 rad/s" in err
    assert opened == []


def test_a_port_that_does_not_exist_is_named(traj, capsys) -> None:
    assert replay.main([str(traj), "--port", "/dev/planar2r-nope"]) == 1
    assert "/dev/planar2r-nope cannot be opened" in capsys.readouterr().err


def test_a_busy_port_is_refused(traj, capsys) -> None:
    import serial

    master, slave = os.openpty()
    name = os.ttyname(slave)
    holder = serial.Serial(name, exclusive=True)
    try:
        assert replay.main([str(traj), "--port", name]) == 1
        assert f"{name} is busy" in capsys.readouterr().err
    finally:
        holder.close()
        os.close(master)
        os.close(slave)


def test_no_board_found_lists_the_ports_and_the_options(traj, monkeypatch, capsys) -> None:
    class Port:
        device, description, vid = "/dev/ttyS0", "a serial port", None

    import serial.tools.list_ports as lp

    monkeypatch.setattr(lp, "comports", lambda: [Port()])
    assert replay.main([str(traj)]) == 1
    err = capsys.readouterr().err
    assert "no Arduino board found" in err and "/dev/ttyS0 (a serial port)" in err
    assert "--port" in err and "--sim" in err and "--dry-run" in err


def _fake_board(reply_version: int | None):
    """A pty whose far end answers IDENTIFY with the given protocol version, or never."""
    master, slave = os.openpty()
    tty.setraw(slave)
    stop = threading.Event()

    def serve() -> None:
        parser = p.FrameParser()
        while not stop.is_set():
            try:
                data = os.read(master, 256)
            except OSError:
                return
            for frame in parser.feed(data):
                if reply_version is not None and frame.payload[0] == p.Cmd.IDENTIFY:
                    info = bytes([p.Rsp.IDENTIFY, frame.payload[1], reply_version, 1, 39, 16])
                    os.write(master, p.encode_frame(0, info + struct.pack("<I", 2_000_000)))

    threading.Thread(target=serve, daemon=True).start()
    return os.ttyname(slave), lambda: (stop.set(), os.close(master), os.close(slave))


@pytest.mark.parametrize(
    ("version", "fragment"),
    [
        (p.PROTOCOL_VERSION - 1, f"speaks protocol version {p.PROTOCOL_VERSION - 1}"),
        (None, "no answer"),
    ],
)
def test_a_board_of_another_protocol_or_none_is_refused(traj, version, fragment, capsys) -> None:
    port, close = _fake_board(version)
    try:
        args = replay.build_parser().parse_args([str(traj), "--set-start"])
        with pytest.raises(Exception, match=fragment):
            # A board that resets when asked (none here): the short boot wait.
            replay.run(args, port=port, reset=lambda: None)
    finally:
        close()


def test_the_run_refuses_while_the_board_does_not_know_where_the_arm_is(traj, capsys) -> None:
    from hw.simulator import SimulatedUno

    with SimulatedUno() as sim:
        for extra in ([], ["--approach"]):
            args = replay.build_parser().parse_args([str(traj), "--quiet", *extra])
            with pytest.raises(Exception, match="does not know where the arm is"):
                replay.run(args, port=sim.port, reset=sim.reset)
        sim.close()
        pins = sim.pins()
    assert pins.step_us[0].size == pins.step_us[1].size == 0


def test_a_new_user_run_reconnect_approach_home_run_sequence(traj, tmp_path, capsys) -> None:
    """Run, reconnect (the UNO resets), --approach: refused until homed; home; run: exact."""
    from hw import home
    from hw.config import load_config
    from hw.simulator import SimulatedUno

    # Faster homing, so the test is short.
    fast = edited_config(tmp_path, fast_homing=True, clock_speed=FAST_SIM)
    config = load_config(fast)
    cfg = ["--config", str(fast), "--quiet"]
    with SimulatedUno(config=config, start_steps=(102, -204), speed=FAST_SIM) as sim:
        first = replay.build_parser().parse_args([str(traj), "--set-start", *cfg])
        assert replay.run(first, port=sim.port, reset=sim.reset) == 0
        again = replay.build_parser().parse_args([str(traj), "--approach", *cfg])
        with pytest.raises(Exception, match="does not know where the arm is"):
            replay.run(again, port=sim.port, reset=sim.reset)
        # python -m hw.home homes and parks; the next connection resets the UNO again, and
        # with it the homing: --approach is refused once more.
        assert (
            home.run(home.build_parser().parse_args(cfg[:2]), port=sim.port, reset=sim.reset) == 0
        )
        with pytest.raises(Exception, match="does not know where the arm is"):
            replay.run(again, port=sim.port, reset=sim.reset)
        # replay --home homes in its own connection, then approaches the start and runs.
        homed = replay.build_parser().parse_args([str(traj), "--home", *cfg])
        assert replay.run(homed, port=sim.port, reset=sim.reset) == 0
        sim.close()
        pins = sim.pins()
    out = capsys.readouterr().out
    assert out.count("step counts exact") == 2 and "approach:" in out
    # The simulated arm's own position (the pin log, not the board's counters) ends at the
    # trajectory's end: the homed frame is the arm's true one.
    plan = step_plan(traj, config)
    for a in (0, 1):
        assert (102, -204)[a] + pins.net_steps(a) == plan.axes[a].end_steps


def test_a_trajectory_through_an_obstacle_is_refused_even_in_a_dry_run(
    traj, tmp_path, capsys
) -> None:
    from harness.core.kinematics import inverse_kinematics
    from harness.core.scenario_file import load_scenario
    from harness.core.trajectory import Trajectory, load_trajectory
    from planners.curves import StraightLinePlanner

    good = load_trajectory(traj)
    scenario = load_scenario(good.scenario_file)
    xy = StraightLinePlanner("line", 400).generate(scenario).xy
    q = inverse_kinematics(scenario.arm, xy, check=False)
    t = np.linspace(0.0, 20.0, len(q))  # slow enough for every speed limit
    meta = {**good.meta, "dt_s": float(t[1])}
    Trajectory(t, q, xy, meta, good.scenario_file).save(tmp_path / "line.npz")
    assert replay.main([str(tmp_path / "line.npz"), "--dry-run"]) == 1
    err = capsys.readouterr().err
    assert "is not clear of case1.toml" in err and "has a clearance of -" in err


def test_without_its_scenario_a_trajectory_runs_only_when_told(traj, tmp_path, capsys) -> None:
    import shutil

    shutil.copy(traj, tmp_path / "t.npz")
    assert replay.main([str(tmp_path / "t.npz"), "--dry-run"]) == 1
    assert "give --unchecked" in capsys.readouterr().err
    assert replay.main([str(tmp_path / "t.npz"), "--dry-run", "--unchecked"]) == 0
    assert "NOT collision-checked" in capsys.readouterr().out


def test_the_live_view_shows_commanded_against_reported_position(traj, capsys) -> None:
    from hw.link import Status
    from hw.runner import commanded_steps

    plan = step_plan(traj)
    # Oracle for the commanded position: the planned step times counted by a plain loop.
    t = 1.0
    for ax in plan.axes:
        by_loop = ax.start_steps + sum(
            int(d) for tick, d in zip(ax.step_ticks, ax.step_dirs, strict=True) if tick <= t * 2e6
        )
        assert commanded_steps(ax, t) == by_loop
    replay._live_view(plan)(t, Status("running", 0, (300, -250), 10, 0))
    err = capsys.readouterr().err
    c0, c1 = (commanded_steps(ax, t) for ax in plan.axes)
    assert f"shoulder {c0:+6d} cmd   +300 board ({300 - c0:+d})" in err
    assert f"elbow {c1:+6d} cmd   -250 board ({-250 - c1:+d})" in err


def test_sim_checks_the_pin_log_not_only_the_board_counters(traj, capsys) -> None:
    plan = step_plan(traj)
    net = tuple(int(ax.step_dirs.sum()) for ax in plan.axes)  # the planned steps, summed
    assert replay.main([str(traj), "--sim", "--quiet"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("simulator pin log"))
    assert f"net STEP pulses {net}, commanded {net}" in line


def test_the_execution_margin_bounds_how_far_any_link_point_strays_by_brute_force() -> None:
    from harness.core.kinematics import Arm, forward_kinematics
    from hw.config import DEFAULT_CONFIG, load_config

    arm, config = Arm(link_lengths=(30.0, 20.0)), load_config(DEFAULT_CONFIG)
    margin = preflight.execution_margin_cm(arm, config)
    half = [0.5 / abs(ax.steps_per_rad) + ax.max_velocity_rad_s * 20e-6 for ax in config.axes]
    rng = np.random.default_rng(0)
    worst = 0.0
    for q in rng.uniform([0.0, -2.4], [np.pi, 2.4], (200, 2)):
        e0, t0 = forward_kinematics(arm, q)
        for s1 in (-1, 1):
            for s2 in (-1, 1):
                e1, t1 = forward_kinematics(arm, q + np.array([s1 * half[0], s2 * half[1]]))
                for r in np.linspace(0.0, 1.0, 11):  # points along both links
                    worst = max(worst, float(np.hypot(*(r * (e1 - e0)))))
                    p0, p1 = e0 + r * (t0 - e0), e1 + r * (t1 - e1)
                    worst = max(worst, float(np.hypot(*(p1 - p0))))
    assert worst <= margin + 1e-12
    assert worst > 0.9 * margin  # and the bound is not loose


def test_a_plan_closer_to_an_obstacle_than_the_steppers_can_hold_is_refused(
    tmp_path, capsys
) -> None:
    from harness.cli import main as harness_main
    from tests.conftest import SCENARIOS

    assert (
        harness_main(
            ["plan", str(SCENARIOS / "case2.toml"), "--planner", "shortest", "--out", str(tmp_path)]
        )
        == 0
    )
    capsys.readouterr()
    assert replay.main([str(tmp_path / "case2_shortest.npz"), "--dry-run"]) == 1
    err = capsys.readouterr().err
    assert "keeps only 0.009 cm" in err and "min_clearance_cm >= 0.07" in err


def _edited(traj, folder, name: str, **change):
    """The trajectory with some of its fields replaced, saved (with its scenario) as NAME."""
    from harness.core.trajectory import Trajectory, load_trajectory

    good = load_trajectory(traj)
    fields = {"time_s": good.time_s, "q_rad": good.q_rad, "xy_cm": good.xy_cm, "meta": good.meta}
    fields.update(change)
    edited = Trajectory(scenario_file=good.scenario_file, **fields)  # type: ignore[arg-type]
    return edited.save(folder / name)


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        (
            lambda g: {"time_s": g.time_s * 1000.0},
            "time_s: samples 0 and 1 are 9.97948 s apart, but meta_json.dt_s says 0.00997948 s",
        ),
        (
            lambda g: {"q_rad": np.degrees(g.q_rad)},
            "xy_cm: sample 0 lies",
        ),
        (
            lambda g: {"meta": {**g.meta, "units": {**g.meta["units"], "xy_cm": "mm"}}},
            "meta_json.units.xy_cm: hw.replay reads xy_cm in 'cm' only (got 'mm')",
        ),
        (
            lambda g: {"meta": {**g.meta, "dt_s": "fast"}},
            "meta_json.dt_s: must be the samples' spacing, a positive number [s] (got 'fast')",
        ),
    ],
    ids=["milliseconds", "degrees", "millimetres", "dt-not-a-number"],
)
def test_a_trajectory_in_other_units_is_refused_by_file_and_field(
    traj, tmp_path, capsys, change, fragment
) -> None:
    from harness.core.trajectory import load_trajectory

    path = _edited(traj, tmp_path, "units.npz", **change(load_trajectory(traj)))
    assert replay.main([str(path), "--dry-run"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}: ") and err.count("\n") == 1
    assert fragment in err, err


def test_a_limit_broken_by_a_sample_names_the_file_the_field_and_the_value(
    traj, tmp_path, capsys
) -> None:
    from harness.core.trajectory import load_trajectory

    good = load_trajectory(traj)
    t = good.time_s / 3.0  # three times as fast
    path = _edited(traj, tmp_path, "fast.npz", time_s=t, meta={**good.meta, "dt_s": float(t[1])})
    assert replay.main([str(path), "--dry-run"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}: q_rad sample ")
    assert "speed" in err and "breaks the limit" in err and err.count("\n") == 1
