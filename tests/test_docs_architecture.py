"""The layer diagrams of README.md and docs/architecture.md state the import contract of
pyproject.toml: the same layers, in the same order, with the same independent siblings."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _contract_layers() -> list[set[str]]:
    conf = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    (layers,) = [
        c["layers"] for c in conf["tool"]["importlinter"]["contracts"] if c["type"] == "layers"
    ]
    return [{name.strip() for name in layer.split("|")} for layer in layers]


def _diagram_layers(doc: Path) -> list[set[str]]:
    text = doc.read_text(encoding="utf-8")
    block = re.search(r"```\n layer \(top to bottom\).*?\n```", text, re.S)
    assert block is not None, f"{doc}: no layer diagram"
    layers = []
    for line in block.group(0).splitlines()[3:-1]:
        m = re.match(r" ([a-z]+(?:\s+\|\s+[a-z]+)*)\s{2,}", line)
        if m:
            layers.append({name.strip() for name in m.group(1).split("|")})
    return layers


@pytest.mark.parametrize("doc", ["README.md", "docs/architecture.md"])
def test_diagram_matches_the_contract(doc: str) -> None:
    assert _diagram_layers(REPO / doc) == _contract_layers()


def test_every_package_is_in_the_contract() -> None:
    packages = {p.name for p in (REPO / "fieldkit").iterdir() if (p / "__init__.py").exists()}
    modules = {p.stem for p in (REPO / "fieldkit").glob("*.py") if not p.stem.startswith("_")}
    layered = set().union(*_contract_layers())
    assert packages | modules == layered
