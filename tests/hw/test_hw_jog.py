"""``python -m hw.jog``: one joint by an angle, counted on the pin log; limits refuse first."""

from __future__ import annotations

import pytest

from hw import jog
from hw.config import load_config, radians_to_steps
from hw.simulator import SimulatedUno

CONFIG = load_config()


def test_a_jog_moves_one_joint_by_the_angle_exactly(capsys) -> None:
    with SimulatedUno() as sim:
        args = jog.build_parser().parse_args(["elbow", "-0.25", "--at", "0.5", "-1.0"])
        assert jog.run(args, port=sim.port, reset=sim.reset) == 0
        sim.close()
        pins = sim.pins()
    elbow = CONFIG.axes[1]
    start = round(float(radians_to_steps(elbow, -1.0)))  # where --at put the counter
    expected = round(float(radians_to_steps(elbow, start / elbow.steps_per_rad - 0.25))) - start
    assert pins.net_steps(1) == expected and pins.step_us[0].size == 0
    assert "elbow moved by -0.2500 rad" in capsys.readouterr().out


def test_a_jog_past_a_limit_is_refused_before_anything_moves() -> None:
    with SimulatedUno() as sim:
        args = jog.build_parser().parse_args(["shoulder", "3.0", "--at", "0.5", "-1.0"])
        with pytest.raises(Exception, match="outside its limits"):
            jog.run(args, port=sim.port, reset=sim.reset)
        sim.close()
        pins = sim.pins()
    assert pins.step_us[0].size == pins.step_us[1].size == 0
