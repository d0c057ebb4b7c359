"""A student's checkout: answers in work/ copies that git ignores, graded there, and `git pull` bringing an
updated exercise and a new unit without a conflict. And the guard that keeps the released files as they were
in JupyterLab (il_course.lab.StudentContentsManager)."""

from __future__ import annotations

import asyncio
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from conftest import ASSIGNMENTS, ROOT, read_nb
from tornado.web import HTTPError

from il_course.grading import fill_answers
from il_course.lab import StudentContentsManager

VENV = Path(sys.executable).parent.parent


def run(*cmd, cwd, ok=True):
    proc = subprocess.run(list(cmd), cwd=cwd, capture_output=True, text=True)
    assert proc.returncode == 0 or not ok, f"{' '.join(cmd)}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def git(*args, cwd, ok=True):
    return run("git", "-c", "user.name=Course", "-c", "user.email=course@example.invalid",
               "-c", "init.defaultBranch=main", *args, cwd=cwd, ok=ok)


def make(*args, cwd):
    # --no-print-directory: under `make test` the sub-make would otherwise print "Entering directory" lines
    return run("make", "--no-print-directory", *args, f"VENV={VENV}", "-o", f"{VENV}/.installed", cwd=cwd)


@pytest.mark.slow
def test_a_copy_is_graded_and_git_pull_brings_new_units_without_conflict(tmp_path):
    first, other = ASSIGNMENTS[0], ASSIGNMENTS[-1]
    upstream = tmp_path / "course"  # the instructor's repository, as students clone it
    upstream.mkdir()
    for name in ("Makefile", ".gitignore", "nbgrader_config.py", "environment.txt", "pyproject.toml"):
        shutil.copy2(ROOT / name, upstream / name)
    shutil.copytree(ROOT / "jupyter", upstream / "jupyter")
    shutil.copytree(ROOT / "exercises" / first, upstream / "exercises" / first)
    git("init", "-q", cwd=upstream)
    git("add", "-A", cwd=upstream)
    git("commit", "-qm", "unit 1", cwd=upstream)
    student = tmp_path / "student"
    git("clone", "-q", str(upstream), str(student), cwd=tmp_path)

    made = make("work", cwd=student)
    copy = student / "work" / f"{first}.ipynb"
    assert f"new exercise: work/{first}.ipynb" in made.stdout and copy.is_file()
    release = student / "exercises" / first / f"{first}.ipynb"
    assert copy.read_bytes() == release.read_bytes()
    answers = fill_answers(read_nb(copy), read_nb(ROOT / "solutions" / first / f"{first}.ipynb"))
    nbformat.write(answers, copy)
    graded = make("check", f"NB=work/{first}.ipynb", cwd=student)
    assert not graded.stderr.strip(), f"grading an honest answer warns:\n{graded.stderr[-3000:]}"
    total = [line for line in graded.stdout.splitlines() if line.startswith("total")][0].split()
    assert total[1] == total[3] and float(total[1]) > 0, graded.stdout  # visible tests: no solutions/ here
    assert git("status", "--porcelain", cwd=student).stdout == "", "the student's work shows up in git"

    # the instructor fixes the released exercise and releases another unit
    fixed = read_nb(upstream / "exercises" / first / f"{first}.ipynb")
    fixed.cells.append(nbformat.v4.new_markdown_cell("Erratum: a clearer hint."))
    nbformat.write(fixed, upstream / "exercises" / first / f"{first}.ipynb")
    new_unit = f"99_{other.split('_', 1)[1]}"
    (upstream / "exercises" / new_unit).mkdir()
    shutil.copy2(ROOT / "exercises" / other / f"{other}.ipynb", upstream / "exercises" / new_unit / f"{new_unit}.ipynb")
    git("add", "-A", cwd=upstream)
    git("commit", "-qm", "unit 99, erratum in unit 1", cwd=upstream)

    pulled = git("pull", "-q", "--no-rebase", cwd=student)
    assert "CONFLICT" not in pulled.stdout + pulled.stderr
    assert release.read_bytes() == (upstream / "exercises" / first / f"{first}.ipynb").read_bytes()
    assert read_nb(copy) == answers, "git pull touched the student's answers"
    made = make("work", cwd=student)
    assert made.stdout.strip().splitlines() == [
        f"new exercise: work/{new_unit}.ipynb (your copy of exercises/{new_unit}/{new_unit}.ipynb)"]
    assert read_nb(copy) == answers, "make work overwrote a copy"
    assert git("status", "--porcelain", cwd=student).stdout == ""


def _manager(tmp_path) -> StudentContentsManager:
    for folder in ("lectures", "exercises/01_x", "work"):
        (tmp_path / folder).mkdir(parents=True)
    nb = nbformat.v4.new_notebook()
    for path in ("lectures/lecture_01_x.ipynb", "exercises/01_x/01_x.ipynb", "work/01_x.ipynb"):
        nbformat.write(nb, tmp_path / path)
    return StudentContentsManager(root_dir=str(tmp_path))


def test_released_notebooks_are_read_only_in_the_students_jupyterlab(tmp_path):
    cm = _manager(tmp_path)
    released = {p: p.read_bytes() for p in [*tmp_path.glob("lectures/*"), *tmp_path.glob("exercises/*/*")]}

    async def check():
        for path in ("lectures/lecture_01_x.ipynb", "exercises/01_x/01_x.ipynb"):
            model = await cm.get(path)
            assert model["writable"] is False
            with pytest.raises(HTTPError, match="git pull") as refused:
                await cm.save(model, path)
            assert refused.value.status_code == 403
            with pytest.raises(HTTPError, match="not deleted"):
                await cm.delete_file(path)
            with pytest.raises(HTTPError, match="not renamed"):
                await cm.rename_file(path, "work/moved.ipynb")
        with pytest.raises(HTTPError, match="your copy is work/01_x.ipynb"):
            await cm.save(await cm.get("exercises/01_x/01_x.ipynb"), "exercises/01_x/01_x.ipynb")
        listing = await cm.get("lectures")
        assert [c["writable"] for c in listing["content"]] == [False]
        work = await cm.get("work/01_x.ipynb")
        assert work["writable"] is True
        work["content"].cells.append(nbformat.v4.new_code_cell("x = 1"))
        await cm.save(work, "work/01_x.ipynb")  # the student's copy saves as usual

    asyncio.run(check())
    assert read_nb(tmp_path / "work" / "01_x.ipynb").cells[-1].source == "x = 1"
    assert all(p.read_bytes() == data for p, data in released.items())
