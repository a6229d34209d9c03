"""``find_board``: the one board among the serial ports, or an error that lists what it saw;
``open_port``: a port that cannot be opened says why and what to do."""

from __future__ import annotations

import errno
from dataclasses import dataclass

import pytest
import serial
import serial.tools.list_ports as list_ports

from hw import home
from hw.errors import PortError
from hw.session import find_board, open_port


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


def _refuse_open(monkeypatch, error: BaseException) -> None:
    def refuse(*args, **kwargs):
        raise error

    monkeypatch.setattr(serial, "Serial", refuse)


# What pyserial raises when open(2) says EACCES, and a bare PermissionError.
DENIED = [
    serial.SerialException(
        errno.EACCES,
        "could not open port /dev/ttyACM0: [Errno 13] Permission denied: '/dev/ttyACM0'",
    ),
    PermissionError(errno.EACCES, "Permission denied", "/dev/ttyACM0"),
]


@pytest.mark.parametrize("error", DENIED, ids=["pyserial", "oserror"])
def test_a_port_this_user_may_not_open_says_how_to_join_dialout(monkeypatch, error) -> None:
    _refuse_open(monkeypatch, error)
    with pytest.raises(PortError) as err:
        open_port("/dev/ttyACM0", 250000)
    message = str(err.value)
    assert message.startswith("/dev/ttyACM0: permission denied")
    assert "dialout" in message and "sudo usermod -aG dialout $USER" in message
    assert "log out and in again" in message


def test_a_missing_port_is_not_taken_for_a_permission_problem(monkeypatch) -> None:
    _refuse_open(
        monkeypatch,
        serial.SerialException(errno.ENOENT, "could not open port /dev/ttyACM9: No such file"),
    )
    with pytest.raises(PortError) as err:
        open_port("/dev/ttyACM9", 250000)
    assert "/dev/ttyACM9 cannot be opened" in str(err.value)
    assert "dialout" not in str(err.value)


def test_a_tool_prints_the_dialout_hint_as_one_line(monkeypatch, capsys) -> None:
    _refuse_open(monkeypatch, DENIED[0])
    assert home.main(["--port", "/dev/ttyACM0"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("error: /dev/ttyACM0: permission denied") and "dialout" in err
