"""pyproject.toml names the distribution of every third-party module the code imports, and no more.

The imports are read from the source with :mod:`ast` (module level, inside functions, under
``TYPE_CHECKING``, and string-literal calls of ``importlib.import_module``,
``pytest.importorskip`` and ``__import__``); a module maps to its distributions through the
installed packages' metadata, so ``serial`` needs ``pyserial`` and ``PIL`` needs ``pillow``.
The package (``harness``, ``planners``, ``hw``) may use the core dependencies and the feature
extras; the tests and the speed benchmarks may use the core dependencies and the ``test``
extra.
"""

from __future__ import annotations

import ast
import functools
import re
import sys
import tomllib
from collections.abc import Iterable, Iterator, Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import pytest
from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parent.parent
PROJECT = "planar2r"
PACKAGE_FOLDERS = ("harness", "planners", "hw")
TEST_FOLDERS = ("tests", "benchmarks")
FIRST_PARTY = frozenset({*PACKAGE_FOLDERS, *TEST_FOLDERS})
#: Extras for working on the project, not features of the package.
TOOL_EXTRAS = frozenset({"test", "dev", "all"})
IMPORT_CALLS = frozenset({"import_module", "importorskip", "__import__"})
LOCKS = ("requirements.lock", "requirements-nodeps.lock")

#: Named in pyproject.toml and imported nowhere, and why each is needed all the same.
RUNTIME_ONLY: dict[str, str] = {
    "dask": "its `dask` command (with distributed's `scheduler` and `worker`) starts the "
    "cluster that `harness sweep --scheduler` joins; the sweep records its version",
    "pytest-benchmark": "a pytest plugin: the `benchmark` fixture of benchmarks/ and the "
    "--benchmark-disable option in pytest's addopts",
    "pytest-xdist": "a pytest plugin: `make test` runs the suite on two workers (-n), and the "
    "simulated boards' tests share one worker through its xdist_group mark (tests/hw)",
    "ruff": "the linter and formatter that `make check` runs",
    "mypy": "the type checker that `make check` runs",
}

#: Imported by the package but deliberately not named in pyproject.toml: pip would have to
#: satisfy their metadata, which clashes with the pinned packages, so `make setup` installs
#: them with --no-deps from requirements-nodeps.lock.
NO_DEPS: dict[str, str] = {
    "mealpy": "its metadata caps numpy at 1.26.0, and the project runs on numpy 2",
    "opytimizer": "its metadata pulls in pylint, pre-commit, plotly and more it does not use",
}


def canonical(name: str) -> str:
    """A distribution name in PEP 503's normal form (``PyYAML`` -> ``pyyaml``)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def _called_name(func: ast.expr) -> str | None:
    if isinstance(func, ast.Name):
        return func.id
    if isinstance(func, ast.Attribute):
        return func.attr
    return None


def imported_modules(source: str, filename: str) -> Iterator[tuple[str, int]]:
    """The top-level module name and the line of every absolute import in ``source``."""
    for node in ast.walk(ast.parse(source, filename)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module] if node.level == 0 and node.module else []
        elif (
            isinstance(node, ast.Call)
            and _called_name(node.func) in IMPORT_CALLS
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
            and not node.args[0].value.startswith(".")
        ):
            names = [node.args[0].value]
        else:
            continue
        for name in names:
            yield name.partition(".")[0], node.lineno


@functools.cache
def third_party_imports(folders: tuple[str, ...]) -> dict[str, list[str]]:
    """Each third-party module imported under ``folders``, with every ``file:line`` that does."""
    found: dict[str, list[str]] = {}
    for folder in folders:
        for path in sorted((ROOT / folder).rglob("*.py")):
            where = path.relative_to(ROOT).as_posix()
            for module, line in imported_modules(path.read_text(encoding="utf-8"), where):
                if module in sys.stdlib_module_names or module in FIRST_PARTY:
                    continue
                found.setdefault(module, []).append(f"{where}:{line}")
    return found


@functools.cache
def _installed() -> Mapping[str, list[str]]:
    return metadata.packages_distributions()


def distributions_of(module: str) -> set[str]:
    """The installed distributions that provide ``module`` (its own name when none does)."""
    return {canonical(name) for name in _installed().get(module, [module])}


@functools.cache
def _project() -> dict[str, Any]:
    with (ROOT / "pyproject.toml").open("rb") as file:
        project: dict[str, Any] = tomllib.load(file)["project"]
    return project


def extras() -> list[str]:
    """The names of pyproject.toml's extras."""
    return list(_project().get("optional-dependencies", {}))


def requirements(groups: Iterable[str | None]) -> list[Requirement]:
    """The requirements of the given groups (None: the core dependencies), the project's own
    extras among them expanded (``planar2r[sweep]`` stands for the ``sweep`` extra)."""
    found: list[Requirement] = []
    todo, seen = list(groups), set[str | None]()
    while todo:
        group = todo.pop()
        if group in seen:
            continue
        seen.add(group)
        table = _project()
        texts = table["dependencies"] if group is None else table["optional-dependencies"][group]
        for text in texts:
            requirement = Requirement(text)
            if canonical(requirement.name) == PROJECT:
                todo.extend(sorted(requirement.extras))
            else:
                found.append(requirement)
    return found


def named(groups: Iterable[str | None]) -> set[str]:
    """The canonical distribution names the given groups require."""
    return {canonical(requirement.name) for requirement in requirements(groups)}


def pins(lock: str) -> dict[str, str]:
    """Distribution (canonical name) -> pinned version, from one lock file."""
    found: dict[str, str] = {}
    for line in (ROOT / lock).read_text(encoding="utf-8").splitlines():
        text = line.partition("#")[0].strip()
        if text:
            name, separator, version = text.partition("==")
            assert separator, f"{lock}: {line!r} is not NAME==VERSION"
            found[canonical(name)] = version.strip()
    return found


FEATURES: list[str | None] = [None, *(e for e in extras() if e not in TOOL_EXTRAS)]


def test_the_scan_finds_every_kind_of_import() -> None:
    source = (
        "from __future__ import annotations\n"
        "import importlib, os.path\n"
        "import alpha.sub as a\n"
        "from beta.x import y\n"
        "from . import sibling\n"
        "from .gamma import z\n"
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n"
        "    from delta import Kind\n"
        "def lazy():\n"
        "    import epsilon\n"
        "    importlib.import_module('zeta.deep')\n"
        "    importlib.import_module('.relative', 'pkg')\n"
        "    importlib.import_module(name)\n"
        "eta = pytest.importorskip('eta')\n"
        "__import__('theta')\n"
        "call('iota')\n"
    )
    found = sorted(imported_modules(source, "<example>"))
    assert found == [
        ("__future__", 1),
        ("alpha", 3),
        ("beta", 4),
        ("delta", 9),
        ("epsilon", 11),
        ("eta", 15),
        ("importlib", 2),
        ("os", 2),
        ("theta", 16),
        ("typing", 7),
        ("zeta", 12),
    ]


@pytest.mark.parametrize(
    ("folders", "groups", "scope"),
    [
        (PACKAGE_FOLDERS, FEATURES, "dependencies and feature extras"),
        (TEST_FOLDERS, [None, "test"], "dependencies and test extra"),
    ],
    ids=["package", "tests"],
)
def test_every_imported_distribution_is_named(
    folders: tuple[str, ...], groups: list[str | None], scope: str
) -> None:
    allowed = named(groups) | set(NO_DEPS)
    missing = [
        f"{module} (imported at {where[0]}"
        + (f" and {len(where) - 1} more places" if len(where) > 1 else "")
        + f") comes from {' or '.join(sorted(distributions_of(module)))}, "
        f"which pyproject.toml's {scope} do not name"
        for module, where in sorted(third_party_imports(folders).items())
        if not distributions_of(module) & allowed
    ]
    assert not missing, "\n".join(missing)


def test_every_named_distribution_is_imported_or_explained() -> None:
    imported = {
        name
        for module in third_party_imports(PACKAGE_FOLDERS + TEST_FOLDERS)
        for name in distributions_of(module)
    }
    everything = named([None, *extras()])
    unused = sorted(everything - imported - set(RUNTIME_ONLY))
    assert not unused, f"pyproject.toml names {unused}, which no module imports"
    stale = sorted(set(RUNTIME_ONLY) - everything)
    assert not stale, f"RUNTIME_ONLY explains {stale}, which pyproject.toml does not name"
    imported_after_all = sorted(set(RUNTIME_ONLY) & imported)
    assert not imported_after_all, f"{imported_after_all} are imported: not runtime-only"


def test_the_no_deps_packages_come_from_their_own_lock() -> None:
    nodeps = pins("requirements-nodeps.lock")
    imported = {
        name for module in third_party_imports(PACKAGE_FOLDERS) for name in distributions_of(module)
    }
    everything = named([None, *extras()])
    for name in NO_DEPS:
        assert name in nodeps, f"{name} is not pinned in requirements-nodeps.lock"
        assert name not in everything, f"pyproject.toml names {name}, yet {NO_DEPS[name]}"
        assert name in imported, f"NO_DEPS lists {name}, which the package does not import"


def test_every_requirement_admits_its_pinned_version() -> None:
    pinned = {name: version for lock in LOCKS for name, version in pins(lock).items()}
    wrong = []
    for requirement in requirements([None, *extras()]):
        name = canonical(requirement.name)
        if name not in pinned:
            wrong.append(f"{requirement} is pinned in neither {' nor '.join(LOCKS)}")
        elif not requirement.specifier.contains(pinned[name], prereleases=True):
            wrong.append(f"{requirement} excludes the pinned {name}=={pinned[name]}")
    assert not wrong, "\n".join(wrong)


def test_the_all_extra_holds_every_other_extra() -> None:
    assert "all" in extras()
    everything = named([None, *extras()])
    assert named([None, "all"]) == everything
