"""Grading at class scale, through the real `make grade` on a throw-away course: parallel workers
(`JOBS=2`) give the serial run's gradebook exactly, into SQLite (merged from the workers' private
copies) and into a real PostgreSQL server that the test starts and stops itself (`DB=...`), with
both workers writing at once. The class is as small as proves it (assignment 01): a solution, a
blank, a mutant and a corrupt upload; the 200-submission run is `make bench`
(benchmarks/bench_scale.py). Every submission also changes what a submission's cells can reach (a
builtin, a module attribute, sys.modules, the environment, files in its folder, /tmp and its home)
after printing what it finds of that: each run (serial, and two workers, whichever worker takes which
submission: three submissions on two workers, so one of them grades two in a row) proves that nothing
of one submission reaches the next one its grader process grades."""

from __future__ import annotations

import copy
import csv
import os
import shutil
from pathlib import Path
from types import SimpleNamespace

import nbformat
import pytest
from classroom import gradebook_rows, kinds, make, make_course, submissions, submit
from conftest import ASSIGNMENTS
from postgres import REQUIRE_ENV, PostgresServer, server_binaries

from il_course.grading import grade_course

pytestmark = pytest.mark.slow

ASSIGNMENT = ASSIGNMENTS[0]  # 01: the fastest to grade
SPY = 'import os\nprint("database seen by the submission:", os.environ.get("IL_COURSE_DB"), os.environ.get("PGHOST"))'


LEAK = '''import builtins, os, sys
import numpy
import il_course.checks
seen = {"builtins": hasattr(builtins, "LEAKED"), "module": hasattr(il_course.checks, "LEAKED"),
        "numpy": hasattr(numpy, "LEAKED"), "sys.modules": "leaked_module" in sys.modules,
        "environ": "LEAKED" in os.environ,
        "files": [p for p in ("leaked.txt", "/tmp/leaked.txt", os.path.expanduser("~/leaked.txt")) if os.path.exists(p)]}
print("left by an earlier submission:", seen)
builtins.LEAKED = il_course.checks.LEAKED = numpy.LEAKED = True
sys.modules["leaked_module"] = sys
os.environ["LEAKED"] = "1"
for p in ("leaked.txt", "/tmp/leaked.txt", os.path.expanduser("~/leaked.txt")):
    open(p, "w").write("left behind")'''
CLEAN = ("left by an earlier submission: {'builtins': False, 'module': False, 'numpy': False, 'sys.modules': False, "
         "'environ': False, 'files': []}")


def _csv(path: Path) -> list[dict]:
    with open(path) as f:
        return sorted(csv.DictReader(f), key=lambda r: (r["assignment"], r["student_id"]))


def _assert_nothing_leaked(course: Path) -> None:
    """Each graded submission found nothing of another one (its first LEAK cell); s001's second LEAK
    cell, in the same submission, finds the files its first one wrote: the check can fail."""
    for student in ("s001", "s002", "s003"):
        nb = nbformat.read(course / "autograded" / student / ASSIGNMENT / f"{ASSIGNMENT}.ipynb", as_version=4)
        texts = ["".join(o.get("text", "") for o in c.outputs) for c in nb.cells if c.source == LEAK]
        assert texts and texts[0].startswith(CLEAN), (student, texts)
        if student == "s001":
            assert "'builtins': False" in texts[1] and \
                "'files': ['leaked.txt', '/tmp/leaked.txt', '/tmp/home/leaked.txt']" in texts[1], texts


def _spy_output(course: Path, student: str) -> str:
    nb = nbformat.read(course / "autograded" / student / ASSIGNMENT / f"{ASSIGNMENT}.ipynb", as_version=4)
    (cell,) = [c for c in nb.cells if c.cell_type == "code" and c.source == SPY]
    return "".join(o.get("text", "") for o in cell.outputs)


@pytest.fixture(scope="module")
def klass(tmp_path_factory):
    """The class, submitted but not graded (``template``), and its serial `make grade`."""
    base = tmp_path_factory.mktemp("scale")
    course = make_course(base / "template", ASSIGNMENT)
    subs = submissions(course, ASSIGNMENT, kinds(3, 1))  # s001 solution, s002 blank, s003 a mutant
    for student, extra in (("s001", [LEAK, LEAK]), ("s002", [LEAK]), ("s003", [SPY, LEAK])):
        (name, nb), = subs[student].items()
        nb = copy.deepcopy(nb)
        nb.cells[1:1] = [nbformat.v4.new_code_cell(x) for x in extra]  # s003 also prints what it sees of the database
        subs[student] = {name: nb}
    submit(course.root, ASSIGNMENT, subs)
    corrupt = course.root / "submitted" / "s004" / ASSIGNMENT
    corrupt.mkdir(parents=True)
    (corrupt / name).write_text('{"cells": [')  # a truncated upload: nbgrader cannot process it
    serial = base / "serial"
    shutil.copytree(course.root, serial)
    proc = make(serial, "grade")
    assert proc.returncode == 2, proc.stdout + proc.stderr[-3000:]  # s004 could not be graded
    rows = gradebook_rows(f"sqlite:///{serial / 'gradebook.db'}")
    scores = {r["student_id"]: r["score"] for r in _csv(serial / "grades.csv")}
    assert float(scores["s001"]) > float(scores["s003"]) > float(scores["s002"]) == 0 and scores["s004"] == ""
    _assert_nothing_leaked(serial)
    return SimpleNamespace(template=course.root, rows=rows, csv=_csv(serial / "grades.csv"), name=name)


def test_parallel_grading_gives_the_serial_gradebook(klass, tmp_path):
    course = tmp_path / "course"
    shutil.copytree(klass.template, course)
    proc = make(course, "grade", "JOBS=2")
    assert proc.returncode == 2, proc.stdout + proc.stderr[-3000:]
    assert "in 2 workers" in proc.stdout
    per_worker = [line for line in proc.stdout.splitlines() if line.startswith("graded per worker")][0]
    assert "worker 1: 0" not in per_worker and "worker 2: 0" not in per_worker, per_worker
    assert f"error: submitted/s004/{ASSIGNMENT}/ could not be graded" in proc.stdout
    assert gradebook_rows(f"sqlite:///{course / 'gradebook.db'}") == klass.rows
    assert _csv(course / "grades.csv") == klass.csv
    assert not list(course.glob("*.db-journal")) and {p.name for p in course.glob("*.db")} == {"gradebook.db"}
    _assert_nothing_leaked(course)

    again = make(course, "grade", "JOBS=2")  # already graded: skipped, as in a serial run
    assert (again.stdout + again.stderr).count("Skipping existing assignment") == 3, again.stderr[-3000:]
    assert gradebook_rows(f"sqlite:///{course / 'gradebook.db'}") == klass.rows


def test_jobs_must_be_a_positive_number(tmp_path, capsys):
    assert grade_course(tmp_path, jobs=0) == 2
    assert "JOBS must be a positive number of worker processes, got 0" in capsys.readouterr().out


@pytest.fixture(scope="module")
def postgres():
    if server_binaries() is None:
        if os.environ.get(REQUIRE_ENV):
            raise RuntimeError(f"{REQUIRE_ENV} is set but there is no PostgreSQL server here "
                               "(apt-get install postgresql)")
        pytest.skip("no PostgreSQL server binaries here (Debian: apt-get install postgresql)")
    with PostgresServer() as server:
        yield server


def test_postgres_gradebook_with_parallel_workers(klass, postgres, tmp_path):
    """Release, grade (two workers writing at once) and export through one setting, DB=...: the
    gradebook holds exactly the rows of the serial SQLite run, no SQLite file is made, and the
    database URL never reaches a submission (the sandbox's environment is its own)."""
    url = postgres.create_database("gradebook")
    course = make_course(tmp_path / "course", ASSIGNMENT, db_url=url)
    assert not (course.root / "gradebook.db").exists()
    shutil.copytree(klass.template / "submitted", course.root / "submitted")
    proc = make(course.root, "grade", "JOBS=2", f"DB={url}")
    assert proc.returncode == 2, proc.stdout + proc.stderr[-3000:]
    per_worker = [line for line in proc.stdout.splitlines() if line.startswith("graded per worker")][0]
    assert "worker 1: 0" not in per_worker and "worker 2: 0" not in per_worker, per_worker
    assert gradebook_rows(url) == klass.rows
    assert _csv(course.root / "grades.csv") == klass.csv
    assert not list(course.root.glob("*.db"))
    assert _spy_output(course.root, "s003").split(":", 1)[1].split() == ["None", "None"]
    _assert_nothing_leaked(course.root)

