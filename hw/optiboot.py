"""The UNO's bootloader in the simulator: Debian's Optiboot, and a simulated board that has it.

An UNO ships with Optiboot in its 512-byte boot section (0x7E00-0x7FFF, the fuses' boot
reset vector). Debian's ``arduino-core-avr`` (1.8.7) ships ``optiboot_atmega328.hex`` rebuilt
with its own avr-gcc 5.4: 532 bytes, which overflow the boot section. Its last 20 bytes
(the end of ``watchdogConfig`` and ``appStart``) lie at 0x8000-0x8013, past the end of the
flash, and its version word at 0x7FFE overwrites an instruction of ``watchdogConfig``: on a
chip, the first watchdog set-up would run into the application's reset vector (the program
counter wraps at 32 KB), and avrdude refuses to burn it. :func:`optiboot_image` therefore
checks the shipped hex and, when it does not fit, builds Debian's shipped ``optiboot.c``
unchanged with the same options plus five size options, which bring it to exactly 512 bytes
(the version word, which only tools read, is left out).
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

from hw.build import ARDUINO_AVR, BUILD
from hw.config import StepperConfig
from hw.errors import HardwareError
from hw.simulator import SimavrProcess, arm_arguments

__all__ = [
    "BOOT_END",
    "BOOT_START",
    "OPTIBOOT_SHIPPED",
    "BootloaderUno",
    "HexImage",
    "optiboot_image",
    "read_hex",
]

BOOT_START, BOOT_END = 0x7E00, 0x8000  # ATmega328P, BOOTSZ = 256 words [bytes]
OPTIBOOT_DIR = ARDUINO_AVR / "bootloaders" / "optiboot"
OPTIBOOT_SHIPPED = OPTIBOOT_DIR / "optiboot_atmega328.hex"
OPTIBOOT_BUILT = BUILD / "optiboot_atmega328.hex"
# The upstream Makefile's options for the atmega328 target ...
OPTIBOOT_FLAGS = [
    "-Os",
    "-fno-inline-small-functions",
    "-fno-split-wide-types",
    "-mshort-calls",
    "-mmcu=atmega328p",
    "-DF_CPU=16000000L",
    "-DLED_START_FLASHES=3",
    "-DBAUD_RATE=115200",
    "-Wl,--section-start=.text=0x7e00",
    "-Wl,--relax",
    "-Wl,--gc-sections",
    "-nostartfiles",
    "-nostdlib",
]
# ... and what makes gcc 5.4's code fit in 512 bytes (532 without them).
OPTIBOOT_SIZE_FLAGS = [
    "-mrelax",
    "-fno-caller-saves",
    "-fno-tree-loop-optimize",
    "-fno-move-loop-invariants",
    "-fno-jump-tables",
]


@dataclass(frozen=True)
class HexImage:
    """The data of an Intel-hex file.

    Attributes:
        chunks: (address [bytes], data) of each data record, in file order.
    """

    chunks: tuple[tuple[int, bytes], ...]

    @property
    def span(self) -> tuple[int, int]:
        """(first, one past the last) address with data [bytes]."""
        return (
            min(a for a, _ in self.chunks),
            max(a + len(d) for a, d in self.chunks),
        )

    def overlaps(self) -> bool:
        """Two records write the same byte."""
        seen: set[int] = set()
        for address, data in self.chunks:
            here = set(range(address, address + len(data)))
            if seen & here:
                return True
            seen |= here
        return False


def read_hex(path: Path) -> HexImage:
    """Read an Intel-hex file (data, end and extended-address records; checksums checked).

    Raises:
        HardwareError: naming the file and line of a malformed record.
    """
    chunks: list[tuple[int, bytes]] = []
    base = 0
    for number, line in enumerate(path.read_text(encoding="ascii").splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        try:
            if not line.startswith(":"):
                raise ValueError("no ':'")
            record = bytes.fromhex(line[1:])
        except ValueError:
            raise HardwareError(f"{path} line {number}: not an Intel-hex record") from None
        if len(record) < 5 or len(record) != record[0] + 5 or sum(record) & 0xFF:
            raise HardwareError(f"{path} line {number}: bad length or checksum")
        address, kind, data = int.from_bytes(record[1:3]), record[3], record[4:-1]
        if kind == 0:
            chunks.append((base + address, data))
        elif kind == 1:
            break
        elif kind in (2, 4):
            base = int.from_bytes(data) << (4 if kind == 2 else 16)
    if not chunks:
        raise HardwareError(f"{path}: no data records")
    return HexImage(tuple(chunks))


def _fits_boot_section(image: HexImage) -> bool:
    first, end = image.span
    return first >= BOOT_START and end <= BOOT_END and not image.overlaps()


def optiboot_image(shipped: Path = OPTIBOOT_SHIPPED) -> Path:
    """The Optiboot hex the simulated UNO boots: Debian's shipped one if it fits the boot
    section, else Debian's ``optiboot.c`` built to fit (see the module docstring).

    Raises:
        HardwareError: ``arduino-core-avr`` is missing, or the build does not fit.
    """
    if not shipped.is_file():
        raise HardwareError(
            f"{shipped} is missing: install Debian's arduino-core-avr (`make test` does)"
        )
    if _fits_boot_section(read_hex(shipped)):
        return shipped
    source = shipped.parent / "optiboot.c"
    if OPTIBOOT_BUILT.is_file() and OPTIBOOT_BUILT.stat().st_mtime >= source.stat().st_mtime:
        return OPTIBOOT_BUILT
    BUILD.mkdir(parents=True, exist_ok=True)
    elf = BUILD / "optiboot_atmega328.elf"
    include = f"-I{source.parent}"
    cmds = [
        ["avr-gcc", *OPTIBOOT_FLAGS, *OPTIBOOT_SIZE_FLAGS, include, "-o", str(elf), str(source)],
        ["avr-objcopy", "-O", "ihex", "-j", ".text", str(elf), str(OPTIBOOT_BUILT)],
    ]
    for cmd in cmds:
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode:
            raise HardwareError(f"building Optiboot failed: {' '.join(cmd)}\n{done.stderr}")
    image = read_hex(OPTIBOOT_BUILT)
    if not _fits_boot_section(image):
        first, end = image.span
        OPTIBOOT_BUILT.unlink()
        raise HardwareError(
            f"Optiboot built from {source} spans 0x{first:04x}-0x{end - 1:04x}, outside the boot "
            f"section 0x{BOOT_START:04x}-0x{BOOT_END - 1:04x}"
        )
    return OPTIBOOT_BUILT


class BootloaderUno(SimavrProcess):
    """A simulated UNO as a board comes: Optiboot in its boot section, and opening its port
    resets it (the DTR reset), so that avrdude can upload to it as to a real one.

    Args:
        firmware: an ELF already in its flash, or None for a board with no sketch yet.
        bootloader: the Optiboot hex (default :func:`optiboot_image`).
        log_dir: where the pin log goes (default a temporary folder).
        start_steps: where the simulated arm stands, per axis [steps] (as
            :class:`hw.simulator.SimulatedUno`).
        config: whose endstop switches the simulated arm has (default the default
            configuration's); without them the open inputs read "tripped".
    """

    def __init__(
        self,
        *,
        firmware: Path | None = None,
        bootloader: Path | None = None,
        log_dir: Path | None = None,
        start_steps: tuple[int, int] = (0, 0),
        config: StepperConfig | None = None,
    ) -> None:
        boot = bootloader or optiboot_image()
        options = ["--bootloader", str(boot), *arm_arguments(start_steps, config)]
        super().__init__(str(firmware or "-"), options, log_dir=log_dir, prefix="planar2r-boot-")
