"""The firmware's frame code built for this machine (``hw/firmware/native.c`` with
``protocol.c`` and ``stepgen.c``), loaded through ctypes: the host's fuzz runs and the tests
feed the firmware's own parser."""

from __future__ import annotations

import ctypes
import functools

from hw.build import NATIVE_LIB, build_all

__all__ = ["fuzz_frames", "native_library"]


@functools.cache
def native_library() -> ctypes.CDLL:
    """The native library, built if stale, with the argument and result types of its
    functions: ``p2r_native_parse`` (bytes in, the frames it accepts out),
    ``p2r_native_frame`` (one frame encoded) and ``p2r_native_fuzz`` (damaged frames fed to
    the parser)."""
    build_all(quiet=True)
    lib = ctypes.CDLL(str(NATIVE_LIB))
    c_char_p, c_size_t, c_uint8 = ctypes.c_char_p, ctypes.c_size_t, ctypes.c_uint8
    lib.p2r_native_parse.restype = ctypes.c_int
    lib.p2r_native_parse.argtypes = [
        *(c_char_p, c_size_t),  # the bytes
        *(c_char_p, c_size_t),  # room for the frames accepted
        ctypes.POINTER(ctypes.c_int),  # the count of damaged frames seen
    ]
    lib.p2r_native_frame.restype = c_size_t
    lib.p2r_native_frame.argtypes = [c_char_p, c_uint8, c_char_p, c_uint8]
    lib.p2r_native_fuzz.restype = ctypes.c_long
    lib.p2r_native_fuzz.argtypes = [ctypes.c_uint64, ctypes.c_long, ctypes.POINTER(ctypes.c_long)]
    return lib


def fuzz_frames(frames: int, seed: int = 1) -> tuple[int, int]:
    """Damage ``frames`` random frames (1 to 4 flipped, dropped, duplicated or inserted
    bytes each) and feed each to the firmware's own parser, built natively.

    Returns:
        (damaged, falsely accepted): frames whose bytes changed, and frames the parser
        accepted that differ from the one sent.
    """
    damaged = ctypes.c_long(0)
    accepted = native_library().p2r_native_fuzz(seed, frames, ctypes.byref(damaged))
    return damaged.value, int(accepted)
