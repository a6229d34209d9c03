"""Flashing through the UNO's own bootloader, in the simulator: avrdude, Optiboot, our firmware."""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.core.trajectory import load_trajectory
from hw.build import HEX, firmware_build_id
from hw.config import load_config
from hw.errors import NoAnswerError
from hw.flash import FlashError, main, upload, verify_port
from hw.optiboot import BOOT_END, BOOT_START, OPTIBOOT_SHIPPED, BootloaderUno, read_hex
from hw.plan import plan_steps
from hw.replay import build_parser, run
from tests.conftest import ROOT

CONFIG = load_config()


def _missing() -> str | None:
    if shutil.which("avrdude") is None:
        return "avrdude is not installed (Debian package avrdude; `make test` installs it)"
    if not OPTIBOOT_SHIPPED.is_file():
        return f"{OPTIBOOT_SHIPPED} is missing (Debian package arduino-core-avr)"
    return None


needs_flash_tools = pytest.mark.skipif(_missing() is not None, reason=str(_missing()))


def _hex_bytes(path: Path) -> dict[int, int]:
    """The Intel-hex file's bytes as avr-objcopy reads them: the independent oracle."""
    out = Path(str(path) + ".bin")
    subprocess.run(
        ["avr-objcopy", "-I", "ihex", "-O", "binary", str(path), str(out)],
        check=True,
        capture_output=True,
    )
    data = out.read_bytes()
    out.unlink()
    first = min(a for a, _ in read_hex(path).chunks)
    return {first + k: b for k, b in enumerate(data)}


@needs_flash_tools
def test_the_booted_optiboot_fills_only_the_boot_section_and_reads_as_objcopy_reads_it() -> None:
    from hw.optiboot import optiboot_image

    image_path = optiboot_image()
    image = read_hex(image_path)
    first, end = image.span
    assert first >= BOOT_START
    assert end <= BOOT_END
    assert not image.overlaps()
    ours = {a + k: b for a, data in image.chunks for k, b in enumerate(data)}
    objcopy = _hex_bytes(image_path)
    assert {a: b for a, b in objcopy.items() if a in ours} == ours
    # Debian's own hex runs past the end of the flash: why the image above may be rebuilt.
    shipped = read_hex(OPTIBOOT_SHIPPED)
    if image_path != OPTIBOOT_SHIPPED:
        assert shipped.span[1] > BOOT_END or shipped.overlaps()


def _trajectory(tmp_path: Path) -> Path:
    subprocess.run(
        [
            *(sys.executable, "-m", "harness", "plan", str(ROOT / "scenarios" / "case1.toml")),
            *("--planner", "bezier", "--out", str(tmp_path)),
        ],
        check=True,
        capture_output=True,
        cwd=ROOT,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    return tmp_path / "case1_bezier.npz"


def _args(path: Path) -> argparse.Namespace:
    """hw.replay's own defaults, as `python -m hw.replay PATH --set-start --quiet` parses."""
    return build_parser().parse_args([str(path), "--set-start", "--quiet"])


@needs_flash_tools
def test_a_bare_board_is_flashed_through_optiboot_and_then_runs_a_trajectory_exactly(
    tmp_path, capsys
) -> None:
    traj_path = _trajectory(tmp_path)
    traj = load_trajectory(traj_path)
    plan = plan_steps(CONFIG, traj.time_s, traj.q_rad)
    image_bytes = sum(len(d) for _, d in read_hex(HEX).chunks)
    with BootloaderUno() as sim:
        report = upload(sim.port, HEX)
        # The signature came from Optiboot's STK_READ_SIGN, without -F.
        assert report.signature == "0x1e950f"
        assert report.bytes_written == image_bytes
        identity = verify_port(sim.port, CONFIG.baud, firmware_build_id())
        assert identity.build_id == firmware_build_id() != 0
        # Opening the port resets the board (DTR) into Optiboot, then into our firmware.
        assert run(_args(traj_path), port=sim.port) == 0
        sim.close()
        pins = sim.pins()
    assert "step counts exact" in capsys.readouterr().out
    for a in (0, 1):
        ax = plan.axes[a]
        np.testing.assert_array_equal(pins.step_dirs[a], ax.step_dirs)
        assert pins.net_steps(a) == ax.end_steps - ax.start_steps
    # Three DTR resets: avrdude's open, the check's open, the run's open.
    assert pins.resets.size == 3


def _sketch(tmp_path: Path, body: str) -> Path:
    """A sketch that is not ours, built with avr-gcc."""
    src = tmp_path / "other.c"
    src.write_text(
        "#include <avr/io.h>\n"
        "int main(void) {\n"
        "    UCSR0A = 1 << U2X0; UBRR0 = 7; UCSR0B = 1 << TXEN0;\n"
        f"    {body}\n"
        "}\n"
    )
    elf = tmp_path / "other.elf"
    subprocess.run(
        ["avr-gcc", "-mmcu=atmega328p", "-Os", "-o", str(elf), str(src)],
        check=True,
        capture_output=True,
    )
    return elf


PRINTS_HELLO = (
    'for (;;) for (const char *s = "hello from another sketch\\n"; *s; s++) {'
    " while (!(UCSR0A & (1 << UDRE0))) {} UDR0 = *s; }"
)


@needs_flash_tools
def test_a_board_with_another_sketch_is_refused_saying_what_it_sent(tmp_path) -> None:
    sketch = _sketch(tmp_path, PRINTS_HELLO)
    with BootloaderUno(firmware=sketch) as sim, pytest.raises(NoAnswerError) as e:
        verify_port(sim.port, CONFIG.baud, firmware_build_id())
    assert "no planar2r firmware answered" in str(e.value)
    assert "hello from another sketch" in str(e.value)


@needs_flash_tools
def test_a_stale_build_is_refused_with_both_build_ids() -> None:
    from hw.build import ELF

    with BootloaderUno(firmware=ELF) as sim, pytest.raises(FlashError) as e:
        verify_port(sim.port, CONFIG.baud, firmware_build_id() ^ 1)
    message = str(e.value)
    assert f"build 0x{firmware_build_id():08x}" in message
    assert f"build 0x{firmware_build_id() ^ 1:08x}" in message


@needs_flash_tools
def test_a_board_whose_sketch_is_silent_is_refused_saying_nothing_came(tmp_path) -> None:
    # (A board with no sketch at all cannot stand in: simavr stops at erased flash, 0xFFFF,
    # which a chip runs through.)
    sketch = _sketch(tmp_path, "for (;;) {}")
    with BootloaderUno(firmware=sketch) as sim, pytest.raises(NoAnswerError) as e:
        verify_port(sim.port, CONFIG.baud, firmware_build_id())
    assert "nothing at all came back" in str(e.value)


def test_a_missing_avrdude_is_a_clear_error_and_nothing_is_opened(capsys) -> None:
    assert main(["--port", "/dev/null", "--avrdude", "no-such-avrdude-here"]) == 1
    err = capsys.readouterr().err
    assert "no-such-avrdude-here not found" in err
    assert "Traceback" not in err


@needs_flash_tools
def test_a_close_and_reopen_while_the_simulator_is_not_running_is_still_a_reset() -> None:
    """avrdude exits and the host opens the port again within milliseconds; on a loaded
    machine the simulator may not run in between. Stopped (SIGSTOP) across the close and the
    reopen, it must still see the second open as a DTR reset: the board boots again."""
    import signal
    import time

    import serial

    from hw import protocol as p
    from hw.build import ELF

    def booted(stream: serial.Serial) -> bool:  # our firmware's BOOT frame after a reset
        parser = p.FrameParser()
        deadline = time.monotonic() + 60.0  # Optiboot first waits 1 s of simulated time
        while time.monotonic() < deadline:
            for frame in parser.feed(stream.read(stream.in_waiting or 1)):
                if frame.payload[:1] == bytes([p.Rsp.BOOT]):
                    return True
        return False

    with BootloaderUno(firmware=ELF) as sim:
        first = serial.Serial(sim.port, CONFIG.baud, timeout=0.01)
        try:
            assert booted(first), "no BOOT frame from the board within 60 s"
            sim.process.send_signal(signal.SIGSTOP)
        finally:
            first.close()
        try:
            second = serial.Serial(sim.port, CONFIG.baud, timeout=0.01)
        finally:
            sim.process.send_signal(signal.SIGCONT)
        try:
            assert booted(second), "no BOOT frame from the board within 60 s"
        finally:
            second.close()
        sim.close()
        pins = sim.pins()
    assert pins.resets.size == 2
