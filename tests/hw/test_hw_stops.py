"""Every way the firmware stops the arm, checked in the simulated UNO: what it refuses while
moves are queued, what it knows of the position after a stop, and what it takes to move
again."""

from __future__ import annotations

import pytest

from hw import protocol as p
from hw.errors import ProtocolError
from hw.simulator import SimulatedUno
from tests.hw.simboard import CONFIG, session
from tests.hw.simwait import wait_for_log, wait_until

SLOW = 2000  # ticks per step: 1 kHz


def _refusal(link, payload: bytes) -> str:
    """The board's refusal of ``payload``, in words; fails if it was accepted."""
    with pytest.raises(ProtocolError) as refused:
        link.call(payload)
    link.flush(5.0)  # its acknowledgement; the session goes on
    return str(refused.value)


def test_the_position_and_the_limits_cannot_change_under_queued_moves() -> None:
    """The exploit: 1500 steps queued against a 1600-step limit, then SET_POSITION(1500)
    and START used to end at 3000 steps. Now the position, the limits and the switches stay
    as they were while anything is queued, and the run ends inside the limit."""
    with SimulatedUno() as sim:
        stream, link = session(sim)
        link.call(p.cmd_limits(0, -1600, 1600))
        link.call(p.cmd_set_position(0, 0))
        link.call(p.cmd_queue_move(0, 100, 1500, 0, p.FLAG_LAST))
        busy = p.REFUSAL_REASONS[9]
        assert busy in _refusal(link, p.cmd_set_position(1500, 0))
        assert busy in _refusal(link, p.cmd_limits(0, -5000, 5000))
        assert busy in _refusal(link, p.cmd_endstop(0, 0, 0, 0))
        link.call(p.cmd_enable(True))
        link.call(p.cmd_start(1000))
        status = wait_until(link, lambda s: s.state != "running")
        stream.close()
        sim.close()
        pins = sim.pins()
    assert status.state == "idle" and status.position_steps == (1500, 0)
    assert pins.net_steps(0) == 1500


def _underrun(link, sim) -> None:
    link.call(p.cmd_queue_move(0, SLOW, 50, 0, 0))  # no LAST flag: the queue runs dry
    link.call(p.cmd_start(1000))


def _endstop(link, sim) -> None:
    # The simulated shoulder switch trips at its home offset; a run into it, past the limits
    # (set wide here), is stopped by the switch.
    link.call(p.cmd_limits(0, -5000, 5000))
    link.call(p.cmd_queue_move(0, SLOW, 1000, 0, p.FLAG_LAST | p.FLAG_DIR))
    link.call(p.cmd_start(1000))


def _estop(link, sim) -> None:
    link.call(p.cmd_queue_move(0, SLOW, 1000, 0, p.FLAG_LAST))
    link.call(p.cmd_start(1000))
    wait_for_log(sim.pin_log, lambda pins: pins.step_us[0].size >= 20, "20 steps", link=link)
    sim.toggle_estop()  # pressed ...
    wait_until(link, lambda s: s.state == "error")
    sim.toggle_estop()  # ... and released
    wait_until(link, lambda s: not s.flags & p.STATUS_ESTOP_IN)


def _watchdog(link, sim) -> None:
    link.call(p.cmd_queue_move(0, SLOW, 1000, 0, p.FLAG_LAST))
    link.call(p.cmd_start(1000))
    # The host goes silent (the link is not polled, so no heartbeat goes out) until the
    # drivers are off: the board's watchdog, in its own time.
    wait_for_log(
        sim.pin_log,
        lambda pins: 0 in pins.enable_levels and pins.enable_levels[-1] == 1,
        "the drivers on, then off",
    )


def _stop(link, sim) -> None:
    link.call(p.cmd_queue_move(0, SLOW, 1000, 0, p.FLAG_LAST))
    link.call(p.cmd_start(1000))
    wait_for_log(sim.pin_log, lambda pins: pins.step_us[0].size >= 20, "20 steps", link=link)
    link.call(p.cmd_stop())


def _drivers_off(link, sim) -> None:
    link.call(p.cmd_enable(True))
    link.call(p.cmd_enable(False))


def _idle_time(link, sim) -> None:
    link.call(p.cmd_times(CONFIG.watchdog_ms, 100, 1))
    link.call(p.cmd_enable(True))
    wait_until(link, lambda s: not s.drivers_enabled)


STOPS = {
    "underrun": (_underrun, p.ERR_UNDERRUN),
    "endstop": (_endstop, p.ERR_ENDSTOP),
    "e-stop": (_estop, p.ERR_ESTOP),
    "watchdog": (_watchdog, p.ERR_WATCHDOG),
    "STOP": (_stop, p.ERR_STOPPED),
    "drivers off": (_drivers_off, 0),
    "idle time": (_idle_time, 0),
}


@pytest.mark.parametrize("kind", list(STOPS))
def test_after_a_stop_that_can_lose_steps_the_position_is_unknown_even_after_clear(
    kind: str,
) -> None:
    make_stop, error = STOPS[kind]
    with SimulatedUno(start_steps=(300, 0)) as sim:
        stream, link = session(sim)
        link.call(p.cmd_set_position(300, 0))
        assert link.status().position_known
        make_stop(link, sim)
        after = wait_until(link, lambda s: s.state != "running")
        link.call(p.cmd_clear(estop=True))  # the most a host can clear
        cleared = link.status()
        why = _refusal(link, p.cmd_queue_move(0, SLOW, 5, 0, p.FLAG_LAST))
        stream.close()
        sim.close()
        pins = sim.pins()
    assert after.errors & error == error, after.describe()
    assert not after.drivers_enabled  # the stop switched them off
    assert not after.position_known and not cleared.position_known, cleared.describe()
    assert "position is unknown" in why
    assert after.position_steps[0] == 300 + pins.net_steps(0)


def test_a_latched_e_stop_needs_the_deliberate_reset() -> None:
    with SimulatedUno() as sim:
        stream, link = session(sim)
        sim.toggle_estop()
        wait_until(link, lambda s: s.state == "error" and s.errors & p.ERR_ESTOP)
        pressed = _refusal(link, p.cmd_clear(estop=True))  # the button is still down
        sim.toggle_estop()
        wait_until(link, lambda s: not s.flags & p.STATUS_ESTOP_IN)
        latched = _refusal(link, p.cmd_clear())  # what every host tool sends on its own
        enable = _refusal(link, p.cmd_enable(True))
        link.call(p.cmd_clear(estop=True))
        status = link.status()
        link.call(p.cmd_enable(True))
        stream.close()
        sim.close()
    assert p.REFUSAL_REASONS[4] in pressed
    assert "hw.jog --clear-estop" in latched and "hw.jog --clear-estop" in enable
    assert status.state == "idle" and status.errors == 0


def test_a_move_refused_mid_run_stops_the_run_instead_of_leaving_a_hole() -> None:
    with SimulatedUno() as sim:
        stream, link = session(sim)
        link.call(p.cmd_set_position(0, 0))
        link.call(p.cmd_queue_move(0, SLOW, 200, 0, 0))
        link.call(p.cmd_queue_move(0, SLOW, 200, 0, p.FLAG_LAST))
        link.call(p.cmd_start(1000))
        wait_for_log(sim.pin_log, lambda pins: pins.step_us[0].size >= 20, "20 steps", link=link)
        # Its intervals would fall below the minimum (1000 - 99 * 20 ticks): refused whole,
        # not only by its first interval.
        why = _refusal(link, p.cmd_queue_move(0, 1000, 100, -20, 0))
        status = wait_until(link, lambda s: s.state != "running")
        stream.close()
        sim.close()
        pins = sim.pins()
    assert p.REFUSAL_REASONS[3] in why
    assert status.state == "error" and status.errors & p.ERR_REFUSED
    assert status.queue_depth == 0 and not status.position_known
    assert 20 <= pins.step_us[0].size < 400  # stopped mid-run, the queued rest flushed


@pytest.mark.parametrize("started", [True, False], ids=["running", "queued"])
def test_a_new_session_stops_and_flushes_what_the_last_host_left(started: bool) -> None:
    with SimulatedUno() as sim:
        stream, link = session(sim)
        link.call(p.cmd_set_position(0, 0))
        link.call(p.cmd_queue_move(0, SLOW, 1000, 0, p.FLAG_LAST))
        if started:
            link.call(p.cmd_start(1000))
            wait_for_log(sim.pin_log, lambda pins: pins.step_us[0].size >= 20, "20", link=link)
        stream.close()  # that host is gone; another one opens a session
        stream, link = session(sim)
        status = link.status()
        stream.close()
        sim.close()
        pins = sim.pins()
    assert status.queue_depth == 0 and status.state != "running"
    if started:
        assert status.state == "error" and status.errors & p.ERR_STOPPED
        assert not status.position_known
        assert 20 <= pins.step_us[0].size < 1000
    else:
        assert status.state == "idle" and pins.step_us[0].size == 0
