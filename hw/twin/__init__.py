"""The digital twin: the firmware's own STEP pulses, from the simulator's pin log, move the
MuJoCo arm, and the executed motion is compared with the plan.

The flow: :mod:`hw.twin.decode` turns the pin log into the executed joint motion;
:mod:`hw.twin.compare` replays it in MuJoCo and compares it with the plan;
:mod:`hw.twin.render` draws both; :mod:`hw.twin.simulate` runs a trajectory on the simulated
UNO and puts the three together; :mod:`hw.twin.cli` is ``python -m hw.twin``.
"""
