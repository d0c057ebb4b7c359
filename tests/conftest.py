"""Shared fixtures: the course's folders and its notebooks."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

LECTURES = sorted((ROOT / "lectures").glob("*.ipynb"))
SOLUTIONS = sorted((ROOT / "solutions").glob("*/*.ipynb"))
EXERCISES = sorted((ROOT / "exercises").glob("*/*.ipynb"))
ASSIGNMENTS = sorted(p.parent.name for p in SOLUTIONS)


def read_nb(path: Path) -> nbformat.NotebookNode:
    return nbformat.read(path, as_version=4)


def load_mutants(assignment: str) -> list[dict]:
    """The common wrong answers of an assignment (tests/mutants/NN_topic.json), validated."""
    path = ROOT / "tests" / "mutants" / f"{assignment}.json"
    data = json.loads(path.read_text())
    mutants = data["mutants"]
    for m in mutants:
        missing = {"name", "cell", "why"} - m.keys()
        assert not missing, f"{path.name}: mutant {m.get('name')} lacks {missing}"
        assert ("replace" in m) != ("code" in m), f"{path.name}: {m['name']} needs replace or code"
    names = [m["name"] for m in mutants]
    assert len(set(names)) == len(names), f"{path.name}: mutant names repeat"
    return mutants


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT
