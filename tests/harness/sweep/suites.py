"""Suite files for the sweep tests, written from their parts."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

#: The straight line with its default options: the quickest planner table.
LINE = '[planners.line]\nkind = "line"\n'


def suite_text(name: str, seed: int | str, families: Mapping[str, int], planners: str) -> str:
    """A suite file's text: its header, a ``[families.F]`` table with its count for each
    family in order, then ``planners`` (``[planners.NAME]`` tables, as TOML text)."""
    head = f'format = 1\nname = "{name}"\nseed = {seed}\n'
    return head + "".join(f"[families.{f}]\ncount = {n}\n" for f, n in families.items()) + planners


def write_suite(
    path: Path, name: str, seed: int | str, families: Mapping[str, int], planners: str
) -> Path:
    """Write :func:`suite_text` to ``path``; returns ``path``."""
    path.write_text(suite_text(name, seed, families, planners), encoding="utf-8")
    return path
