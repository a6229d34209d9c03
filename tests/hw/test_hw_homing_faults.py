"""Homing when something goes wrong, in the simulated UNO: a switch that never releases (a
broken normally-closed wire), a noisy sample on the slow approach, an e-stop mid-homing.
The simulator makes each fault at a fixed position of the simulated arm, so each test is
the same run every time."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hw import protocol as p
from hw.config import StepperConfig, homing_intervals, load_config
from hw.errors import HardwareError
from hw.homing import home_axis
from hw.simulator import SimulatedUno, switch_steps
from tests.hw.simboard import edited_config, session
from tests.hw.simwait import wait_until

US_PER_TICK = 0.5


@pytest.fixture
def config(tmp_path: Path) -> StepperConfig:
    return load_config(edited_config(tmp_path, fast_homing=True))


def _shoulder_switch(config: StepperConfig) -> tuple[int, int]:
    """The shoulder switch's trip position [steps] and the side it trips on (-1: at and
    below it)."""
    (axis, _pin, trip, side), *_ = switch_steps(config)
    assert axis == 0
    return trip, side


def test_a_switch_that_never_releases_fails_after_one_back_off_not_nine(config) -> None:
    """The arm far inside the switch's side reads as a broken normally-closed wire does:
    triggered everywhere. One back-off, then homing fails; STATUS shows the switch's level."""
    trip, side = _shoulder_switch(config)
    backoff = homing_intervals(config.axes[0])[2]
    with SimulatedUno(config=config, start_steps=(trip + side * 1000, 0)) as sim:
        stream, link = session(sim, config)
        status = link.status()
        with pytest.raises(HardwareError, match="homing the shoulder failed"):
            home_axis(link, config, 0)
        after = link.status()
        stream.close()
        sim.close()
        pins = sim.pins()
    assert status.endstop_triggered(0) is True and status.endstop_triggered(1) is False
    assert after.state == "error" and after.errors & p.ERR_HOMING
    assert pins.step_us[0].size == backoff  # one back-off of blind motion, no more
    assert not after.position_known


def test_one_noisy_sample_on_the_slow_approach_does_not_set_the_home(config) -> None:
    trip, side = _shoulder_switch(config)
    _fast, slow, backoff = homing_intervals(config.axes[0])
    start = trip - side * 300
    # The slow approach goes from a back-off away from the switch towards it. Ten steps into
    # it the switch reads triggered for one and a half step periods: one sample sees it.
    # That position is reached first on the fast approach, again on the back-off, and a
    # third time on the slow approach.
    noisy = trip - side * (backoff - 10)
    glitch_us = round(1.5 * slow * US_PER_TICK)
    with SimulatedUno(
        config=config, start_steps=(start, 0), glitch=(0, noisy, 3, glitch_us)
    ) as sim:
        stream, link = session(sim, config)
        status = home_axis(link, config, 0)
        stream.close()
        sim.close()
        pins = sim.pins()
    assert status.position_steps[0] == trip  # the board's counter ...
    assert start + pins.net_steps(0) == trip  # ... and the simulated arm: at the real switch


def test_an_e_stop_during_homing_keeps_the_drivers_off(config) -> None:
    """The e-stop pressed during the back-off: homing used to go on to its next segment and
    switch the drivers back on before the stop was handled."""
    trip, side = _shoulder_switch(config)
    start = trip - side * 300
    at = trip - side * 3  # passed on the fast approach, then again three steps into the back-off
    with SimulatedUno(config=config, start_steps=(start, 0), estop_at=(0, at, 2)) as sim:
        stream, link = session(sim, config)
        with pytest.raises(HardwareError, match="homing the shoulder failed"):
            home_axis(link, config, 0)
        status = wait_until(link, lambda s: s.state != "homing")
        stream.close()
        sim.close()
        pins = sim.pins()
    (pressed,) = pins.estop_us[pins.estop_levels == 1]
    assert status.errors & p.ERR_ESTOP and not status.position_known
    assert not np.any(pins.enable_us[pins.enable_levels == 0] > pressed)  # never on again
    assert pins.enable_levels[-1] == 1
    assert not np.any(pins.step_us[0] > pressed + 20.0)  # no step after it (ISR latency)
    assert start + pins.net_steps(0) == at
