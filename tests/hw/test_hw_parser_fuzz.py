"""The firmware's frame parser, built natively and fuzzed: no crash, no corrupt frame accepted.

The oracle for the CRC is Python's binascii.crc_hqx (CRC-16/CCITT with init 0xFFFF), and
for framing the host's own encoder.
"""

from __future__ import annotations

import ctypes

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hw import protocol as p
from hw.build import NATIVE_LIB


@pytest.fixture(scope="module")
def native():
    lib = ctypes.CDLL(str(NATIVE_LIB))
    lib.p2r_native_parse.restype = ctypes.c_int
    lib.p2r_native_parse.argtypes = [
        ctypes.c_char_p,
        ctypes.c_size_t,
        ctypes.c_char_p,
        ctypes.c_size_t,
        ctypes.POINTER(ctypes.c_int),
    ]
    lib.p2r_native_frame.restype = ctypes.c_size_t
    lib.p2r_native_frame.argtypes = [
        ctypes.c_char_p,
        ctypes.c_uint8,
        ctypes.c_char_p,
        ctypes.c_uint8,
    ]
    return lib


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
    out = ctypes.create_string_buffer(p.MAX_PAYLOAD + 5)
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
    stream = bytearray(b"".join(p.encode_frame(s, pl) for s, pl in frames))
    start = sum(len(pl) + 5 for _, pl in frames[:hit]) + 1  # LEN of the frame hit
    bits = (len(frames[hit][1]) + 4) * 8  # LEN, SEQ, PAYLOAD, CRC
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
