"""Typed, path-aware reading of TOML tables: every error names the file, the field and the value."""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NoReturn

from harness.core.errors import FieldError, InputFileError, ScenarioError

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_LIST",
    "MAX_NESTING",
    "MAX_SAMPLES",
    "MAX_TABLES",
    "MIN_SAMPLES",
    "Fields",
    "is_plain_name",
    "read_toml_file",
]

_MISSING: Any = object()
#: Longest list of numbers or points any field may hold.
MAX_LIST = 1024
#: Most tables an array of tables ([[...]]) or a table of tables may hold.
MAX_TABLES = 1000
#: Bounds on the number of samples of a planned path: 3 are needed to time it, and 100,000
#: (0.01 mm apart on a 1 m path) is far finer than any stepper moves.
MIN_SAMPLES = 3
MAX_SAMPLES = 100_000


def is_plain_name(name: object) -> bool:
    """Whether ``name`` can become part of a file name: letters, digits, '-' and '_' only."""
    return (
        isinstance(name, str)
        and 0 < len(name) <= 64
        and name.isascii()
        and all(c.isalnum() or c in "-_" for c in name)
    )


class Fields:
    """A view of one TOML table that reads typed values and remembers which keys it read.

    Call :meth:`finish` once every expected key is read: any other key is an error that lists
    the keys this table accepts.
    """

    def __init__(
        self,
        data: Mapping[str, Any],
        *,
        file: str | Path | None,
        path: str = "",
        error: type[InputFileError] = ScenarioError,
    ) -> None:
        self.error = error
        if not isinstance(data, Mapping):
            raise error(file, path, "must be a table", value=data)
        self.data = data
        self.file = file
        self.path = path
        self._read: set[str] = set()

    def where(self, key: str) -> str:
        """The dotted path of ``key`` inside the file (the table itself for "")."""
        if not key:
            return self.path
        return f"{self.path}.{key}" if self.path else key

    def fail(self, key: str, message: str, value: Any = ...) -> NoReturn:
        """Raise this table's error class (a :class:`ScenarioError` by default) about ``key``."""
        raise self.error(self.file, self.where(key), message, value=value)

    def rethrow(self, error: FieldError, prefix: str = "") -> NoReturn:
        """Re-raise a value object's :class:`FieldError` with this table's file and path."""
        key = f"{prefix}.{error.field}" if prefix else error.field
        raise self.error(self.file, self.where(key), error.message, value=error.value) from error

    def has(self, key: str) -> bool:
        """Whether the table holds ``key``."""
        return key in self.data

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        """The value as TOML gave it; a missing key without default is an error."""
        self._read.add(key)
        if key not in self.data:
            if default is _MISSING:
                self.fail(key, "missing required key")
            return default
        return self.data[key]

    def string(self, key: str, default: Any = _MISSING) -> str:
        """A string value."""
        value = self.raw(key, default)
        if not isinstance(value, str):
            self.fail(key, "must be a string", value)
        return value

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        """A true or false value."""
        value = self.raw(key, default)
        if not isinstance(value, bool):
            self.fail(key, "must be true or false", value)
        return value

    def number(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        positive: bool = False,
        minimum: float | None = None,
        maximum: float | None = None,
    ) -> float:
        """A finite number; optionally > 0, at least ``minimum`` and at most ``maximum``."""
        value = self._check_number(key, self.raw(key, default), positive)
        if minimum is not None and value < minimum:
            self.fail(key, f"must be at least {minimum:g}", value)
        if maximum is not None and value > maximum:
            self.fail(key, f"must be at most {maximum:g}", value)
        return value

    def _check_number(self, key: str, value: Any, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, "must be a number", value)
        if not math.isfinite(value):
            self.fail(key, "must be finite (NaN and infinity are not accepted)", value)
        if positive and value <= 0:
            self.fail(key, "must be positive", value)
        return float(value)

    def integer(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        minimum: int | None = None,
        maximum: int | None = None,
    ) -> int:
        """A whole number, optionally at least ``minimum`` and at most ``maximum``."""
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, "must be a whole number", value)
        if minimum is not None and value < minimum:
            self.fail(key, f"must be at least {minimum}", value)
        if maximum is not None and value > maximum:
            self.fail(key, f"must be at most {maximum:,}", value)
        return int(value)

    def optional_integer(
        self, key: str, *, minimum: int | None = None, maximum: int | None = None
    ) -> int | None:
        """A whole number as :meth:`integer` checks it, or None when the table lacks ``key``."""
        if key not in self.data:
            self._read.add(key)
            return None
        return self.integer(key, minimum=minimum, maximum=maximum)

    def samples(self, key: str, default: Any = _MISSING) -> int:
        """A number of path samples, between :data:`MIN_SAMPLES` and :data:`MAX_SAMPLES`."""
        return self.integer(key, default, minimum=MIN_SAMPLES, maximum=MAX_SAMPLES)

    def numbers(
        self, key: str, default: Any = _MISSING, *, length: int | None = None
    ) -> tuple[float, ...]:
        """A list of finite numbers, optionally of a given length."""
        value = self.raw(key, default)
        if not isinstance(value, list | tuple):
            self.fail(key, "must be a list of numbers", value)
        if len(value) > MAX_LIST:
            self.fail(key, f"holds {len(value):,} numbers; at most {MAX_LIST} are accepted")
        if length is not None and len(value) != length:
            self.fail(key, f"must hold exactly {length} numbers", value)
        return tuple(self._check_number(f"{key}[{i}]", v) for i, v in enumerate(value))

    def pair(self, key: str, default: Any = _MISSING) -> tuple[float, float]:
        """A pair of finite numbers, [x, y] or [lower, upper]."""
        a, b = self.numbers(key, default, length=2)
        return (a, b)

    def points(
        self, key: str, default: Any = _MISSING, *, min_count: int = 1
    ) -> tuple[tuple[float, float], ...]:
        """A list of [x, y] points with finite coordinates."""
        value = self.raw(key, default)
        if not isinstance(value, list) or len(value) < min_count:
            self.fail(key, f"must be a list of at least {min_count} [x, y] points", value)
        if len(value) > MAX_LIST:
            self.fail(key, f"holds {len(value):,} points; at most {MAX_LIST} are accepted")
        out = []
        for i, p in enumerate(value):
            sub = f"{key}[{i}]"
            if not isinstance(p, list) or len(p) != 2:
                self.fail(sub, "must be a pair [x, y]", p)
            out.append(
                (self._check_number(f"{sub}[0]", p[0]), self._check_number(f"{sub}[1]", p[1]))
            )
        return tuple(out)

    def table(self, key: str, default: Any = _MISSING) -> Fields:
        """A sub-table as a new :class:`Fields`."""
        value = self.raw(key, default)
        return Fields(value, file=self.file, path=self.where(key), error=self.error)

    def tables(self, key: str) -> list[Fields]:
        """An array of tables (``[[key]]``), each as a :class:`Fields`; missing means empty."""
        value = self.raw(key, [])
        if not isinstance(value, list):
            self.fail(key, "must be an array of tables ([[...]])", value)
        if len(value) > MAX_TABLES:
            self.fail(key, f"holds {len(value):,} tables; at most {MAX_TABLES} are accepted")
        return [
            Fields(v, file=self.file, path=f"{self.where(key)}[{i}]", error=self.error)
            for i, v in enumerate(value)
        ]

    def finish(self) -> None:
        """Fail on any key that was never read, listing the accepted ones."""
        unknown = sorted(set(self.data) - self._read)
        if unknown:
            accepted = ", ".join(sorted(self._read)) or "none"
            self.fail(unknown[0], f"unknown key; this table accepts: {accepted}")


#: Largest TOML input file read [bytes]: the paper's scenarios are about 4 kB.
MAX_FILE_BYTES = 1024 * 1024


#: Deepest nesting of arrays and tables; the format needs 4 (a list of [x, y] points).
MAX_NESTING = 16


def _bracket_depth(text: str) -> int:
    """Deepest nesting of ``[`` and ``{`` in TOML text, outside comments and strings.

    An upper bound is enough here: it refuses a file before the parser recurses into it.
    """
    depth = deepest = 0
    quote = ""
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if quote:
            if ch == "\\" and quote == '"':
                i += 2
                continue
            if ch == quote:
                quote = ""
            elif ch == "\n":
                quote = ""  # an unterminated string: the parser reports it
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            nl = text.find("\n", i)
            i = n if nl < 0 else nl
            continue
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth = max(depth - 1, 0)
        i += 1
    return deepest


def read_toml_file(
    path: str | Path,
    *,
    error: type[InputFileError] = ScenarioError,
    what: str = "a scenario is a few kB of TOML",
) -> tuple[bytes, dict[str, Any]]:
    """Read a small TOML input file with the limits every input file here keeps.

    The file is refused before parsing when it is larger than :data:`MAX_FILE_BYTES`, is not
    UTF-8, or nests arrays or tables deeper than :data:`MAX_NESTING` (the parser recurses
    once per level).

    Args:
        path: the file.
        error: the error class to raise (a :class:`ScenarioError` by default).
        what: what such a file usually holds, for the size message.

    Returns:
        (the file's bytes, the parsed TOML).

    Raises:
        InputFileError: of class ``error``, naming the file: unreadable, too large, not
            UTF-8, nested too deeply or not valid TOML.
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise error(path, "", f"cannot read the file: {e.strerror}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise error(path, "", f"is larger than {MAX_FILE_BYTES:,} bytes; {what}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(path, "", f"not UTF-8 text: {e.reason} at byte {e.start}") from None
    depth = _bracket_depth(text)
    if depth > MAX_NESTING:
        raise error(
            path, "", f"nests arrays or tables {depth} deep; at most {MAX_NESTING} are accepted"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise error(path, "", f"not valid TOML: {e}") from None
    except RecursionError:
        raise error(path, "", "nests arrays or tables too deeply") from None
    return raw, data
