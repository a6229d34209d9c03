"""Writing a file so that it is either whole or absent: a temporary name, then a rename."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

__all__ = ["output_path", "write_atomic", "write_text_atomic"]


def write_atomic(path: Path, write: Callable[[str], object]) -> Path:
    """Call ``write`` with a temporary file name beside ``path``, then rename it to ``path``.

    The file gets mode 0644. If ``write`` raises, the temporary file is removed and ``path``
    is left as it was.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.stem}.", suffix=path.suffix + ".tmp", dir=path.parent
    )
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return path


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` as UTF-8, whole or not at all (see :func:`write_atomic`)."""
    return write_atomic(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def output_path(out_dir: Path, filename: str) -> Path:
    """``out_dir / filename``, refused unless it is a plain file directly inside ``out_dir``.

    Output file names are built from scenario and planner names; this is the last guard that
    none of them leads out of the folder the user gave (``--out``).

    Raises:
        ValueError: ``filename`` holds a path separator, is ``.`` or ``..``, or resolves
            outside ``out_dir``.
    """
    if not filename or filename in (".", "..") or "/" in filename or os.sep in filename:
        raise ValueError(f"output file name {filename!r} is not a plain file name")
    path = out_dir / filename
    if path.resolve().parent != out_dir.resolve():
        raise ValueError(f"output file {path} would lie outside {out_dir}")
    return path
