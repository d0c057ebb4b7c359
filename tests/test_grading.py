"""`python -m il_course grade` (the notebook source builder: tests/test_sources.py)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import nbformat
import pytest
from conftest import ASSIGNMENTS, ROOT, read_nb

from il_course.grading import answer_cells, assignment_of, fill_answers, solution_answer


def run_cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "il_course", *args], cwd=cwd,
                          capture_output=True, text=True)


@pytest.mark.slow
def test_grade_cli_scores_the_untouched_release_zero():
    """The table of `python -m il_course grade` (the CLI's --json on a solved notebook, with the course's
    hidden tests: test_grading_reuses_a_cached_release...; on visible tests only: tests/test_student_ci.py)."""
    rel_path = next((ROOT / "exercises" / ASSIGNMENTS[0]).glob("*.ipynb"))
    proc = run_cli("grade", str(rel_path))
    assert proc.returncode == 0, proc.stderr
    assert "NotImplementedError" in proc.stdout
    total = [line for line in proc.stdout.splitlines() if line.startswith("total")][0]
    assert total.split()[1] == "0", proc.stdout


def test_grade_cli_explains_bad_input(tmp_path):
    proc = run_cli("grade", str(tmp_path / "missing.ipynb"))
    assert proc.returncode == 2 and "no notebook at" in proc.stderr

    junk = tmp_path / "01_whatever.ipynb"
    junk.write_text("{not json")
    proc = run_cli("grade", str(junk), "--course", str(ROOT))
    assert proc.returncode == 2 and "not a readable notebook" in proc.stderr

    other = tmp_path / "homework.ipynb"
    nbformat.write(nbformat.v4.new_notebook(), other)
    proc = run_cli("grade", str(other), "--course", str(ROOT))
    assert proc.returncode == 2 and "--assignment" in proc.stderr


def test_assignment_found_from_name(tmp_path):
    a = ASSIGNMENTS[0]
    assert assignment_of(tmp_path / f"{a}.ipynb", ROOT) == a
    assert assignment_of(tmp_path / f"{a}-checkpoint.ipynb", ROOT) == a
    assert assignment_of(tmp_path / a / "renamed.ipynb", ROOT) == a


def test_fill_answers_takes_solution_code_without_markers():
    a = ASSIGNMENTS[0]
    sol = read_nb(next((ROOT / "solutions" / a).glob("*.ipynb")))
    rel = read_nb(next((ROOT / "exercises" / a).glob("*.ipynb")))
    filled = answer_cells(fill_answers(rel, sol))
    for grade_id, cell in answer_cells(sol).items():
        assert filled[grade_id].source == solution_answer(cell.source)
        assert "BEGIN SOLUTION" not in filled[grade_id].source
    with pytest.raises(KeyError, match="no answer cell"):
        fill_answers(rel, sol, {"no_such_cell": "pass"})


@pytest.mark.slow
def test_grade_cli_without_solutions_runs_the_visible_tests(tmp_path):
    """A student's checkout that has only exercises/ still grades, on the visible tests."""
    assignment = ASSIGNMENTS[0]
    course = tmp_path / "student-repo"
    shutil.copytree(ROOT / "exercises" / assignment, course / "exercises" / assignment)
    shutil.copy(ROOT / "nbgrader_config.py", course)
    rel_path = next((course / "exercises" / assignment).glob("*.ipynb"))
    sol = read_nb(ROOT / "solutions" / assignment / rel_path.name)
    nbformat.write(fill_answers(read_nb(rel_path), sol), rel_path)

    proc = run_cli("grade", str(rel_path), cwd=course)  # its --json: tests/test_student_ci.py
    assert proc.returncode == 0, proc.stderr
    assert "visible tests only" in proc.stdout
    total = [line for line in proc.stdout.splitlines() if line.startswith("total")][0].split()
    assert total[1] == total[3] != "0", proc.stdout  # the solution: full marks on the visible tests


@pytest.mark.slow
def test_grading_reuses_a_cached_release_until_the_assignment_changes(tmp_path, monkeypatch):
    """`make check` releases the assignment once per version of it (nbgrader generate_assignment takes
    seconds): the second grade copies the cached release, and an edited solution gets a release of its own.
    The first grade is the CLI's (`python -m il_course grade --json`) on a solved notebook saved under
    another name, graded with the hidden tests."""
    from il_course.grading import grade_notebook, released_course

    assignment = "08_maxent_irl" if "08_maxent_irl" in ASSIGNMENTS else ASSIGNMENTS[0]
    course = tmp_path / "course"
    course.mkdir()
    for name in ("nbgrader_config.py", "pyproject.toml"):
        shutil.copy2(ROOT / name, course / name)
    shutil.copytree(ROOT / "solutions" / assignment, course / "solutions" / assignment)
    shutil.copytree(ROOT / "exercises" / assignment, course / "exercises" / assignment)
    cache = tmp_path / "cache"
    monkeypatch.setenv("IL_COURSE_CACHE", str(cache))
    (rel_path,) = (course / "exercises" / assignment).glob("*.ipynb")
    solved = tmp_path / f"{assignment} (1).ipynb"  # a renamed download still finds its assignment
    nbformat.write(fill_answers(read_nb(rel_path), read_nb(course / "solutions" / assignment / rel_path.name)), solved)

    proc = run_cli("grade", str(solved), "--json", "--course", str(course))
    assert proc.returncode == 0, proc.stderr
    first = json.loads(proc.stdout)
    assert first["assignment"] == assignment and first["tests"] == "solutions"
    assert first["score"] == first["max_score"] > 0 and all(c["error"] is None for c in first["cells"])
    (entry,) = (cache / "releases").iterdir()
    assert oct((cache / "releases").parent.stat().st_mode & 0o777) == oct(0o700)  # it holds the reference answers
    stamp = (entry / "gradebook.db").stat().st_mtime_ns
    again, tests = grade_notebook(solved, course_root=course)
    assert tests == "solutions" and [(c["grade_id"], c["score"]) for c in first["cells"]] == \
        [(c.grade_id, c.score) for c in again.cells]
    assert [p.name for p in (cache / "releases").iterdir()] == [entry.name]
    assert (entry / "gradebook.db").stat().st_mtime_ns == stamp  # copied, never written to

    # the instructor edits the assignment: a release of its own (what grade_notebook grades with)
    solution = course / "solutions" / assignment / rel_path.name
    solution.write_text(solution.read_text().replace("## ", "## (edited) ", 1))
    edited = released_course(tmp_path / "edited", assignment, course_root=course, notebooks=[rel_path.name])
    assert len(list((cache / "releases").iterdir())) == 2
    assert "(edited)" in (edited.root / "exercises" / assignment / rel_path.name).read_text()


def test_the_release_cache_can_be_moved_or_turned_off(monkeypatch, tmp_path):
    from il_course.grading import _release_cache

    monkeypatch.setenv("IL_COURSE_CACHE", "off")
    assert _release_cache() is None
    monkeypatch.setenv("IL_COURSE_CACHE", str(tmp_path))
    assert _release_cache() == tmp_path / "releases"
    monkeypatch.delenv("IL_COURSE_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert _release_cache() == tmp_path / "xdg" / "il_course" / "releases"
