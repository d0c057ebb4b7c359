"""Notebook hygiene, sources in sync, and every lecture executed twice with the same outputs (solutions: in
test_autograder.py)."""

from __future__ import annotations

import time

import nbformat
import pytest
from conftest import (
    ASSIGNMENTS,
    EXERCISES,
    LECTURES,
    ROOT,
    SOLUTIONS,
    browser_missing,
    load_equivalents,
    load_mutants,
    outputs_of,
    read_nb,
)

import nbcheck
import nbsource
from il_course.grading import answer_cells

ALL = LECTURES + SOLUTIONS + EXERCISES


def _rel(p):
    return str(p.relative_to(ROOT))


def test_the_course_has_notebooks():
    assert LECTURES and SOLUTIONS, "no lectures or solutions found"
    assert {p.parent.name for p in EXERCISES} == set(ASSIGNMENTS), "run `make release`"


@pytest.mark.parametrize("path", ALL, ids=_rel)
def test_hygiene(path):
    nb = read_nb(path)
    nbformat.validate(nb)
    assert nb.metadata["kernelspec"]["name"] == "python3"
    assert not nbcheck.cells_with_outputs(nb), \
        f"{_rel(path)} is committed with outputs: strip them (`make notebooks release`)"
    ids = []
    for cell in nb.cells:
        meta = cell.metadata.get("nbgrader")
        if meta is None:
            continue
        assert meta["schema_version"] == 3
        ids.append(meta["grade_id"])
        if meta.get("grade"):
            assert meta.get("points", 0) > 0, f"{meta['grade_id']}: graded cell without points"
        if path in SOLUTIONS and meta.get("solution") and cell.cell_type == "code":
            assert "### BEGIN SOLUTION" in cell.source and "### END SOLUTION" in cell.source
    assert len(ids) == len(set(ids)), f"repeated grade_id in {_rel(path)}"
    if path in LECTURES:
        assert not ids, "lectures are not graded: no nbgrader cells"
    else:
        assert any(c.metadata.get("nbgrader", {}).get("grade") for c in nb.cells)


def test_notebooks_match_their_sources():
    stale = [str(dst.relative_to(ROOT)) for src, dst in nbsource.targets().items()
             if not dst.exists() or dst.read_text() != nbsource.render(src)]
    assert not stale, f"out of date with notebooks/*.py, run `make notebooks`: {stale}"
    built = set(nbsource.targets().values())
    orphans = [_rel(p) for p in LECTURES + SOLUTIONS if p not in built]
    assert not orphans, f"notebooks with no source in notebooks/: {orphans}"


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_every_graded_function_has_three_mutants(assignment):
    mutants = load_mutants(assignment)
    (solution,) = [p for p in SOLUTIONS if p.parent.name == assignment]
    cells = answer_cells(read_nb(solution))
    for m in mutants:
        assert m["cell"] in cells, f"mutant {m['name']}: no answer cell {m['cell']!r}"
    for grade_id in cells:
        n = sum(m["cell"] == grade_id for m in mutants)
        assert n >= 3, f"{assignment}: answer cell {grade_id} has {n} mutants, needs >= 3"


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_every_graded_function_has_an_equivalent(assignment):
    """A correct answer written unlike the reference (loops, einsum, another formulation) must score
    full marks: each graded function has at least one in tests/equivalents/NN_topic.py."""
    (solution,) = [p for p in SOLUTIONS if p.parent.name == assignment]
    cells = answer_cells(read_nb(solution))
    equivalents = load_equivalents(assignment)
    covered = {cell for replaced in equivalents.values() for cell in replaced}
    unknown = covered - set(cells)
    assert not unknown, f"{assignment}: equivalents replace unknown answer cells {sorted(unknown)}"
    missing = [grade_id for grade_id in cells if grade_id not in covered]
    assert not missing, f"{assignment}: no equivalent in tests/equivalents/{assignment}.py for {missing}"


def execute(path):
    from jupyter_client.manager import AsyncKernelManager
    from nbclient import NotebookClient

    nb = read_nb(path)
    start = time.perf_counter()
    # the kernel's transport encrypted, as make lab has it (jupyter/common): no "without encryption" warning
    km = AsyncKernelManager(kernel_name="python3", transport_encryption="auto")
    NotebookClient(nb, km=km, timeout=180, resources={"metadata": {"path": str(path.parent)}}).execute()
    return nb, time.perf_counter() - start


# Each solution runs twice inside tests/test_autograder.py (two submissions of the reference answers in
# one autograde run, their outputs compared), so only the lectures run twice here; and where a browser runs,
# tests/test_browser.py runs each lecture twice instead: in JupyterLab (Run All, as a student does) and
# through nbclient at the same time, with the same comparison of outputs.
@pytest.mark.slow
@pytest.mark.parametrize("path", LECTURES, ids=_rel)
def test_notebook_runs_clean_and_deterministic(path):
    if not browser_missing():
        pytest.skip(f"{_rel(path)} runs twice in tests/test_browser.py (in JupyterLab and through nbclient) where "
                    f"Chromium runs: pytest -p no:xdist tests/test_browser.py -k {path.stem}")
    first, seconds = execute(path)
    second, _ = execute(path)
    print(f"{_rel(path)}: {seconds:.1f} s")
    a, b = outputs_of(first), outputs_of(second)
    assert len(a) == len(b)
    for i, (x, y) in enumerate(zip(a, b)):
        assert x == y, f"{_rel(path)}: output {i} differs between two runs (seed everything)"


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_combined_mutants_cannot_reach_each_other(assignment):
    """The "combine" groups of tests/mutants/NN_topic.json pass the independence check test_autograder.py makes
    before grading (checked here without grading), and every mutant goes into exactly one submission."""
    import test_autograder

    (solution,) = [p for p in SOLUTIONS if p.parent.name == assignment]
    mutants = load_mutants(assignment)
    subs = test_autograder.submissions_of_mutants(assignment, read_nb(solution), mutants, keep_alone=set())
    assert sorted(m["name"] for ms in subs for m in ms) == sorted(m["name"] for m in mutants)
    assert all(len({m["cell"] for m in ms}) == len(ms) for ms in subs), "one mutant per cell in a submission"


def test_a_combine_group_whose_tests_reach_each_other_is_refused(monkeypatch):
    """train_bc's answer calls gaussian_nll, and collect_demos' tests call corrected_fit: a mutant of one would
    make the other's tests fail, so neither pair may share a submission."""
    import test_autograder

    assignment = "02_behavior_cloning"
    if assignment not in ASSIGNMENTS:
        pytest.skip(f"{assignment} is not in this course")
    (solution,) = [p for p in SOLUTIONS if p.parent.name == assignment]
    for group in (["gaussian_nll", "train_bc"], ["collect_demos", "corrected_fit"]):
        monkeypatch.setattr(test_autograder, "load_mutant_groups", lambda a, group=group: [group])
        with pytest.raises(AssertionError, match="so their mutants cannot share a submission"):
            test_autograder.submissions_of_mutants(assignment, read_nb(solution), load_mutants(assignment), set())
