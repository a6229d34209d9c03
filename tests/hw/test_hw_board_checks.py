"""What every tool checks of the board before anything moves (its protocol, the rate of its
step timer, the build of its firmware, a latched emergency stop), and the deliberate reset of
that e-stop: against a board in Python (tests/hw/fakeboard.py), and the simulated UNO where
its firmware answers."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from hw import home, jog, replay, session
from hw import protocol as p
from hw.build import firmware_build_id
from hw.errors import HardwareError, ProtocolError
from hw.plan import TICK_HZ
from hw.session import start_session
from hw.simulator import SimulatedUno
from hw.stop import clear_estop
from tests.conftest import ROOT
from tests.hw.fakeboard import FakeBoard
from tests.hw.simboard import CONFIG
from tests.hw.simboard import session as sim_session
from tests.hw.simwait import wait_until

CLEAR_ESTOP = bytes([p.Cmd.CLEAR, 1])  # p.cmd_clear(estop=True), spelled out


def _configured(board: FakeBoard) -> int:
    """How many CONFIGURE commands the board received (the session's settings)."""
    return sum(1 for c in board.commands if c[0] == p.Cmd.CONFIGURE)


def test_a_board_running_this_build_opens_a_configured_session(capsys) -> None:
    board = FakeBoard()
    opened = start_session(board, CONFIG, identify_timeout_s=2.0)
    assert opened.info.build_id == firmware_build_id() != 0
    assert opened.info.tick_hz == TICK_HZ
    assert _configured(board) == 3  # both axes' limits, then the times
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize(
    ("board", "fragments"),
    [
        (
            FakeBoard(protocol=p.PROTOCOL_VERSION - 1),
            [f"protocol version {p.PROTOCOL_VERSION - 1}"],
        ),
        (FakeBoard(tick_hz=1_000_000), ["runs at 1000000 Hz", f"plans for {TICK_HZ} Hz"]),
        (FakeBoard(tick_hz=16_000_000), ["runs at 16000000 Hz", "every step interval"]),
        (
            FakeBoard(build_id=firmware_build_id() ^ 0x100),
            [f"build 0x{firmware_build_id() ^ 0x100:08x}", f"build 0x{firmware_build_id():08x}"],
        ),
    ],
    ids=["older-protocol", "slower-timer", "faster-timer", "other-build"],
)
def test_a_board_that_would_run_the_plan_wrongly_is_refused_before_any_setting(
    board: FakeBoard, fragments: list[str]
) -> None:
    with pytest.raises(ProtocolError) as err:
        start_session(board, CONFIG, identify_timeout_s=2.0)
    message = str(err.value)
    assert all(f in message for f in fragments), message
    assert "make flash" in message
    assert board.commands == []  # not one setting sent


def test_a_board_built_without_a_build_id_is_warned_about_not_refused(capsys) -> None:
    board = FakeBoard(build_id=0)  # the Arduino IDE's build
    opened = start_session(board, CONFIG, identify_timeout_s=2.0)
    assert opened.info.build_id == 0 and _configured(board) == 3
    err = capsys.readouterr().err
    assert err.startswith("warning:") and err.count("\n") == 1
    assert "no build id" in err and "make flash" in err


def test_without_the_firmware_sources_the_build_is_warned_about(monkeypatch, capsys) -> None:
    def missing() -> int:
        raise FileNotFoundError(2, "No such file or directory", "hw/firmware/planar2r/fw.c")

    monkeypatch.setattr(session, "firmware_build_id", missing)
    board = FakeBoard(build_id=0x12345678)
    start_session(board, CONFIG, identify_timeout_s=2.0)
    assert _configured(board) == 3
    assert "sources (hw/firmware/) are not here" in capsys.readouterr().err


def test_a_simulated_board_of_another_build_is_refused_by_replay(planned, monkeypatch) -> None:
    """The firmware's own IDENTIFY: the simulated UNO runs the build of the sources here;
    once they change (the expected id moves on), the board's build is stale."""
    stale = firmware_build_id() ^ 1
    monkeypatch.setattr(session, "firmware_build_id", lambda: stale)
    with SimulatedUno() as sim:
        args = replay.build_parser().parse_args([str(planned["case1_bezier"]), "--quiet"])
        with pytest.raises(ProtocolError) as err:
            replay.run(args, port=sim.port, reset=sim.reset)
        sim.close()
        pins = sim.pins()
    assert f"board runs firmware build 0x{stale ^ 1:08x}" in str(err.value)
    assert f"sources here are build 0x{stale:08x}" in str(err.value)
    assert pins.step_us[0].size == pins.step_us[1].size == 0


# ---- the e-stop latch ---------------------------------------------------------------------


def _plug(monkeypatch, board: FakeBoard) -> None:
    """Every tool that opens a port gets ``board``."""
    monkeypatch.setattr(session, "open_board", lambda *args: board)


@pytest.mark.parametrize(
    "argv",
    [["--port", "fake"], ["elbow", "0.1", "--at", "0.5", "0.0", "--port", "fake"]],
    ids=["home", "jog"],
)
def test_a_latched_emergency_stop_is_refused_by_name_and_nothing_moves(
    monkeypatch, capsys, argv
) -> None:
    board = FakeBoard(errors=p.ERR_ESTOP)
    _plug(monkeypatch, board)
    tool = home if len(argv) == 2 else jog
    assert tool.main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "emergency stop is latched" in err and "python -m hw.jog --clear-estop" in err
    moving = {p.Cmd.HOME, p.Cmd.QUEUE_MOVE, p.Cmd.START, p.Cmd.ENABLE, p.Cmd.SET_POSITION}
    assert not [c for c in board.commands if c[0] in moving]
    assert CLEAR_ESTOP not in board.commands


def test_replay_refuses_a_latched_emergency_stop(planned, monkeypatch, capsys) -> None:
    board = FakeBoard(errors=p.ERR_ESTOP, flags=p.STATUS_HOMED0 | p.STATUS_HOMED1)
    _plug(monkeypatch, board)
    assert replay.main([str(planned["case1_bezier"]), "--port", "fake", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "emergency stop is latched" in err and "--clear-estop" in err
    assert not [c for c in board.commands if c[0] in (p.Cmd.QUEUE_MOVE, p.Cmd.START)]


def test_refusal_8_reaches_the_user_with_what_to_do(monkeypatch, capsys) -> None:
    """A board whose STATUS does not show the e-stop, but which refuses the CLEAR for it."""
    board = FakeBoard(refuse=lambda payload: 8 if payload == bytes([p.Cmd.CLEAR]) else 0)
    _plug(monkeypatch, board)
    assert home.main(["--port", "fake"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: the board refused command 0x08: an emergency stop is latched")
    assert "python -m hw.jog --clear-estop" in err and err.count("\n") == 1


def test_jog_clear_estop_is_the_deliberate_reset(monkeypatch, capsys) -> None:
    board = FakeBoard(errors=p.ERR_ESTOP)
    _plug(monkeypatch, board)
    assert jog.main(["--clear-estop", "--port", "fake"]) == 0
    assert board.commands.count(CLEAR_ESTOP) == 1 and not board.errors & p.ERR_ESTOP
    assert "emergency stop cleared" in capsys.readouterr().out


def test_jog_clear_estop_refuses_while_the_button_reads_pressed(monkeypatch, capsys) -> None:
    board = FakeBoard(errors=p.ERR_ESTOP, flags=p.STATUS_ESTOP_IN)
    _plug(monkeypatch, board)
    assert jog.main(["--clear-estop", "--port", "fake"]) == 1
    assert "still reads pressed" in capsys.readouterr().err
    assert CLEAR_ESTOP not in board.commands and board.errors & p.ERR_ESTOP


def test_jog_needs_a_joint_an_angle_and_a_known_position_or_clear_estop(capsys) -> None:
    for argv, fragment in (
        ([], "or --clear-estop"),
        (["elbow"], "give the angle"),
        (["elbow", "0.1"], "--home or --at"),
    ):
        with pytest.raises(SystemExit) as done:
            jog.parse_args(argv)
        assert done.value.code == 2 and fragment in capsys.readouterr().err
    assert jog.parse_args(["--clear-estop"]).joint is None


def test_no_tool_sends_the_e_stop_reset_on_its_own(monkeypatch, capsys) -> None:
    """Behaviour: homing and a jog send plain CLEARs only. Source: the reset is sent in one
    function, which only ``hw.jog --clear-estop`` calls."""
    for argv, tool in (
        (["--port", "fake"], home),
        (["elbow", "0.05", "--at", "0.5", "0.0", "--port", "fake"], jog),
    ):
        board = FakeBoard()
        _plug(monkeypatch, board)
        tool.main(argv)
        assert bytes([p.Cmd.CLEAR]) in board.commands and CLEAR_ESTOP not in board.commands
    capsys.readouterr()

    senders, callers = [], []
    for path in sorted((ROOT / "hw").rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        functions = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call):
                continue
            name = getattr(node.func, "attr", getattr(node.func, "id", ""))
            owner = next(
                (f.name for f in functions if f.lineno <= node.lineno <= (f.end_lineno or 0)),
                "",
            )
            where = (Path(path).relative_to(ROOT).as_posix(), owner)
            if name == "cmd_clear" and any(
                k.arg == "estop" and not (isinstance(k.value, ast.Constant) and not k.value.value)
                for k in node.keywords
            ):
                senders.append(where)
            if name == "clear_estop":
                callers.append(where)
    assert senders == [("hw/stop.py", "clear_estop")]
    assert callers == [("hw/jog.py", "_in_session")]
    body = (ROOT / "hw" / "jog.py").read_text()
    assert "    if args.clear_estop:\n        status = clear_estop(link)" in body


def test_the_e_stop_reset_clears_a_latched_stop_of_the_simulated_board() -> None:
    """The firmware's side: an e-stop press latches an error; released and cleared
    deliberately, the board is idle and accepts a position again. Held, it is refused."""
    with SimulatedUno() as sim:
        stream, link = sim_session(sim)
        sim.toggle_estop()  # pressed
        held = wait_until(link, lambda s: bool(s.errors & p.ERR_ESTOP and s.flags & 0x10))
        with pytest.raises(HardwareError, match="still reads pressed"):
            clear_estop(link)
        sim.toggle_estop()  # released
        wait_until(link, lambda s: not s.flags & p.STATUS_ESTOP_IN)
        cleared = clear_estop(link)
        link.call(p.cmd_set_position(10, 20))
        after = link.status()
        stream.close()
    assert held.state == "error"
    assert cleared.state == "idle" and not cleared.errors
    assert after.position_steps == (10, 20)
