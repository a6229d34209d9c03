"""The Arduino sketch builds unchanged against the Arduino core, and that build works too."""

from __future__ import annotations

import subprocess
from pathlib import Path

from hw import protocol as p
from hw.build import build_sketch
from hw.runner import run_plan
from hw.session import open_port, start_session
from hw.simulator import SimulatedUno
from tests.hw.simboard import CONFIG, FAST_CONFIG, FAST_SIM, step_plan


def test_the_sketch_compiles_with_the_arduino_core_and_fits_the_uno(tmp_path: Path) -> None:
    elf = build_sketch(tmp_path)
    size = subprocess.run(
        ["avr-size", "-A", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    sections = {
        line.split()[0]: int(line.split()[1])
        for line in size.splitlines()[2:]
        if line.split() and line.split()[1].isdigit()
    }
    assert sections[".text"] + sections.get(".data", 0) < 32256  # flash less the bootloader
    assert sections.get(".data", 0) + sections.get(".bss", 0) < 2048 - 512  # RAM, stack left


def test_the_arduino_build_runs_a_trajectory_exactly(tmp_path: Path, planned) -> None:
    elf = build_sketch(tmp_path)
    plan = step_plan(planned["case2_nurbs_uniform"])
    with SimulatedUno(firmware=elf, speed=FAST_SIM) as sim:
        session = start_session(open_port(sim.port, CONFIG.baud), FAST_CONFIG)
        assert session.info.protocol_version == p.PROTOCOL_VERSION
        link = session.link
        link.call(p.cmd_set_position(plan.axes[0].start_steps, plan.axes[1].start_steps))
        report = run_plan(link, plan)
        session.stream.close()
        sim.close()
        pins = sim.pins()
    assert report.exact
    assert [pins.net_steps(a) for a in (0, 1)] == [
        ax.end_steps - ax.start_steps for ax in plan.axes
    ]


def test_a_queued_move_is_published_to_the_step_isr_after_a_compiler_barrier() -> None:
    """The slot is plain memory and `tail` volatile: without a compiler barrier between them
    the compiler may publish the index before the move is written. A source check: the
    order in avr-gcc's output is not asserted here."""
    from hw.build import SKETCH

    header = (SKETCH / "stepgen.h").read_text()
    assert '#define P2R_BARRIER() __asm__ __volatile__("" ::: "memory")' in header
    source = (SKETCH / "stepgen.c").read_text()
    body = source[source.index("int stepgen_push(") :]
    body = body[: body.index("\n}\n")]
    slot = body.index("x->queue[x->tail] = *m;")
    barrier = body.index("P2R_BARRIER();")
    publish = body.index("x->tail = next;")
    assert slot < barrier < publish
