"""``find_board``: the one board among the serial ports, or an error that lists what it saw."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
import serial.tools.list_ports as list_ports

from hw.errors import PortError
from hw.session import find_board


@dataclass(frozen=True)
class FakePort:
    """What ``serial.tools.list_ports.comports()`` yields, as far as find_board reads it."""

    device: str
    description: str
    vid: int | None


UNO = FakePort("/dev/ttyACM0", "Arduino Uno", 0x2341)
CH340_CLONE = FakePort("/dev/ttyUSB0", "USB2.0-Serial", 0x1A86)
BUILT_IN = FakePort("/dev/ttyS0", "ttyS0", None)
MOUSE = FakePort("/dev/ttyUSB3", "a USB mouse", 0x046D)


def _plug(monkeypatch, *ports: FakePort) -> None:
    monkeypatch.setattr(list_ports, "comports", lambda *args, **kwargs: list(ports))


@pytest.mark.parametrize(
    ("ports", "want"),
    [((UNO,), "/dev/ttyACM0"), ((BUILT_IN, CH340_CLONE, MOUSE), "/dev/ttyUSB0")],
    ids=["alone", "among-other-ports"],
)
def test_one_board_is_found(monkeypatch, ports, want: str) -> None:
    _plug(monkeypatch, *ports)
    assert find_board() == want


def test_several_boards_are_refused_and_each_is_named(monkeypatch) -> None:
    _plug(monkeypatch, BUILT_IN, UNO, CH340_CLONE)
    with pytest.raises(PortError, match="several boards found") as err:
        find_board()
    message = str(err.value)
    assert "/dev/ttyACM0, /dev/ttyUSB0" in message
    assert "/dev/ttyS0 (ttyS0)" in message  # every port seen is listed
    assert "--port PORT" in message


@pytest.mark.parametrize("ports", [(), (BUILT_IN, MOUSE)], ids=["no-ports", "no-board"])
def test_no_board_is_refused_with_the_ports_seen(monkeypatch, ports) -> None:
    _plug(monkeypatch, *ports)
    with pytest.raises(PortError, match="no Arduino board found") as err:
        find_board()
    message = str(err.value)
    assert all(f"{p.device} ({p.description})" in message for p in ports)
    assert ("serial ports seen: none" in message) == (not ports)
    assert "--sim" in message and "--dry-run" in message
