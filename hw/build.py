"""Build the firmware (avr-gcc, ATmega328P at 16 MHz), the simulator (gcc + simavr) and the
native protocol library (for the host's fuzz tests) into ``build/``. ``python -m hw.build``.

The firmware's sources are ``hw/firmware/``, the simulator's ``uno_sim/`` (both folders of
C, outside the Python package's modules); what is built goes to the checkout's ``build/``
(ignored by git).
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

__all__ = [
    "ARDUINO_AVR",
    "BUILD",
    "ELF",
    "HEX",
    "NATIVE_LIB",
    "SIMULATOR",
    "TEST_ELF",
    "build_all",
    "build_sketch",
    "firmware_build_id",
]

HW = Path(__file__).resolve().parent
ROOT = HW.parent
FIRMWARE = HW / "firmware"
SKETCH = FIRMWARE / "planar2r"
SIMULATOR_SOURCES = ROOT / "uno_sim"
BUILD = ROOT / "build"
ELF = BUILD / "planar2r.elf"
# The same firmware with the test hooks (command 0x7F: hang the main loop, hold interrupts
# off): for the tests of the watchdog and of late timers only, never flashed.
TEST_ELF = BUILD / "planar2r_test.elf"
HEX = BUILD / "planar2r.hex"
SIMULATOR = BUILD / "uno_sim"
NATIVE_LIB = BUILD / "libp2r_native.so"
AVR_FLAGS = [
    "-mmcu=atmega328p",
    "-DF_CPU=16000000UL",
    "-Os",
    "-std=gnu11",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-ffunction-sections",
    "-fdata-sections",
    "-Wl,--gc-sections",
]


ARDUINO_AVR = Path("/usr/share/arduino/hardware/arduino/avr")  # Debian's arduino-core-avr
ARDUINO_DEFINES = [
    "-DF_CPU=16000000L",
    "-DARDUINO=10807",
    "-DARDUINO_AVR_UNO",
    "-DARDUINO_ARCH_AVR",
    "-DDECIMAL_DIG=__DECIMAL_DIG__",
]


def _stale(target: Path, sources: list[Path]) -> bool:
    return not target.exists() or any(s.stat().st_mtime > target.stat().st_mtime for s in sources)


def _run(cmd: list[str]) -> str:
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    except FileNotFoundError:
        sys.exit(
            f"error: {cmd[0]} not found; run `make test` (it installs gcc-avr, avr-libc, "
            "simavr and libsimavr-dev) or install them yourself"
        )
    if done.returncode:
        sys.exit(f"error: {' '.join(cmd)} failed:\n{done.stderr}")
    return done.stdout


def firmware_sources() -> list[Path]:
    """The files the firmware is built from, in a fixed order."""
    return [*sorted(SKETCH.glob("*.[ch]")), SKETCH / "planar2r.ino", FIRMWARE / "avr_main.c"]


def firmware_build_id() -> int:
    """The build id of the sources here: the first 4 bytes of a SHA-256 over every firmware
    source's name and contents, as a little-endian u32. IDENTIFY reports the built one."""
    digest = hashlib.sha256()
    for path in firmware_sources():
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return int.from_bytes(digest.digest()[:4], "little")


def build_all(*, quiet: bool = False) -> dict[str, Path]:
    """Build what is stale; print the firmware's flash and RAM use when it is rebuilt."""
    BUILD.mkdir(parents=True, exist_ok=True)
    sources = firmware_sources()
    for elf, extra in ((ELF, []), (TEST_ELF, ["-DP2R_TEST_HOOKS"])):
        if _stale(elf, sources):
            _run(
                [
                    "avr-gcc",
                    *AVR_FLAGS,
                    *extra,
                    f"-DP2R_BUILD_ID=0x{firmware_build_id():08x}UL",
                    f"-I{SKETCH}",
                    "-o",
                    str(elf),
                    str(FIRMWARE / "avr_main.c"),
                    *map(str, sorted(SKETCH.glob("*.c"))),
                ]
            )
            if not quiet and elf == ELF:
                print_size(ELF)
    if _stale(HEX, [ELF]):  # what avrdude uploads
        _run(["avr-objcopy", "-O", "ihex", "-R", ".eeprom", str(ELF), str(HEX)])
    sim_src = SIMULATOR_SOURCES / "uno_sim.c"
    sim_extra = [SIMULATOR_SOURCES / "optiboot.c"]  # the UNO's boot section (--bootloader)
    if _stale(SIMULATOR, [sim_src, *sim_extra, SIMULATOR_SOURCES / "optiboot.h"]):
        flags = _run(["pkg-config", "--cflags", "--libs", "simavr"]).split()
        _run(
            [
                "gcc",
                "-O2",
                "-Wall",
                "-Wextra",
                "-o",
                str(SIMULATOR),
                str(sim_src),
                *map(str, sim_extra),
                *flags,
                "-lelf",
                "-lutil",
            ]
        )
    native = [SKETCH / "protocol.c", SKETCH / "stepgen.c", FIRMWARE / "native.c"]
    if _stale(NATIVE_LIB, [*native, *SKETCH.glob("*.h")]):
        _run(
            [
                "gcc",
                "-O1",
                "-g",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-shared",
                "-fPIC",
                f"-I{SKETCH}",
                "-o",
                str(NATIVE_LIB),
                *map(str, native),
            ]
        )
    return {"firmware": ELF, "hex": HEX, "simulator": SIMULATOR, "native": NATIVE_LIB}


def build_sketch(out_dir: Path, core: Path = ARDUINO_AVR) -> Path:
    """Build hw/firmware/planar2r as the Arduino IDE does for an UNO: the .ino becomes C++
    after ``#include <Arduino.h>``, beside the sketch's .c files and the Arduino core.

    Returns the linked ELF. Proves the sketch compiles unchanged against the real core.
    """
    cores, variant = core / "cores" / "arduino", core / "variants" / "standard"
    out_dir.mkdir(parents=True, exist_ok=True)
    ino = out_dir / "planar2r.ino.cpp"
    ino.write_text(
        '#include <Arduino.h>\n#line 1 "planar2r.ino"\n' + (SKETCH / "planar2r.ino").read_text(),
        encoding="utf-8",
    )
    common = [
        "-mmcu=atmega328p",
        "-Os",
        "-ffunction-sections",
        "-fdata-sections",
        *ARDUINO_DEFINES,
        f"-I{cores}",
        f"-I{variant}",
        f"-I{SKETCH}",
    ]
    sketch_units = [ino, *sorted(SKETCH.glob("*.c"))]
    core_units = [
        *sorted(cores.glob("*.c")),
        *sorted(cores.glob("*.cpp")),
        *sorted(cores.glob("*.S")),
    ]
    objects = []
    for k, src in enumerate(sketch_units + core_units):
        obj = out_dir / f"{k:03d}_{src.stem}.o"
        if src.suffix == ".cpp":
            compiler = ["avr-g++", "-std=gnu++11", "-fno-exceptions", "-fno-threadsafe-statics"]
        elif src.suffix == ".S":
            compiler = ["avr-gcc", "-x", "assembler-with-cpp"]
        else:
            compiler = ["avr-gcc", "-std=gnu11"]
        _run([*compiler, *common, "-c", str(src), "-o", str(obj)])
        objects.append(str(obj))
    # As the IDE does, the core goes into an archive: only what the sketch uses is linked.
    archive = out_dir / "core.a"
    archive.unlink(missing_ok=True)
    _run(["avr-ar", "rcs", str(archive), *objects[len(sketch_units) :]])
    elf = out_dir / "planar2r_arduino.elf"
    _run(
        [
            "avr-gcc",
            "-mmcu=atmega328p",
            "-Os",
            "-Wl,--gc-sections",
            "-o",
            str(elf),
            *objects[: len(sketch_units)],
            str(archive),
            "-lm",
        ]
    )
    return elf


def print_size(elf: Path) -> None:
    """Print the flash and RAM use of a firmware image."""
    size = _run(["avr-size", "--mcu=atmega328p", "-C", str(elf)])
    for line in size.splitlines():
        if line.startswith(("Program:", "Data:")):
            print(f"{elf.name}: {' '.join(line.split())}")


if __name__ == "__main__":
    built = build_all(quiet=True)
    print_size(built["firmware"])
