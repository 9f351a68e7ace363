"""The import contracts of ``docs/architecture.md``, checked on the source tree.

* The layers contract of ``pyproject.toml`` (``[tool.importlinter]``) is kept: a package
  imports only the layers below it, packages of one layer never import each other.
* Inside every package of fieldkit, its direct children (modules and subpackages, each
  subpackage squashed with everything below it) import each other without a cycle. Imports
  made only under ``if TYPE_CHECKING:`` are left out (grimp's
  ``exclude_type_checking_imports``): they never run, so they cannot make an import cycle.
* The library never imports the tests, and no file of it cites a file outside the
  repository (``PAPER-NOTES``, ``../shared``).
"""

from __future__ import annotations

import itertools
import sys
from collections.abc import Iterator
from pathlib import Path

import grimp
import pytest
from importlinter import cli

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "fieldkit"
OUTSIDE_FILES = ("PAPER-NOTES", "../shared")
"""Names of files outside the repository that the library must not cite."""


@pytest.fixture(scope="module")
def graph() -> grimp.ImportGraph:
    """fieldkit's import graph without ``TYPE_CHECKING``-only imports; external packages
    (``tests`` among them) are nodes of their own."""
    return grimp.build_graph(
        "fieldkit",
        include_external_packages=True,
        exclude_type_checking_imports=True,
        cache_dir=None,
    )


def test_import_linter_contracts_are_kept(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # lint_imports puts the working directory on sys.path; the suite's path is restored after
    monkeypatch.setattr(sys, "path", list(sys.path))
    monkeypatch.chdir(REPO)
    status = cli.lint_imports(
        config_filename=str(REPO / "pyproject.toml"), no_cache=True, no_logo=True
    )
    assert status == cli.EXIT_STATUS_SUCCESS, capsys.readouterr().out


def _packages(graph: grimp.ImportGraph) -> list[str]:
    """fieldkit and every package below it (the modules that have children)."""
    return sorted(
        m for m in graph.modules if m.split(".")[0] == "fieldkit" and graph.find_children(m)
    )


def _edges(graph: grimp.ImportGraph, package: str) -> dict[str, set[str]]:
    """Child -> children of ``package`` it imports (each child squashed with its descendants)."""
    children = sorted(graph.find_children(package))
    return {
        a: {
            b
            for b in children
            if b != a and graph.direct_import_exists(importer=a, imported=b, as_packages=True)
        }
        for a in children
    }


def _cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the directed graph ``edges`` (its nodes in order, the first repeated at
    the end), or None when it is acyclic."""
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    path: list[str] = []

    def visit(node: str) -> Iterator[list[str]]:
        state[node] = 1
        path.append(node)
        for nxt in sorted(edges[node]):
            if state.get(nxt) == 1:
                yield [*path[path.index(nxt) :], nxt]
            elif nxt not in state:
                yield from visit(nxt)
        path.pop()
        state[node] = 2

    for start in sorted(edges):
        if start not in state:
            for found in visit(start):
                return found
    return None


def _example(graph: grimp.ImportGraph, importer: str, imported: str) -> str:
    """One import behind the squashed edge ``importer -> imported``, with its line."""
    for src in sorted({importer} | graph.find_descendants(importer)):
        for dst in sorted(graph.find_modules_directly_imported_by(src)):
            if dst == imported or dst.startswith(imported + "."):
                [detail, *_] = graph.get_import_details(importer=src, imported=dst) or [{}]
                return f"{src}:{detail.get('line_number', '?')} imports {dst}"
    return f"{importer} imports {imported}"


def test_no_import_cycle_between_the_modules_of_a_package(graph: grimp.ImportGraph) -> None:
    cycles = []
    for package in _packages(graph):
        found = _cycle(_edges(graph, package))
        if found is not None:
            steps = [_example(graph, a, b) for a, b in itertools.pairwise(found)]
            cycles.append(f"{package}: " + " -> ".join(found) + "\n    " + "\n    ".join(steps))
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_the_library_never_imports_the_tests(graph: grimp.ImportGraph) -> None:
    importers = (
        graph.find_modules_that_directly_import("tests") if "tests" in graph.modules else set()
    )
    assert not importers, sorted(importers)


def _library_files() -> Iterator[Path]:
    for path in sorted(PACKAGE.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            yield path


def test_the_library_cites_no_file_outside_the_repository() -> None:
    hits = [
        f"{path.relative_to(REPO)}:{i}: {name}"
        for path in _library_files()
        for i, line in enumerate(path.read_bytes().splitlines(), start=1)
        for name in OUTSIDE_FILES
        if name.encode() in line
    ]
    assert not hits, "\n".join(hits)
