"""Shared fixtures: the course's folders and its notebooks."""

from __future__ import annotations

import json
import os
import re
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


def load_mutant_groups(assignment: str) -> list[list[str]]:
    """The answer cells whose mutants may share one submission (``"combine"`` in tests/mutants/NN_topic.json):
    groups of cells such that no cell's tests or answer reach another cell of its group, so one mutant of each
    loses points in its own tests (``test_<cell>...``) exactly as it would alone. tests/test_autograder.py checks
    that independence from the sources before it grades."""
    path = ROOT / "tests" / "mutants" / f"{assignment}.json"
    groups = json.loads(path.read_text()).get("combine", [])
    cells = [c for g in groups for c in g]
    assert len(cells) == len(set(cells)), f"{path.name}: a cell is in two combine groups"
    assert all(len(g) >= 2 for g in groups), f"{path.name}: a combine group needs at least two cells"
    return [list(g) for g in groups]


_EQUIVALENT = re.compile(r"^# %% equivalent=(\S+) cell=(\S+)\s*$")


def load_equivalents(assignment: str) -> dict[str, dict[str, str]]:
    """Correct answers written differently from the reference (tests/equivalents/NN_topic.py):
    {name: {answer cell grade_id: source}}. Each must score full marks.

    The file is cells of Python; a cell starts with ``# %% equivalent=NAME cell=GRADE_ID``. Cells
    that share a NAME form one submission (for answers that span several functions); every other
    answer cell of that submission keeps the reference solution.
    """
    path = ROOT / "tests" / "equivalents" / f"{assignment}.py"
    if not path.exists():
        return {}
    out: dict[str, dict[str, str]] = {}
    current, lines = None, []

    def flush():
        if current is not None:
            name, cell = current
            assert cell not in out.setdefault(name, {}), f"{path.name}: {name} replaces {cell} twice"
            out[name][cell] = "\n".join(lines).strip("\n") + "\n"

    for number, line in enumerate(path.read_text().splitlines(), start=1):
        match = _EQUIVALENT.match(line)
        if match:
            flush()
            current, lines = match.groups(), []
        elif line.startswith("# %%"):
            raise AssertionError(f"{path.name}:{number}: a cell marker is '# %% equivalent=NAME cell=GRADE_ID'")
        elif current is not None:
            lines.append(line)
    flush()
    return out


_VOLATILE = re.compile(r"0x[0-9a-f]{6,}")


def outputs_of(nb: nbformat.NotebookNode) -> list:
    """What must be the same on every run: stdout, results and figures (not stderr: progress bars)."""
    out = []
    for cell in nb.cells:
        # a cell's stdout may arrive in any number of chunks: compare it whole
        out.append(_VOLATILE.sub("0x?", "".join(o.text for o in cell.get("outputs", [])
                                                if o.output_type == "stream" and o.name == "stdout")))
        for o in cell.get("outputs", []):
            if o.output_type in ("execute_result", "display_data"):
                data = o.get("data", {})
                out.append({k: _VOLATILE.sub("0x?", str(v)) for k, v in data.items()
                            if k in ("text/plain", "image/png")})
    return out


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


# The browser tests (tests/test_browser.py) drive Debian's chromium through playwright's Python package.
CHROMIUM = Path(os.environ.get("IL_COURSE_CHROMIUM", "/usr/bin/chromium"))


def browser_missing() -> str | None:
    """Why the browser tests cannot run here (None: they can)."""
    import importlib.util

    if importlib.util.find_spec("playwright") is None:
        return "the playwright package is not installed (it is pinned in environment.txt: `make venv`)"
    if not (CHROMIUM.is_file() and os.access(CHROMIUM, os.X_OK)):
        return f"no Chromium at {CHROMIUM} (Debian: `apt-get install chromium`; or set IL_COURSE_CHROMIUM)"
    return None


# Wall seconds of the longest tests in a full `make test` (2 workers, this course's 2-core machine), longest
# first: the order they start in. The autograder runs: the last full run's times scaled by their numbers of
# submissions since mutants share submissions (02 218 s x 13/21, 06 161 x 17/22, 07 190 x 16/25, 04 112 x
# 20/27); 01, 03, 05 and 08 were each under 112 s. A slow test not named here counts as SLOW_DEFAULT seconds.
EXPECTED_SECONDS = {
    "tests/test_autograder.py::test_autograder[02": 135,
    "tests/test_autograder.py::test_autograder[06": 124,
    "tests/test_autograder.py::test_autograder[07": 122,
    "tests/test_sandbox.py::": 115,
    "tests/test_autograder.py::test_autograder[04": 83,
    "tests/test_autograder.py::test_autograder[05": 75,
    "tests/test_autograder.py::test_autograder[08": 68,
    "tests/test_autograder.py::test_autograder[03": 66,
    "tests/test_notebooks.py::test_notebook_runs_clean_and_deterministic": 60,
    "tests/test_autograder.py::test_autograder[01": 46,
}
SLOW_DEFAULT = 30


def expected_seconds(nodeid: str, slow: bool) -> float:
    for prefix, seconds in EXPECTED_SECONDS.items():
        if nodeid.startswith(prefix):
            return seconds
    return SLOW_DEFAULT if slow else 0


def pytest_collection_modifyitems(config, items):
    """Slow tests (notebooks, nbgrader runs) first, the longest first: with `pytest -n 2 --dist loadgroup` the
    long ones start at once, each worker takes the next longest when it is free (the longest-first rule keeps
    the two workers' totals close), and the quick package tests fill the gaps at the end, instead of one long
    test starting last. (loadgroup sends an xdist_group, the browser tests, as one unit before the rest.)"""
    items.sort(key=lambda item: -expected_seconds(item.nodeid, item.get_closest_marker("slow") is not None))
