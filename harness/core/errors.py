"""Exceptions raised by the harness: one base class, one subclass per kind of failure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = [
    "FieldError",
    "HarnessError",
    "InputFileError",
    "ReachError",
    "ScenarioError",
    "TrajectoryFileError",
    "WorkspaceFileError",
]


class HarnessError(Exception):
    """Base class of every error the harness raises on purpose."""


class FieldError(ValueError):
    """A value object rejected one of its fields; the loader adds the file and the full path."""

    def __init__(self, field: str, message: str, value: object = ...) -> None:
        self.field = field
        self.message = message
        self.value = value
        super().__init__(f"{field}: {message}" + ("" if value is ... else f" (got {value!r})"))


def _plain(value: Any) -> Any:
    """NumPy scalars and arrays as the Python values a user wrote (49.0, not np.float64(49.0))."""
    tolist = getattr(value, "tolist", None)
    if callable(tolist) and type(value).__module__ == "numpy":
        return tolist()
    if isinstance(value, list | tuple):
        return type(value)(_plain(v) for v in value)
    return value


def _show(value: Any) -> str:
    text = repr(_plain(value))
    return text if len(text) <= 80 else text[:77] + "..."


class InputFileError(HarnessError):
    """An input data file is unreadable or one of its fields is invalid.

    The message names the file, the dotted field path and the offending value.

    Attributes:
        file: the file, or "<input>".
        field: the dotted field path, or "" for the whole file.
        message: what is wrong, without the file, field and value.
        value: the offending value, or ``...`` when none is shown.
    """

    def __init__(
        self,
        file: str | Path | None,
        field: str,
        message: str,
        *,
        value: Any = ...,
    ) -> None:
        self.file = str(file) if file is not None else "<input>"
        self.field = field
        self.message = message
        self.value = value
        where = f"{self.file}: {field}" if field else self.file
        shown = "" if value is ... else f" (got {_show(value)})"
        super().__init__(f"{where}: {message}{shown}")


class ScenarioError(InputFileError):
    """A scenario file is unreadable or one of its fields is invalid."""


class ReachError(HarnessError):
    """A Cartesian point cannot be reached by the arm (out of reach or out of joint limits)."""


class TrajectoryFileError(HarnessError):
    """A trajectory ``.npz`` file is not ours, of another format version, or inconsistent."""

    def __init__(self, file: str | Path, field: str, message: str) -> None:
        self.file = str(file)
        self.field = field
        super().__init__(f"{self.file}: {field}: {message}" if field else f"{self.file}: {message}")


class WorkspaceFileError(TrajectoryFileError):
    """A workspace map ``.npz`` file is not ours, of another format version, or inconsistent."""
