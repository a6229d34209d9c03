"""The suite file: which scenario families a sweep draws, how many of each, the seed, the planners.

A suite is a small TOML file::

    format = 1
    name = "default"
    seed = 20261214
    [families.sparse]
    count = 40
    [planners.line]
    kind = "line"

:func:`load_suite` reads and checks it whole before anything is generated; the scenarios
themselves come from :mod:`harness.sweep.generator`.
"""

from __future__ import annotations

import hashlib
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from harness.core.errors import InputFileError, ScenarioError
from harness.core.fields import Fields, is_plain_name
from harness.core.scenario_file import parse_scenario, read_toml_file
from harness.sweep.generator import FAMILIES, generate_scenario

__all__ = [
    "Suite",
    "SuiteError",
    "check_suite_planners",
    # Re-exported for the callers outside this package that draw a suite's scenarios.
    "load_suite",
]

SUITE_FORMAT = 1
#: Most scenarios one suite may generate.
MAX_SUITE_SCENARIOS = 100_000


class SuiteError(InputFileError):
    """A suite file is unreadable or one of its fields is invalid."""


@dataclass(frozen=True)
class Suite:
    """A suite file: which families, how many scenarios of each, the seed, the planners.

    Attributes:
        name: the suite's name (a plain word).
        description: one sentence.
        seed: the suite seed, 0 <= seed < 2**63.
        counts: (family name, count) pairs in file order.
        planners: the ``[planners.NAME]`` tables every scenario carries, as TOML gave them.
        source: the file it was read from.
        digest: SHA-256 of the file's bytes.
    """

    name: str
    description: str
    seed: int
    counts: tuple[tuple[str, int], ...]
    planners: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    source: Path | None = None
    digest: str = ""

    @property
    def total(self) -> int:
        """Number of scenarios the suite generates."""
        return sum(n for _, n in self.counts)

    def members(self) -> list[tuple[str, int]]:
        """(family, index) of every scenario, in suite order."""
        return [(fam, i) for fam, n in self.counts for i in range(n)]


def load_suite(path: str | Path) -> Suite:
    """Read and check a suite file.

    The suite is checked whole, before anything is generated: the file keeps the limits of
    a scenario file (size, nesting), and every planner table is built as a generated
    scenario will carry it (:func:`check_suite_planners`).

    Raises:
        SuiteError: naming the file, the field and the value: unreadable, too large, nested
            too deeply or not TOML, an unknown family (the known ones are listed), a count
            <= 0, a seed that is not a whole number from 0 to 2**63 - 1, a planner name that
            is not a plain word, an unknown planner kind, or any bad planner option.
    """
    path = Path(path)
    raw, data = read_toml_file(path, error=SuiteError, what="a suite is a few lines of TOML")
    from planners import planner_class

    top = Fields(data, file=path, error=SuiteError)
    if top.integer("format") != SUITE_FORMAT:
        top.fail("format", f"this planar2r reads suite format {SUITE_FORMAT}", data["format"])
    name = top.string("name")
    if not is_plain_name(name):
        top.fail("name", "must be a word of 1 to 64 ASCII letters, digits, '-' or '_'", name)
    description = top.string("description", "")
    seed = top.raw("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        top.fail("seed", "must be a whole number from 0 to 2**63 - 1", seed)
    fam_f = top.table("families")
    counts = []
    for fam in fam_f.data:
        if fam not in FAMILIES:
            fam_f.fail(fam, f"unknown family; known families: {', '.join(FAMILIES)}", fam)
        f = fam_f.table(fam)
        counts.append((fam, f.integer("count", minimum=1, maximum=MAX_SUITE_SCENARIOS)))
        f.finish()
    if not counts:
        top.fail("families", "at least one [families.NAME] table is needed")
    total = sum(n for _, n in counts)
    if total > MAX_SUITE_SCENARIOS:
        fam_f.fail("", f"asks for {total:,} scenarios; at most {MAX_SUITE_SCENARIOS:,}")
    plan_f = top.table("planners")
    planners = {}
    for pname in plan_f.data:
        if not is_plain_name(pname):
            plan_f.fail(pname, "a planner name must be a plain word", pname)
        pf = plan_f.table(pname)
        kind = pf.data.get("kind", pname)
        try:
            planner_class(str(kind))
        except KeyError as e:
            pf.fail("kind", str(e.args[0]), kind)
        planners[pname] = dict(pf.data)
    if not planners:
        top.fail("planners", "at least one [planners.NAME] table is needed")
    top.finish()
    suite = Suite(
        name=name,
        description=description,
        seed=int(seed),
        counts=tuple(counts),
        planners=planners,
        source=path,
        digest=hashlib.sha256(raw).hexdigest(),
    )
    check_suite_planners(suite)
    return suite


def check_suite_planners(suite: Suite) -> None:
    """Build every planner table of the suite against a probe: its first family's first
    scenario, drawn as the sweep will draw it but without the reference planner.

    A bad option (an unknown key, a value out of bounds) is then found before any scenario
    is generated, and named in the suite file: the ``planners.NAME.KEY`` of a scenario is
    the same path in the suite.

    Raises:
        SuiteError: naming the suite file, the planner's field and the value.
    """
    from planners import build_planner

    family = suite.counts[0][0]
    probe = generate_scenario(suite, family, 0, reference=False)
    scenario = parse_scenario(tomllib.loads(probe.toml), file=suite.source)
    for name in suite.planners:
        try:
            build_planner(scenario, name)
        except ScenarioError as e:
            raise SuiteError(suite.source, e.field, e.message, value=e.value) from None
