"""The host's protocol constants are the firmware's: read from its C header, not restated."""

from __future__ import annotations

import re

import pytest

from hw import protocol as p
from tests.conftest import ROOT

HEADER = ROOT / "hw" / "firmware" / "planar2r" / "protocol.h"


def _c_constants(prefix: str) -> dict[str, int]:
    """``P2R_<prefix>_NAME = value`` entries of the header's enums and defines, by NAME."""
    text = re.sub(r"/\*.*?\*/", "", HEADER.read_text(encoding="utf-8"), flags=re.S)
    found = {
        m[1]: int(m[2], 0)
        for m in re.finditer(rf"\bP2R_{prefix}_(\w+)\s*=\s*(0x[0-9A-Fa-f]+|\d+)", text)
    }
    found |= {
        m[1]: int(m[2], 0)
        for m in re.finditer(rf"#define\s+P2R_{prefix}_(\w+)\s+(0x[0-9A-Fa-f]+|\d+)", text)
    }
    return found


@pytest.mark.parametrize(("prefix", "codes"), [("CMD", p.Cmd), ("RSP", p.Rsp)])
def test_every_command_and_reply_code_matches_the_header(prefix: str, codes: type) -> None:
    c = _c_constants(prefix)
    assert c, f"no P2R_{prefix}_ constants found in {HEADER}"
    assert {m.name: int(m.value) for m in codes} == c


def test_refusal_reasons_and_move_flags_match_the_header() -> None:
    naks = _c_constants("NAK")
    # CRC and sequence refusals are the link's own business; the rest are explained to users.
    explained = ("COMMAND", "STATE", "SESSION", "LIMIT", "UNKNOWN", "ESTOP", "BUSY")
    assert {naks[k] for k in explained} == set(p.REFUSAL_REASONS)
    flags = _c_constants("FLAG")
    assert (flags["DIR"], flags["DWELL"], flags["LAST"]) == (p.FLAG_DIR, p.FLAG_DWELL, p.FLAG_LAST)


def test_error_flags_and_reset_causes_match_the_header() -> None:
    errors = _c_constants("ERR")
    assert {getattr(p, f"ERR_{name}"): bit for name, bit in errors.items()} == {
        bit: bit for bit in p.ERROR_NAMES
    }
    resets = _c_constants("RESET")
    assert {getattr(p, f"RESET_{name}") for name in resets} == set(p.RESET_NAMES)
    assert sorted(resets.values()) == sorted(p.RESET_NAMES)
