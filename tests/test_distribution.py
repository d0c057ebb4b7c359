"""The student distribution (`make student-dist`): what a graded class gets, with nothing secret
in it, and a grade command that works there on the visible tests."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from conftest import ASSIGNMENTS, ROOT, read_nb

from il_course.distribution import build_student_distribution, find_leaks
from il_course.grading import answer_cells, fill_answers, solution_answer


def make(folder: Path, *targets: str) -> subprocess.CompletedProcess:
    venv = Path(sys.executable).parent.parent
    return subprocess.run(["make", "--no-print-directory", *targets, f"VENV={venv}", "-o", f"{venv}/.installed"],
                          cwd=folder, capture_output=True, text=True)


def test_distribution_ships_nothing_secret(tmp_path):
    proc = make(ROOT, "student-dist", f"STUDENT_DIST={tmp_path / 'student'}")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    dist = tmp_path / "student"
    assert {p.name for p in dist.iterdir()} >= {"lectures", "exercises", "il_course", "environment.txt",
                                               "README.md", "Makefile", "nbgrader_config.py", ".gitignore", "jupyter"}
    ignored = [ln for ln in (dist / ".gitignore").read_text().splitlines() if ln and not ln.startswith("#")]
    assert ".venv/" in ignored and not any("work" in ln for ln in ignored), ignored  # answers are committed
    assert "contents_manager_class" in (dist / "jupyter" / "student" / "jupyter_server_config.json").read_text()
    assert not any((dist / name).exists() for name in ("solutions", "notebooks", "tests", "tools"))
    assert not list(dist.rglob("*.json")) or all("mutants" not in str(p) for p in dist.rglob("*.json"))
    texts = {p: p.read_text() for p in dist.rglob("*") if p.is_file() and p.suffix in (".ipynb", ".py", ".md", "")}
    for path, text in texts.items():
        if "il_course" not in path.relative_to(dist).parts[:1]:
            assert "HIDDEN TESTS" not in text and "BEGIN SOLUTION" not in text, path
    # no reference answer: no file holds more than two thirds of the distinctive lines of a solution
    # block (a lecture or il_course may share a few lines of plumbing with an answer)
    for sol in sorted((ROOT / "solutions").glob("*/*.ipynb")):
        for grade_id, cell in answer_cells(read_nb(sol)).items():
            body = solution_answer(cell.source.split("### BEGIN SOLUTION", 1)[-1].split("### END SOLUTION")[0])
            lines = [ln.strip() for ln in body.splitlines() if len(ln.strip()) >= 25 and not ln.strip().startswith("#")]
            for path, text in texts.items():
                shown = [ln for ln in lines if ln in text]
                assert len(shown) < 2 or 3 * len(shown) <= 2 * len(lines), f"{path} holds the answer {grade_id}: {shown}"
    assert find_leaks(dist, ROOT) == []
    # the exercises are the released ones
    for assignment in ASSIGNMENTS:
        for nb in (ROOT / "exercises" / assignment).glob("*.ipynb"):
            assert (dist / "exercises" / assignment / nb.name).read_bytes() == nb.read_bytes()


def test_build_refuses_leaks(tmp_path):
    dist = build_student_distribution(ROOT, tmp_path / "student")
    shutil.copytree(ROOT / "solutions", dist / "exercises" / "leaked")
    assert any("BEGIN SOLUTION" in leak or "reference answer" in leak for leak in find_leaks(dist, ROOT))
    with pytest.raises(ValueError, match="pick a folder of its own"):
        build_student_distribution(ROOT, ROOT / "exercises")


@pytest.mark.slow
def test_student_grade_command_runs_the_visible_tests(tmp_path):
    """The student edition's workflow: `make lab` makes the copies in work/ first (its JupyterLab the
    student's: released folders read-only), a copy is answered and checked with the command the exercise
    names, `make check NB=work/NN_topic.ipynb`, and the released exercise stays as it was."""
    dist = build_student_distribution(ROOT, tmp_path / "student")
    assignment = ASSIGNMENTS[0]
    (release,) = (dist / "exercises" / assignment).glob("*.ipynb")
    released = release.read_bytes()
    planned = make(dist, "-n", "lab").stdout  # (what `make lab` runs, without starting a server)
    assert "mkdir -p work" in planned and "jupyter/student" in planned and "jupyter lab" in planned, planned
    made = make(dist, "work")
    assert made.returncode == 0, made.stdout + made.stderr
    copies = sorted(p.name for p in (dist / "work").glob("*.ipynb"))
    assert copies == sorted(p.name for p in (dist / "exercises").glob("*/*.ipynb")), copies
    assert f"new exercise: work/{release.name}" in made.stdout
    nb_path = dist / "work" / release.name
    solution = read_nb(ROOT / "solutions" / assignment / release.name)
    nbformat.write(fill_answers(read_nb(nb_path), solution), nb_path)
    assert make(dist, "work").stdout == "", "make work touched an existing copy"

    proc = make(dist, "check", f"NB=work/{release.name}")  # the command the exercise names
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "visible tests only" in proc.stdout
    assert not proc.stderr.strip(), f"grading an honest answer warns:\n{proc.stderr[-3000:]}"  # (SQLAlchemy, ...)
    total = [line for line in proc.stdout.splitlines() if line.startswith("total")][0]
    got, _, full = total.split()[1:4]
    assert got == full and float(full) > 0, proc.stdout
    assert release.read_bytes() == released
    result = subprocess.run([sys.executable, "-m", "il_course", "grade", f"work/{release.name}", "--json"], cwd=dist,
                            capture_output=True, text=True)
    assert json.loads(result.stdout)["tests"] == "exercises"
