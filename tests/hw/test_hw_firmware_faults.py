"""Faults inside the firmware, made on purpose by its test build (command 0x7F, compiled in
only there): a main loop that hangs, and a critical section that holds the interrupts off
for longer than a step interval. Both must end with the axes stopped and the drivers off."""

from __future__ import annotations

import time

import numpy as np

from hw import protocol as p
from hw.build import TEST_ELF
from hw.link import Link
from hw.session import Port
from hw.simulator import SimulatedUno
from tests.hw.simboard import session
from tests.hw.simwait import DEADLINE_S, POLL_S, wait_for_log, wait_until

TEST_HOOK = 0x7F
HANG, HOLD_INTERRUPTS = 1, 2
HW_WATCHDOG_MS = 120  # P2R_HW_WATCHDOG_MS (board.h); WDTO_120MS is nominally 125 ms
STEPS = 1500  # the shoulder's move while the fault is made


def _shoulder_stepping(sim: SimulatedUno, interval_ticks: int) -> tuple[Port, Link]:
    """A session in which the shoulder is 50 steps into a move of STEPS steps, one every
    ``interval_ticks``."""
    stream, link = session(sim)
    link.call(p.cmd_set_position(0, 0))
    link.call(p.cmd_queue_move(0, interval_ticks, STEPS, 0, p.FLAG_LAST))
    link.call(p.cmd_start(1000))
    wait_for_log(sim.pin_log, lambda pins: pins.step_us[0].size >= 50, "50 steps", link=link)
    return stream, link


def test_a_hung_main_loop_is_reset_by_the_hardware_watchdog() -> None:
    with SimulatedUno(firmware=TEST_ELF) as sim:
        stream, link = _shoulder_stepping(sim, interval_ticks=2000)
        link.send(bytes([TEST_HOOK, HANG]))
        # No answers now: only the simulator's log shows what happens.
        wait_for_log(sim.pin_log, lambda pins: np.any(pins.reset_levels == 1), "a watchdog reset")
        parser = p.FrameParser()
        boot = None
        deadline = time.monotonic() + DEADLINE_S
        while boot is None:  # the BOOT frame of the restarted firmware, with its reset cause
            assert time.monotonic() < deadline, f"no BOOT frame within {DEADLINE_S:g} s"
            frames = parser.feed(stream.read(stream.in_waiting or 1))
            boot = next((f.payload for f in frames if f.payload[0] == p.Rsp.BOOT), None)
            if not frames:
                time.sleep(POLL_S)
        stream.close()
        sim.close()
        pins = sim.pins()
    (reset_us,) = pins.resets[pins.reset_levels == 1]
    hang_us = pins.rx_us[pins.rx_us < reset_us][-1]  # the hang command's last byte
    assert 0 < reset_us - hang_us < 1.5 * HW_WATCHDOG_MS * 1e3, reset_us - hang_us
    assert boot[1] == p.PROTOCOL_VERSION and boot[2] & p.RESET_WATCHDOG
    assert not np.any(pins.step_us[0] > reset_us)  # nothing moves after it ...
    assert pins.enable_levels[-1] == 1  # ... and the drivers are off
    assert pins.step_us[0].size < STEPS


def test_a_step_due_before_its_timer_could_be_set_stops_with_an_error() -> None:
    """Interrupts held off for 300 us while the shoulder steps every 100 us: its next compare
    would be set in the past, and the timer would only match it a 32.8 ms wrap later. The
    board stops instead ("timer too close")."""
    with SimulatedUno(firmware=TEST_ELF) as sim:
        stream, link = _shoulder_stepping(sim, interval_ticks=200)
        link.call(bytes([TEST_HOOK, HOLD_INTERRUPTS]) + (300).to_bytes(2, "little"))
        status = wait_until(link, lambda s: s.state != "running")
        stream.close()
        sim.close()
        pins = sim.pins()
    assert status.state == "error" and status.errors & p.ERR_LATE, status.describe()
    assert not status.position_known
    assert status.position_steps[0] == pins.net_steps(0) < STEPS
    gaps = np.diff(pins.step_us[0])
    assert gaps.max() < 1000.0  # no stall of a timer wrap: it stopped at the late step
