"""Both frame parsers fuzzed: the firmware's, built natively, and the host's
(:class:`hw.protocol.FrameParser`). No crash, no corrupt frame accepted, every intact frame
out exactly once whatever surrounds it, each damaged one counted; and the two parsers agree
byte for byte.

The oracle for the CRC is zlib's CRC-32, for framing the host's own encoder, and each parser
for the other. Derandomised: the same examples on every run.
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
FUZZ = settings(derandomize=True, deadline=None)


def host_parse(data: bytes, chunks: list[int] | None = None) -> tuple[list[tuple[int, bytes]], int]:
    """The host parser's frames and corrupt count for ``data``, fed in pieces of the sizes in
    ``chunks`` (cycled), or all at once."""
    parser = p.FrameParser()
    frames: list[p.Frame] = []
    if not chunks:
        frames = parser.feed(data)
    else:
        i, k = 0, 0
        while i < len(data):
            size = chunks[k % len(chunks)]
            frames += parser.feed(data[i : i + size])
            i, k = i + size, k + 1
    return [(f.seq, f.payload) for f in frames], parser.corrupt


@FUZZ
@given(seq=st.integers(0, 255), payload=payloads)
def test_firmware_frames_equal_host_frames_and_parse_back(native, seq, payload) -> None:
    out = ctypes.create_string_buffer(2 * (p.MAX_PAYLOAD + 6) + 1)
    n = native.p2r_native_frame(out, seq, payload, len(payload))
    assert out.raw[:n] == p.encode_frame(seq, payload)
    assert parse(native, out.raw[:n]) == ([(seq, payload)], 0)


@settings(FUZZ, max_examples=400)
@given(data=st.binary(max_size=400))
def test_random_bytes_never_crash_and_every_accepted_frame_checks(native, data) -> None:
    frames, _ = parse(native, data)
    for seq, payload in frames:
        # Whatever the parser accepted is a frame with a valid CRC somewhere in the input.
        assert p.encode_frame(seq, payload) in data


@settings(FUZZ, max_examples=600)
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


# ---- the host's parser --------------------------------------------------------------------

frames_ = st.lists(st.tuples(st.integers(0, 255), payloads), min_size=1, max_size=6)
# Bytes between frames: line noise, rich in the bytes that mean something to the parser.
noise = st.lists(
    st.one_of(st.sampled_from([p.SYNC, p.ESC, p.STOP_BYTE, 0, 1, 0xFF]), st.integers(0, 255)),
    max_size=40,
).map(bytes)
chunkings = st.one_of(st.none(), st.lists(st.integers(1, 40), min_size=1, max_size=8))


@settings(FUZZ, max_examples=200)
@given(data=st.binary(max_size=400), chunks=chunkings)
def test_the_host_parser_takes_random_bytes_as_the_firmware_does(native, data, chunks) -> None:
    frames, corrupt = host_parse(data, chunks)  # never raises
    assert (frames, corrupt) == host_parse(data)  # however the bytes arrive
    firmware, firmware_corrupt = parse(native, data)
    assert frames == firmware
    assert corrupt == firmware_corrupt
    for seq, payload in frames:
        assert p.encode_frame(seq, payload) in data


@settings(FUZZ, max_examples=80)
@given(frames=frames_, gaps=st.lists(noise, min_size=7, max_size=7), chunks=chunkings)
def test_every_frame_between_line_noise_comes_out_exactly_once_in_order(
    native, frames, gaps, chunks
) -> None:
    """Noise may hold a SYNC that starts a frame which never ends: the next frame's own SYNC
    ends it (counted as damaged), so no frame is lost to what comes before it."""
    stream = b"".join(
        gap + p.encode_frame(seq, pl)
        for gap, (seq, pl) in zip(gaps[: len(frames)], frames, strict=True)
    )
    stream += gaps[-1]
    got, _ = host_parse(stream, chunks)
    assert got == frames
    assert parse(native, stream)[0] == got


@settings(FUZZ, max_examples=200)
@given(
    frames=frames_,
    hits=st.lists(
        st.tuples(
            st.integers(0, 5),
            st.sampled_from(["flip", "drop", "dup", "insert"]),
            st.integers(0, 10_000),
            st.integers(1, 255),
        ),
        min_size=1,
        max_size=4,
    ),
    chunks=chunkings,
)
def test_damaged_frames_are_counted_and_the_intact_ones_come_out_once(
    native, frames, hits, chunks
) -> None:
    """Bytes of some frames flipped, dropped, duplicated or inserted (never the SYNC that
    starts a frame): each damaged frame is refused and counted, every other frame comes out
    exactly once, in order, and the firmware's parser sees the same."""
    original = [p.encode_frame(seq, pl) for seq, pl in frames]
    encoded = [bytearray(e) for e in original]
    for which, how, where, value in hits:
        frame = encoded[which % len(encoded)]
        i = 1 + where % (len(frame) - 1)  # after the SYNC
        if how == "flip":
            frame[i] ^= value
        elif how == "drop":
            del frame[i]
        elif how == "dup":
            frame.insert(i, frame[i])
        else:
            frame.insert(i, value)
    # A byte added after a frame's last one leaves the frame whole: noise after it.
    damaged = {k for k, e in enumerate(encoded) if not bytes(e).startswith(original[k])}
    # A SYNC made by the damage starts a frame of its own; those are not judged here.
    clean_ends = all(p.SYNC not in e[1:] for e in encoded)
    tail = p.encode_frame(7, b"end")  # a last intact frame ends the last damaged one
    stream = b"".join(bytes(e) for e in encoded) + tail
    got, corrupt = host_parse(stream, chunks)
    intact = [f for k, f in enumerate(frames) if k not in damaged] + [(7, b"end")]
    if clean_ends:
        assert got == intact
        assert corrupt == len(damaged)
    else:
        assert [f for f in got if f in intact] == intact
    assert parse(native, stream) == (got, corrupt)
