"""The firmware's frame parser, built natively and fuzzed: no crash, no corrupt frame accepted.

The oracle for the CRC is zlib's CRC-32, and for framing the host's own encoder.
"""

from __future__ import annotations

import ctypes

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hw import protocol as p
from hw.native import native_library


@pytest.fixture(scope="module")
def native():
    return native_library()


def parse(lib, data: bytes) -> tuple[list[tuple[int, bytes]], int]:
    out = ctypes.create_string_buffer(len(data) + 64)
    corrupt = ctypes.c_int(0)
    n = lib.p2r_native_parse(data, len(data), out, len(out), ctypes.byref(corrupt))
    frames, raw, i = [], out.raw, 0
    for _ in range(n):
        length, seq = raw[i], raw[i + 1]
        frames.append((seq, raw[i + 2 : i + 2 + length]))
        i += 2 + length
    return frames, corrupt.value


payloads = st.binary(min_size=1, max_size=p.MAX_PAYLOAD)


@given(seq=st.integers(0, 255), payload=payloads)
def test_firmware_frames_equal_host_frames_and_parse_back(native, seq, payload) -> None:
    out = ctypes.create_string_buffer(2 * (p.MAX_PAYLOAD + 6) + 1)
    n = native.p2r_native_frame(out, seq, payload, len(payload))
    assert out.raw[:n] == p.encode_frame(seq, payload)
    assert parse(native, out.raw[:n]) == ([(seq, payload)], 0)


@settings(max_examples=400)
@given(data=st.binary(max_size=400))
def test_random_bytes_never_crash_and_every_accepted_frame_checks(native, data) -> None:
    frames, _ = parse(native, data)
    for seq, payload in frames:
        # Whatever the parser accepted is a frame with a valid CRC somewhere in the input.
        assert p.encode_frame(seq, payload) in data


@settings(max_examples=600)
@given(
    payloads_=st.lists(payloads, min_size=1, max_size=5),
    which=st.integers(0, 4),
    offset=st.integers(0, 10_000),
    burst=st.integers(0, 0x7FFF),
)
def test_a_burst_error_of_up_to_16_bits_is_never_accepted(
    native, payloads_, which, offset, burst
) -> None:
    frames = [(i, pl) for i, pl in enumerate(payloads_)]  # distinct seqs: each frame unique
    hit = which % len(frames)
    encoded = [p.encode_frame(s, pl) for s, pl in frames]
    stream = bytearray(b"".join(encoded))
    start = sum(len(e) for e in encoded[:hit]) + 1  # the first byte after the hit frame's SYNC
    bits = (len(encoded[hit]) - 1) * 8
    first = start * 8 + offset % (bits - 15)
    pattern = (burst << 1) | 1 | (1 << 15) if burst else 1  # a burst: first and last bit set
    for k in range(16):
        if pattern >> k & 1:
            stream[(first + k) // 8] ^= 0x80 >> ((first + k) % 8)
    accepted, _ = parse(native, bytes(stream))
    assert frames[hit] not in accepted
    assert set(accepted) <= set(frames)  # nothing made up: only untouched frames


def test_both_parsers_accept_exactly_the_untouched_frames_of_a_clean_stream(native) -> None:
    import random

    rng = random.Random(1)
    for _ in range(300):
        frames = [
            (rng.randrange(256), bytes(rng.randrange(256) for _ in range(rng.randint(1, 24))))
            for _ in range(rng.randint(1, 6))
        ]
        data = b"".join(p.encode_frame(s, pl) for s, pl in frames)
        host = [(f.seq, f.payload) for f in p.FrameParser().feed(data)]
        firmware, corrupt = parse(native, data)
        assert host == firmware == frames
        assert corrupt == 0


def test_crc_is_zlibs_crc32_and_the_wire_never_carries_a_stop_byte_in_a_frame(native) -> None:
    import random
    import struct
    import zlib

    rng = random.Random(3)
    specials = [p.SYNC, p.ESC, p.STOP_BYTE]
    for _ in range(200):
        payload = bytes(rng.choice([*specials, rng.randrange(256)]) for _ in range(8))
        seq = rng.randrange(256)
        wire = p.encode_frame(seq, payload)
        out = ctypes.create_string_buffer(2 * (p.MAX_PAYLOAD + 6) + 1)
        n = native.p2r_native_frame(out, seq, payload, len(payload))
        assert out.raw[:n] == wire
        assert p.STOP_BYTE not in wire and wire.count(p.SYNC) == 1
        body, k = bytearray(), 1  # unstuffed by hand: ESC, byte ^ 0x20
        while k < len(wire):
            if wire[k] == p.ESC:
                body.append(wire[k + 1] ^ 0x20)
                k += 2
            else:
                body.append(wire[k])
                k += 1
        assert bytes(body[:-4]) == bytes([len(payload), seq]) + payload
        assert struct.unpack("<I", bytes(body[-4:]))[0] == zlib.crc32(bytes(body[:-4]))


def test_damaged_frames_are_never_accepted_by_the_native_parser(native) -> None:
    damaged = ctypes.c_long(0)
    false_accepts = native.p2r_native_fuzz(7, 200_000, ctypes.byref(damaged))
    assert damaged.value > 190_000
    assert false_accepts == 0
