"""The firmware in the simulated UNO: every STEP pulse counted and timed from the pin log."""

from __future__ import annotations

import argparse
import threading
import time

import numpy as np
import pytest

from hw.errors import BoardResetError, HardwareError
from hw.faults import BOARD, FAULT_KINDS, HOST, FaultSchedule
from hw.link import Status
from hw.pinlog import read_pin_log, timing_errors_us
from hw.plan import TICK_HZ, AxisPlan, StepPlan
from hw.replay import build_parser, run
from hw.runner import run_plan
from hw.session import open_port
from hw.simulator import SimulatedUno
from hw.stress import ramp_plan, run_stress
from tests.conftest import PLANNED
from tests.hw.simboard import (
    CONFIG,
    FAST_SIM,
    edited_config,
    session,
    start_replay,
    step_plan,
)
from tests.hw.simwait import (
    DEADLINE_S,
    join_run,
    sim_time_us,
    stop_bytes_taken_us,
    wait_for,
    wait_for_log,
    wait_for_steps,
    wait_until,
)

# Each pulse within this of its planned time: the plan's 4 us compression tolerance, plus
# the step interrupt's latency (about 8 us measured) and margin.
TIMING_TOLERANCE_US = 20.0


def _args(path, **extra) -> argparse.Namespace:
    """``python -m hw.replay PATH --set-start --quiet``, then the options in ``extra``."""
    args = build_parser().parse_args([str(path), "--set-start", "--quiet"])
    for name, value in extra.items():
        setattr(args, name, value)
    return args


def _check_pulses(plan, pins) -> None:
    for a in (0, 1):
        ax = plan.axes[a]
        assert pins.step_us[a].size == ax.step_ticks.size
        np.testing.assert_array_equal(pins.step_dirs[a], ax.step_dirs)
        assert pins.net_steps(a) == ax.end_steps - ax.start_steps
    errors = timing_errors_us(plan, pins)
    for a in (0, 1):
        if errors[a].size:
            assert np.abs(errors[a]).max() < TIMING_TOLERANCE_US, np.abs(errors[a]).max()


@pytest.mark.parametrize("name", PLANNED)
def test_every_shipped_trajectory_steps_exactly_and_on_time(
    name, planned, capsys, tmp_path
) -> None:
    path = planned[name]
    plan = step_plan(path)
    config = edited_config(tmp_path, clock_speed=FAST_SIM)
    with SimulatedUno(speed=FAST_SIM) as sim:
        assert run(_args(path, config=str(config)), port=sim.port, reset=sim.reset) == 0
        sim.close()
        pins = sim.pins()
    assert "step counts exact" in capsys.readouterr().out
    _check_pulses(plan, pins)


@pytest.mark.parametrize("rate", [0.02, 0.05, 0.10])
def test_counts_stay_exact_through_a_line_that_corrupts_drops_and_duplicates(
    rate, capsys, planned
) -> None:
    """Case 1's Bezier at full speed, the real 250 ms watchdog, and a fixed fault schedule:
    exact, with frames resent, and the faults the simulator made are the schedule's."""
    path = planned["case1_bezier"]
    plan = step_plan(path)
    schedule = FaultSchedule(seed=7, rate=rate)
    with SimulatedUno(faults=schedule) as sim:
        assert run(_args(path), port=sim.port, reset=sim.reset) == 0
        sim.close()
        pins = sim.pins()
        counts = sim.fault_counts()
    out = capsys.readouterr().out
    assert "step counts exact" in out
    resent = int(out.split("(")[-1].split(" frames resent")[0])
    assert resent > 0
    _check_pulses(plan, pins)
    # Each direction's faults are the schedule's for the bytes it carried, recomputed here
    # from the byte count alone: they do not depend on the timing or the chunking of writes.
    for direction in (HOST, BOARD):
        got = counts[direction]
        assert got == schedule.counts(direction, got.sent), (direction, got)
        assert min(got.corrupt, got.drop, got.dup) > 0, got


def test_the_fault_schedule_is_the_simulators_byte_for_byte() -> None:
    """Bytes sent to the board through the faults arrive as the schedule says: the pin
    log's received bytes are the sent ones with exactly the scheduled bytes dropped,
    duplicated or flipped."""
    schedule = FaultSchedule(seed=11, rate=0.2)
    message = bytes(range(256)) * 2  # never two stop bytes in a row
    kinds = schedule.kinds(HOST, len(message))
    arriving = (
        len(message)
        + int(np.sum(kinds == FAULT_KINDS.index("dup")))
        - int(np.sum(kinds == FAULT_KINDS.index("drop")))
    )
    with SimulatedUno(faults=schedule) as sim:
        stream = open_port(sim.port, CONFIG.baud)
        stream.write(message)
        stream.flush()
        wait_for_log(
            sim.pin_log,
            lambda pins: len(pins.rx_bytes) >= arriving,
            f"{arriving} bytes at the board",
        )
        stream.close()
        sim.close()
        pins = sim.pins()
    assert len(pins.rx_bytes) == arriving  # nothing else reached it
    expected = bytearray()
    for b, kind in zip(message, kinds, strict=True):
        if kind == FAULT_KINDS.index("drop"):
            continue
        if kind == FAULT_KINDS.index("dup"):
            expected += bytes((b, b))
        elif kind == FAULT_KINDS.index("corrupt"):
            flipped = b ^ pins.rx_bytes[len(expected)]
            assert flipped and flipped & (flipped - 1) == 0, (b, flipped)  # one bit
            expected.append(b ^ flipped)
        else:
            expected.append(b)
    assert pins.rx_bytes[: len(expected)] == bytes(expected)


def test_beyond_what_the_line_carries_a_run_ends_in_a_clear_stop(capsys, planned) -> None:
    """At 15% of the bytes faulted: exact if it gets through, else a clear error with both
    axes stopped; never a hang."""
    path = planned["case1_bezier"]
    with SimulatedUno(faults=FaultSchedule(seed=3, rate=0.15)) as sim:
        try:
            code = run(_args(path), port=sim.port, reset=sim.reset)
            error = None
        except HardwareError as e:
            code, error = 1, e
        sim.close()
        pins = sim.pins()
    plan = step_plan(path)
    if code == 0:
        _check_pulses(plan, pins)
    else:
        # The board's watchdog stopping the axes when heartbeats are lost is clear too.
        clear = (
            "underrun",
            "not acknowledged",
            "no answer",
            "no STATUS reply",
            "watchdog",
            "does not know where the arm is",  # a stop before the run made it unknown
            "refused",  # a command refused after such a stop, its reason lost on the line
        )
        assert any(text in str(error) for text in clear), error
        assert any(pins.step_us[a].size < plan.axes[a].step_ticks.size for a in (0, 1))
        if "stopped together at" in str(error):
            # The board's counters in the message are what the pin log counted: it stopped.
            counted = tuple(plan.axes[a].start_steps + pins.net_steps(a) for a in (0, 1))
            assert f"at {counted} steps" in str(error)


# A plan of short moves (5 steps at 1 kHz, alternating direction): the board's queue holds at
# most 55 of them, 275 ms, so a line that carries nothing for 1 s must run it dry. The
# watchdog is set to 2 s for this test, so that the stop can only be the underrun; and the
# host feeds 200 moves a second, which a loaded machine keeps up with.
SHORT_MOVES, SHORT_MOVE_STEPS, SHORT_MOVE_TICKS = 600, 5, 2000
STALL_AT_BYTE, STALL_MS, PATIENT_WATCHDOG_MS = 6000, 1000, 2000


def _short_move_plan() -> StepPlan:
    from hw import protocol as p

    moves = np.array(
        [(SHORT_MOVE_TICKS, SHORT_MOVE_STEPS, 0, p.FLAG_DIR * (k % 2)) for k in range(SHORT_MOVES)],
        np.int64,
    )
    moves[-1, 3] |= p.FLAG_LAST
    dirs = np.tile([1] * SHORT_MOVE_STEPS + [-1] * SHORT_MOVE_STEPS, SHORT_MOVES // 2)
    ticks = SHORT_MOVE_TICKS * np.arange(1, dirs.size + 1, dtype=np.int64)
    shoulder = AxisPlan(CONFIG.axes[0], 0, 0, ticks, dirs, moves)
    still = np.array([(SHORT_MOVE_TICKS, 1, 0, p.FLAG_DWELL | p.FLAG_LAST)], np.int64)
    elbow = AxisPlan(CONFIG.axes[1], 0, 0, np.zeros(0, np.int64), np.zeros(0, np.int64), still)
    return StepPlan((shoulder, elbow), float(ticks[-1] / TICK_HZ))


def test_a_line_that_stalls_longer_than_the_queue_lasts_ends_in_a_controlled_underrun() -> None:
    from hw import protocol as p

    plan = _short_move_plan()
    with SimulatedUno(stall=(STALL_AT_BYTE, STALL_MS)) as sim:
        stream, link = session(sim)
        link.call(p.cmd_times(PATIENT_WATCHDOG_MS, CONFIG.idle_disable_ms, 1))
        link.call(p.cmd_set_position(0, 0))
        with pytest.raises(HardwareError, match="underrun") as stopped:
            run_plan(link, plan)
        stream.close()
        sim.close()
        pins = sim.pins()
    # The board's STATUS as the run read it when it stopped (moves still on the line when it
    # did are refused after it, so a second STATUS can meet their refusals).
    text = str(stopped.value)
    assert "the board stopped: error, position unknown" in text, text  # steps may be lost
    assert "watchdog" not in text  # the line came back within the watchdog time
    assert f"at ({pins.net_steps(0)}, 0) steps" in text  # its counters: the pulses logged
    assert pins.step_us[0].size < plan.axes[0].step_ticks.size  # stopped mid-run
    (began, ended) = pins.stall_us
    last = pins.step_us[0][-1]
    assert pins.step_us[0][0] < began < last < ended  # it ran dry during the stall, mid-run
    # The drivers went off with the last pulse, not at the idle time.
    off = pins.enable_us[(pins.enable_levels == 1) & (pins.enable_us >= last)]
    assert off.size and off[0] - last < 100.0, off[:1] - last


# The run is under way once the board reports each axis this far from its start (about
# 0.8 s into case 1's and case 2's plans of 3.2 s and more).
MOVED_STEPS = 150


def _start_moving(sim: SimulatedUno, plan):
    """Run ``plan`` in a thread; returns once the board reports both axes moved."""
    from hw import protocol as p

    stream, link = session(sim)
    start = (plan.axes[0].start_steps, plan.axes[1].start_steps)
    link.call(p.cmd_set_position(*start))
    stop, moving = threading.Event(), threading.Event()
    box: dict = {}

    def live(_elapsed_s: float, status: Status) -> None:
        if status.state == "running" and all(
            abs(status.position_steps[a] - start[a]) >= MOVED_STEPS for a in (0, 1)
        ):
            moving.set()

    def work() -> None:
        try:
            box["report"] = run_plan(link, plan, live=live, stop=stop)
        except BaseException as e:
            box["error"] = e

    thread = threading.Thread(target=work, daemon=True)
    thread.start()
    wait_for(moving, "the board reporting both axes moving")
    return stream, link, stop, thread, box


def test_an_emergency_stop_halts_both_axes_at_once(planned) -> None:
    plan = step_plan(planned["case1_bezier"])
    with SimulatedUno() as sim:
        stream, link, stop, thread, box = _start_moving(sim, plan)
        stop.set()
        report = join_run(thread, box).get("report")
        assert report is not None, box
        got_stop = wait_for_log(
            sim.pin_log,
            lambda pins: stop_bytes_taken_us(pins) is not None,
            "the stop bytes",
            link=link,
        )
        edge = stop_bytes_taken_us(got_stop)
        assert edge is not None
        # Half a second of the board's own time after the stop: nothing may step in it.
        later = wait_for_log(
            sim.pin_log,
            lambda pins: sim_time_us(pins) > edge + 0.5e6,
            "0.5 s of simulated time after the stop",
            link=link,
        )
        status = link.status()
        stream.close()
        sim.close()
        pins = sim.pins()
    assert report.stopped and report.final.state == "error"
    assert report.final.errors & 0x22  # the stop bytes (e-stop) and the STOP frame
    assert not report.final.position_known  # an abrupt stop may have lost steps
    assert report.final.queue_depth == 0
    # The counters stayed where the run left them, and so did the pulses on the pin log.
    assert status.position_steps == report.final.position_steps and status.state == "error"
    assert [later.step_us[a].size for a in (0, 1)] == [pins.step_us[a].size for a in (0, 1)]
    planned_us = [ax.step_ticks / (TICK_HZ / 1e6) for ax in plan.axes]
    first = int(np.argmin([planned_us[a][0] for a in (0, 1)]))  # the run's start, as planned
    offset = pins.step_us[first][0] - planned_us[first][0]
    for a in (0, 1):
        counted = plan.axes[a].start_steps + pins.net_steps(a)
        assert report.final.position_steps[a] == counted
        n = pins.step_us[a].size
        assert 0 < n < plan.axes[a].step_ticks.size  # stopped mid-run
        # Both at once, at the stop: each axis made every pulse planned before it (their
        # times within the timing tolerance) and none once the receive interrupt took the
        # second stop byte (it stops both timers first), so neither stopped early and
        # neither ran on.
        assert planned_us[a][n] + offset > edge - TIMING_TOLERANCE_US, (a, n)
        assert pins.step_us[a][-1] < edge, (a, pins.step_us[a][-1] - edge)


def test_a_stop_with_a_move_still_in_flight_ends_as_a_stop_not_a_failure(planned) -> None:
    """The board the stop bytes stopped refuses a move that reaches it after them (on a
    loaded machine one often is still on the line): the run still ends as a stop on
    request, with the counters read back."""
    from hw import protocol as p

    plan = step_plan(planned["case1_bezier"])
    with SimulatedUno() as sim:
        stream, link, stop, thread, box = _start_moving(sim, plan)
        stop_bytes = link.send_stop_bytes

        def then_a_move() -> None:  # a move behind the stop bytes, as if sent just before
            stop_bytes()
            link.send(p.cmd_queue_move(0, 2000, 5, 0, 0))

        link.send_stop_bytes = then_a_move  # type: ignore[method-assign]
        stop.set()
        join_run(thread, box)
        stream.close()
        sim.close()
        pins = sim.pins()
    report = box.get("report")
    assert report is not None, box
    assert report.stopped and report.final.state == "error"
    assert report.final.errors & p.ERR_STOPPED  # the STOP frame got through too
    for a in (0, 1):
        assert report.final.position_steps[a] == plan.axes[a].start_steps + pins.net_steps(a)


def test_a_firmware_reset_mid_run_ends_the_run_with_a_clear_error(planned) -> None:
    plan = step_plan(planned["case2_nurbs"])
    with SimulatedUno() as sim:
        stream, _, _, thread, box = _start_moving(sim, plan)
        sim.reset()
        join_run(thread, box)
        stream.close()
        sim.close()
        pins = sim.pins()
    assert isinstance(box.get("error"), BoardResetError), box
    assert "reset during the run" in str(box["error"])
    assert pins.resets.size == 1
    for a in (0, 1):  # stepping until the reset, nothing after it
        assert pins.step_us[a][pins.step_us[a] < pins.resets[0]].size >= MOVED_STEPS
        assert pins.step_us[a][pins.step_us[a] > pins.resets[0]].size == 0


def test_both_axes_at_10_khz_keep_every_pulse_within_20_us() -> None:
    result = run_stress(ramp_plan(10_000.0, ramp_s=0.1, hold_s=0.3))
    assert result.report.exact and not result.report.final.underrun
    _check_pulses(result.plan, result.pins)


def test_an_underrun_is_a_controlled_stop_of_both_axes_with_a_readable_error() -> None:
    from hw import protocol as p

    with SimulatedUno() as sim:
        stream, link = session(sim)
        link.call(p.cmd_set_position(0, 0))
        # 50 steps per axis at 1 kHz, and no LAST flag: the queue runs dry mid-motion.
        for axis in (0, 1):
            link.send(p.cmd_queue_move(axis, 2000, 50, 0, 0))
        link.send(p.cmd_start(1000))
        link.flush(5.0)
        status = wait_until(link, lambda s: s.state != "running")  # 50 ms of its time
        with pytest.raises(Exception, match="refused"):
            link.call(p.cmd_queue_move(0, 2000, 5, 0, 0))  # refused in the error state
        stream.close()
        sim.close()
        pins = sim.pins()
    assert status.state == "error" and status.underrun
    assert status.position_steps == (50, 50)
    assert pins.step_us[0].size == pins.step_us[1].size == 50
    # Both stopped together: their last pulses are the same instant, nothing after.
    assert abs(pins.step_us[0][-1] - pins.step_us[1][-1]) < 20


def test_ctrl_c_sends_a_stop_and_reads_the_counters_back(planned, tmp_path) -> None:
    import signal
    import subprocess

    plan = step_plan(planned["case2_bezier"])
    proc = start_replay(planned["case2_bezier"], tmp_path, stderr=subprocess.PIPE)
    try:
        # Into the motion: the simulated board has stepped (its pin log says so).
        wait_for_steps(tmp_path / "pins.bin", 2 * MOVED_STEPS, proc=proc)
        proc.send_signal(signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=DEADLINE_S)
        except subprocess.TimeoutExpired:
            raise AssertionError(
                f"hw.replay did not end within {DEADLINE_S:g} s of the Ctrl-C"
            ) from None
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert "stopped on request" in out and "board counted" in out
    pins = read_pin_log(tmp_path / "pins.bin")
    assert any(pins.step_us[a].size < plan.axes[a].step_ticks.size for a in (0, 1))


def test_a_duplicate_frame_runs_once_and_an_early_one_waits_for_the_gap() -> None:
    from hw import protocol as p

    def replies(stream, parser, received_seq, want):
        """The next ``want`` ACKs of the frame ``received_seq``. A late ACK of an earlier
        frame (the host's link resends on a loaded machine, and the board acknowledges the
        resend too) is not an answer to these frames and is left out."""
        got: list[bytes] = []
        deadline = time.monotonic() + DEADLINE_S
        while len(got) < want:  # each frame sent is answered: wait for those answers
            assert time.monotonic() < deadline, (
                f"{len(got)} of {want} ACKs of frame {received_seq} within {DEADLINE_S:g} s"
            )
            frames = parser.feed(stream.read(stream.in_waiting or 1))
            got += [
                f.payload
                for f in frames
                if f.payload[0] == p.Rsp.ACK and f.payload[3] == received_seq
            ]
        return got

    with SimulatedUno() as sim:
        stream, link = session(sim)
        link.call(p.cmd_set_position(0, 0))
        queue = link.free[0]  # the queue's free slots, as the board acknowledged them
        seq = link.next_seq
        parser = p.FrameParser()
        move = p.encode_frame(seq, p.cmd_queue_move(0, 2000, 10, 0, 0x04))
        stream.write(move + move)  # the same frame twice: a resend the board already has
        acks = replies(stream, parser, seq, 2)
        # Both acknowledged, expecting the next; one move queued (one slot less free).
        assert [(r[2], r[6]) for r in acks] == [((seq + 1) & 0xFF, queue - 1)] * 2
        start = p.encode_frame((seq + 2) & 0xFF, p.cmd_start(1000))
        stream.write(start)  # one ahead of the expected: held, not run
        (ack,) = replies(stream, parser, (seq + 2) & 0xFF, 1)
        assert ack[2] == (seq + 1) & 0xFF and ack[4] & 1  # still expects seq+1; holds seq+2
        stream.write(p.encode_frame((seq + 1) & 0xFF, p.cmd_queue_move(1, 2000, 4, 0, 0x05)))
        (ack,) = replies(stream, parser, (seq + 1) & 0xFF, 1)
        assert ack[2] == (seq + 3) & 0xFF  # the gap filled: both run, in order
        link.next_seq = (seq + 3) & 0xFF  # the link goes on after the frames sent by hand
        status = wait_until(link, lambda s: s.state != "running")
        stream.close()
        sim.close()
        pins = sim.pins()
    assert status.state == "idle" and status.position_steps == (10, -4)
    assert pins.step_us[0].size == 10  # the duplicated move ran once
    assert pins.net_steps(1) == -4
