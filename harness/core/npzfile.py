"""Reading ``.npz`` files that may come from anywhere: headers checked before any data is read.

``np.load`` allocates whatever shape an array's header declares, so a small file can ask for
terabytes. :func:`read_npz` opens the zip archive itself, reads each member's ``.npy``
header, checks its dtype and shape against a budget, and only then reads the data.
"""

from __future__ import annotations

import zipfile
import zlib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any, NoReturn

import numpy as np
from numpy.typing import NDArray

__all__ = ["MAX_FILE_BYTES", "MAX_MEMBER_BYTES", "read_npz"]

#: Largest .npz file accepted [bytes] (a 1-hour trajectory at 10 ms is about 1 MB).
MAX_FILE_BYTES = 256 * 1024 * 1024
#: Largest array accepted once loaded [bytes].
MAX_MEMBER_BYTES = 128 * 1024 * 1024
#: Most arrays in one file.
MAX_MEMBERS = 64

Fail = Callable[[str, str], NoReturn]


def _header(member: IO[bytes]) -> tuple[tuple[int, ...], bool, np.dtype[Any]]:
    """(shape, fortran_order, dtype) of an .npy stream, which is left at the data."""
    version = np.lib.format.read_magic(member)
    if version == (1, 0):
        return np.lib.format.read_array_header_1_0(member)
    if version == (2, 0):
        return np.lib.format.read_array_header_2_0(member)
    raise ValueError(f"unsupported .npy format version {version}")


def read_npz(
    path: Path, fail: Fail, *, max_bytes: Mapping[str, int] | None = None
) -> dict[str, NDArray[np.generic]]:
    """Read every array of an ``.npz`` file after checking its header.

    Args:
        path: the file.
        fail: called as ``fail(field, message)`` on any problem; it must raise (the caller's
            error type, naming the file).
        max_bytes: per-array limits [bytes] for named arrays; others get
            :data:`MAX_MEMBER_BYTES`.

    Returns:
        Array name (without ``.npy``) to array. Object arrays (pickles) are refused.
    """
    limits = dict(max_bytes or {})
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        fail("", "no such file")
    except OSError as e:
        fail("", f"cannot read the file: {e.strerror}")
    if size > MAX_FILE_BYTES:
        fail("", f"is {size:,} bytes; at most {MAX_FILE_BYTES:,} are accepted")
    arrays: dict[str, NDArray[np.generic]] = {}
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.infolist()
            if len(members) > MAX_MEMBERS:
                fail("", f"holds {len(members)} arrays; at most {MAX_MEMBERS} are accepted")
            for info in members:
                name = info.filename.removesuffix(".npy")
                if not info.filename.endswith(".npy") or not name or "/" in name:
                    fail("", f"holds {info.filename!r}, which is not an array of an .npz file")
                with archive.open(info) as member:
                    try:
                        shape, fortran, dtype = _header(member)
                    except (ValueError, SyntaxError, TypeError, OverflowError) as e:
                        fail(name, f"has an unreadable array header ({e})")
                    if dtype.hasobject:
                        fail(name, "holds Python objects (pickles are not accepted)")
                    if any(int(d) < 0 for d in shape):
                        fail(name, f"declares a negative shape {shape}")
                    count = int(np.prod(shape, dtype=object))
                    nbytes = count * dtype.itemsize
                    limit = limits.get(name, MAX_MEMBER_BYTES)
                    if nbytes > limit:
                        fail(
                            name,
                            f"declares shape {shape} of {dtype} ({nbytes:,} bytes); at most "
                            f"{limit:,} bytes are accepted",
                        )
                    data = member.read(nbytes + 1)
                if len(data) != nbytes:
                    fail(name, f"holds {len(data):,} bytes of data; its header declares {nbytes:,}")
                flat = np.frombuffer(data, dtype=dtype, count=count)
                try:
                    arrays[name] = flat.reshape(shape, order="F" if fortran else "C")
                except ValueError as e:  # an empty array of an impossible shape, (0, 2**62)
                    fail(name, f"declares shape {shape}, which no array can have ({e})")
    except zipfile.BadZipFile as e:
        fail("", f"not a readable .npz file ({e})")
    except (OSError, EOFError, zlib.error, zipfile.LargeZipFile, NotImplementedError) as e:
        fail("", f"not a readable .npz file ({e})")
    except RuntimeError as e:  # an encrypted member
        fail("", f"not a readable .npz file ({e})")
    return arrays
