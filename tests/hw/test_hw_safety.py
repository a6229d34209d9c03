"""What makes the firmware safe on a bench, checked on the simulator's pin log: sessions, the
watchdog, step limits, homing on endstops, the e-stop, and the boot and start-time fixes."""

from __future__ import annotations

import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from hw import protocol as p
from hw.config import load_config, radians_to_steps
from hw.homing import home_axis, move_to
from hw.pinlog import read_pin_log
from hw.runner import configure_board, run_plan
from hw.session import open_board
from hw.simulator import SimulatedUno
from tests.hw.simboard import CONFIG, edited_config, session, start_replay, step_plan
from tests.hw.simwait import (
    DEADLINE_S,
    first_line_starting,
    join_run,
    stop_bytes_taken_us,
    wait_for_log,
    wait_for_steps,
    wait_until,
)

US_PER_TICK = 0.5


def _fast_config(tmp_path: Path):
    """Faster homing (see :func:`tests.hw.simboard.edited_config`)."""
    return load_config(edited_config(tmp_path, fast_homing=True))


def _replies(stream, parser, want: int, timeout_s: float = DEADLINE_S) -> list[bytes]:
    """The next `want` frames from the board, whatever they are."""
    got: list[bytes] = []
    deadline = time.monotonic() + timeout_s
    while len(got) < want:
        assert time.monotonic() < deadline, f"{len(got)} of {want} replies within {timeout_s:g} s"
        got += [f.payload for f in parser.feed(stream.read(stream.in_waiting or 1))]
    return got


def test_no_motion_without_a_session_a_known_position_or_inside_the_limits() -> None:
    with SimulatedUno() as sim:
        stream = open_board(sim.port, 250000, sim.reset)  # waits for the BOOT frame
        parser = p.FrameParser()
        # Straight after boot, no IDENTIFY: a move and a START are refused, nothing moves.
        stream.write(p.encode_frame(0, p.cmd_queue_move(0, 2000, 50, 0, p.FLAG_LAST)))
        stream.write(p.encode_frame(1, p.cmd_start(1000)))
        refusals = [r for r in _replies(stream, parser, 2) if r[0] == p.Rsp.REFUSED]
        assert [r[4] for r in refusals] == [5, 5]  # no session
        stream.close()
        stream, link = session(sim)
        with pytest.raises(Exception, match="position is unknown"):
            link.call(p.cmd_queue_move(0, 2000, 50, 0, p.FLAG_LAST))
        link.recover()
        configure_board(link, CONFIG)
        link.call(p.cmd_set_position(0, 0))
        upper = round(float(radians_to_steps(CONFIG.axes[0], np.pi)))
        with pytest.raises(Exception, match="cross the axis' step limits"):
            link.call(p.cmd_queue_move(0, 2000, upper + 1, 0, p.FLAG_LAST))
        link.recover()
        configure_board(link, CONFIG)
        with pytest.raises(Exception, match="cross the axis' step limits"):
            link.call(p.cmd_queue_move(1, 2000, 5000, 0, p.FLAG_LAST | p.FLAG_DIR))
        stream.close()
        sim.close()
        pins = sim.pins()
    assert pins.step_us[0].size == pins.step_us[1].size == 0


def test_a_host_killed_mid_run_leaves_both_axes_stopped_and_the_drivers_off(
    tmp_path, planned
) -> None:
    proc = start_replay(planned["case2_bezier"], tmp_path, stderr=subprocess.DEVNULL)
    assert proc.stdout is not None
    try:
        line = first_line_starting(proc.stdout, "simulated UNO")
        sim_pid = int(line.split("pid ")[1].rstrip(")\n"))
        wait_for_steps(tmp_path / "pins.bin", 200, proc=proc)
    finally:  # killed mid-run, or when a wait failed (its simulator then ends by itself)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
    # The simulator goes on as the board would, sees its parent gone, and ends by itself.
    deadline = time.monotonic() + DEADLINE_S
    while time.monotonic() < deadline and _alive(sim_pid):
        time.sleep(0.05)
    assert not _alive(sim_pid), f"the simulator was left orphaned (alive after {DEADLINE_S:g} s)"
    pins = read_pin_log(tmp_path / "pins.bin")
    assert pins.parent_gone_us is not None
    last_heard = pins.rx_us.max()
    # Drivers off (ENABLE high) within the watchdog time of the host's last byte ...
    off = pins.enable_us[(pins.enable_levels == 1) & (pins.enable_us > last_heard)]
    # (slack: the last frame's time on the wire after its first byte, and the main loop)
    assert off.size and off[0] - last_heard <= CONFIG.watchdog_ms * 1e3 + 5e3
    # ... both axes stopped by then, mid-run.
    plan = step_plan(planned["case2_bezier"])
    for a in (0, 1):
        assert pins.step_us[a].size < plan.axes[a].step_ticks.size
        assert pins.step_us[a].max() <= off[0]


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return False
    return state != "Z"


def test_homing_ends_at_the_home_offset_exactly_from_any_start(tmp_path) -> None:
    config = _fast_config(tmp_path)
    trips = [round(float(radians_to_steps(ax, ax.homing.offset_rad))) for ax in config.axes]
    ends = []
    for start, targets in (((300, 0), [150, 7]), ((-40, 0), [])):  # -40: on the switch
        with SimulatedUno(config=config, start_steps=start) as sim:
            stream, link = session(sim, config)
            positions = []
            status = home_axis(link, config, 0)
            positions.append(status.position_steps[0])
            if start == (300, 0):
                status = home_axis(link, config, 1)
                assert status.position_steps[1] == trips[1]
            for target in targets:
                move_to(link, config, (target, status.position_steps[1]))
                positions.append(home_axis(link, config, 0).position_steps[0])
            stream.close()
            sim.close()
            pins = sim.pins()
        assert positions == [trips[0]] * len(positions)  # the board's counter
        # The simulated arm itself (start plus the pulses on the pin log) is at the switch.
        ends.append(start[0] + pins.net_steps(0))
        if start == (300, 0):
            assert start[1] + pins.net_steps(1) == trips[1]
    assert ends == [trips[0], trips[0]]


def test_an_endstop_stops_the_axis_outside_homing(tmp_path) -> None:
    config = _fast_config(tmp_path)
    trip = round(float(radians_to_steps(config.axes[0], config.axes[0].homing.offset_rad)))
    with SimulatedUno(config=config, start_steps=(60, 0)) as sim:
        stream, link = session(sim, config)
        link.call(p.cmd_limits(0, -5000, 5000))  # limits that would let it through
        link.call(p.cmd_set_position(60, 0))
        link.call(p.cmd_queue_move(0, 2000, 200, 0, p.FLAG_LAST | p.FLAG_DIR))
        link.call(p.cmd_start(1000))
        status = wait_until(link, lambda s: s.state != "running")
        stream.close()
        sim.close()
        pins = sim.pins()
    assert status.state == "error" and status.errors & p.ERR_ENDSTOP
    assert 60 + pins.net_steps(0) == trip  # stopped at the switch, not 200 steps on


def _run_in_thread(link, plan):
    box: dict = {}
    stop = threading.Event()

    def work() -> None:
        try:
            box["report"] = run_plan(link, plan, stop=stop)
        except BaseException as e:
            box["error"] = e

    thread = threading.Thread(target=work, daemon=True)
    thread.start()
    return thread, stop, box


@pytest.mark.parametrize("how", ["pin", "stop bytes"])
def test_the_e_stop_halts_both_axes_within_one_step_period(how, planned) -> None:
    plan = step_plan(planned["case1_bezier"])
    with SimulatedUno() as sim:
        stream, link = session(sim)
        link.call(p.cmd_set_position(plan.axes[0].start_steps, plan.axes[1].start_steps))
        thread, stop, box = _run_in_thread(link, plan)
        wait_for_log(  # 300 pulses, or the run ended before them (then box says why)
            sim.pin_log,
            lambda pins: bool(box) or pins.step_us[0].size + pins.step_us[1].size >= 300,
            "300 pulses",
        )
        assert not box, box
        if how == "pin":
            sim.toggle_estop()
        else:
            stop.set()  # the runner sends the stop bytes, then a STOP frame
        join_run(thread, box)
        stream.close()
        sim.close()
        pins = sim.pins()
    if how == "pin":
        assert "emergency stop" in str(box.get("error")), box
        edge = pins.estop_us[pins.estop_levels == 1][0]
        slack_us = 20.0  # the INT0 interrupt's latency
    else:
        assert "report" in box and box["report"].final.errors & p.ERR_ESTOP, box
        taken = stop_bytes_taken_us(pins)  # when its receive interrupt acted on them
        assert taken is not None, "the board never acted on the stop bytes"
        edge = taken
        slack_us = 0.0  # that interrupt stops both timers before any other can run
    period_us = 2000.0 / 3.0  # the step ISR's period at this run's peak rate (757 steps/s: 1.3 ms)
    for a in (0, 1):
        assert pins.step_us[a].size < plan.axes[a].step_ticks.size  # stopped mid-run
        late = pins.step_us[a][pins.step_us[a] > edge]
        if how == "pin":  # a step interrupt under way when the pin rose ends its pulse
            assert late.size <= 1 and (late.size == 0 or late[0] - edge < slack_us), late - edge
        else:
            assert late.size == 0, late - edge
        assert pins.step_us[a].max() - edge < period_us
    off = pins.enable_us[(pins.enable_levels == 1) & (pins.enable_us >= edge - slack_us)]
    assert off.size and off[0] - edge < period_us  # drivers off with the axes


def test_a_first_interval_above_61500_ticks_is_timed_right() -> None:
    """START used to schedule now + delay + first interval in 16 bits: it wrapped."""
    with SimulatedUno() as sim:
        stream, link = session(sim)
        link.call(p.cmd_set_position(0, 0))
        link.call(p.cmd_queue_move(0, 100, 10, 0, p.FLAG_LAST))
        link.call(p.cmd_queue_move(1, 64000, 2, 0, p.FLAG_LAST))
        link.call(p.cmd_start(4000))
        wait_until(link, lambda s: s.state == "idle")
        stream.close()
        sim.close()
        pins = sim.pins()
    gap_us = pins.step_us[1][0] - pins.step_us[0][0]
    assert gap_us == pytest.approx((64000 - 100) * US_PER_TICK, abs=10.0)
    assert pins.step_us[1][1] - pins.step_us[1][0] == pytest.approx(64000 * US_PER_TICK, abs=10)


def test_the_enable_pin_never_switches_the_drivers_on_at_boot() -> None:
    with SimulatedUno() as sim:
        stream, link = session(sim)  # boot, a session, no ENABLE
        link.status()
        sim.reset()
        wait_for_log(sim.pin_log, lambda pins: pins.resets.size == 1, "the reset")
        link.identify(timeout_s=DEADLINE_S)  # answered: the board booted again
        stream.close()
        sim.close()
        pins = sim.pins()
    assert pins.resets.size == 1
    assert pins.enable_us.size > 0  # the pin was configured (as off) at each boot
    assert not np.any(pins.enable_levels == 0)  # never low (drivers on), not even briefly


def test_the_drivers_go_off_after_the_idle_time() -> None:
    with SimulatedUno() as sim:
        stream, link = session(sim)
        link.call(p.cmd_times(CONFIG.watchdog_ms, 300, 1))
        link.call(p.cmd_enable(True))
        # Heartbeats keep the watchdog quiet: only the idle time ends it.
        status = wait_until(link, lambda s: not s.drivers_enabled)
        stream.close()
        sim.close()
        pins = sim.pins()
    on = pins.enable_us[pins.enable_levels == 0][0]
    off = pins.enable_us[(pins.enable_levels == 1) & (pins.enable_us > on)][0]
    assert not status.drivers_enabled and status.state == "idle"
    assert off - on == pytest.approx(300e3, abs=5e3)


def test_homing_a_joint_without_a_switch_is_refused_by_name() -> None:
    import dataclasses

    elbow = dataclasses.replace(CONFIG.axes[1], homing=None)
    config = dataclasses.replace(CONFIG, axes=(CONFIG.axes[0], elbow))
    with pytest.raises(Exception, match="elbow has no endstop_pin"):
        home_axis(None, config, 1)  # type: ignore[arg-type]  # refused before any link use
