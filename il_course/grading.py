"""Grading tools around nbgrader: throw-away courses, real ``autograde`` runs, per-test results.

Everything here drives the real nbgrader command line (``python -m nbgrader ...``) in a course folder
of its own with its own SQLite gradebook, so what it reports is what an instructor's
``nbgrader autograde`` would give. Used by ``python -m il_course grade``, by ``make grade`` and by
the test suite that proves the autograder (solution full marks, blank release 0, mutants lose).

    >>> course = Course.create("/tmp/gc", assignments=["01_trajectory_likelihoods"])
    >>> grades = course.autograde("01_trajectory_likelihoods", {"alice": "alice.ipynb"})
    >>> grades["alice"].score, grades["alice"].max_score
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import nbformat

_BEGIN, _END = "### BEGIN SOLUTION", "### END SOLUTION"
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


@dataclass(frozen=True)
class CellGrade:
    """One autograded test cell: its ``grade_id``, points earned and possible, and why it failed."""

    grade_id: str
    score: float
    max_score: float
    error: str | None  # last line of the traceback ("AssertionError: ...") or None when it passed


@dataclass(frozen=True)
class NotebookGrade:
    """The autograde result of one student's notebook."""

    student: str
    assignment: str
    notebook: str
    score: float
    max_score: float
    cells: tuple[CellGrade, ...]

    def table(self) -> str:
        """A plain-text table of test cells with points, and the total."""
        width = max([len("test cell")] + [len(c.grade_id) for c in self.cells])
        lines = [f"{'test cell':<{width}}  points  result", f"{'-' * width}  ------  ------"]
        for c in self.cells:
            result = "passed" if c.error is None else c.error
            lines.append(f"{c.grade_id:<{width}}  {_num(c.score):>2} / {_num(c.max_score):<2} {result}")
        lines.append(f"{'total':<{width}}  {_num(self.score):>2} / {_num(self.max_score):<2}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"student": self.student, "assignment": self.assignment, "notebook": self.notebook,
                "score": self.score, "max_score": self.max_score,
                "cells": [c.__dict__ for c in self.cells]}


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def find_course_root(start: str | os.PathLike | None = None) -> Path:
    """The course folder: the nearest folder at or above ``start`` holding ``nbgrader_config.py``
    and ``solutions/`` or ``exercises/``; else the checkout this package was installed from."""
    candidates = []
    if start is not None:
        p = Path(start).resolve()
        candidates += [p, *p.parents] if p.is_dir() else [p.parent, *p.parent.parents]
    candidates.append(Path(__file__).resolve().parents[1])
    for folder in candidates:
        if (folder / "nbgrader_config.py").is_file() and (
                (folder / "solutions").is_dir() or (folder / "exercises").is_dir()):
            return folder
    raise FileNotFoundError(
        f"no course folder (with nbgrader_config.py and solutions/ or exercises/) at or above "
        f"{start or Path.cwd()}; pass --course PATH_TO_THE_COURSE_CHECKOUT")


def solution_answer(source: str) -> str:
    """A solution cell's source as a student would leave it: the code between the
    ``### BEGIN SOLUTION`` / ``### END SOLUTION`` markers kept, the marker lines dropped."""
    return "\n".join(line for line in source.splitlines()
                     if line.strip() not in (_BEGIN, _END))


def answer_cells(nb: nbformat.NotebookNode) -> dict[str, nbformat.NotebookNode]:
    """The cells a student edits (nbgrader ``solution`` cells), by ``grade_id``."""
    return {c.metadata["nbgrader"]["grade_id"]: c for c in nb.cells
            if c.metadata.get("nbgrader", {}).get("solution")}


def fill_answers(release: nbformat.NotebookNode, solution: nbformat.NotebookNode,
                 replace: Mapping[str, str] | None = None) -> nbformat.NotebookNode:
    """A release notebook completed the way a student would: every answer cell takes the solution's
    code (markers dropped), or the source given in ``replace[grade_id]``."""
    replace = dict(replace or {})
    solved = answer_cells(solution)
    out = nbformat.from_dict(json.loads(json.dumps(release)))
    for grade_id, cell in answer_cells(out).items():
        if grade_id in replace:
            cell.source = replace.pop(grade_id)
        elif grade_id in solved:
            cell.source = solution_answer(solved[grade_id].source)
    if replace:
        raise KeyError(f"no answer cell with grade_id {sorted(replace)} in the release notebook")
    return out


def _short(text: str) -> str:
    return text if len(text) <= 160 else text[:157] + "..."


def _failure(outputs: list) -> str | None:
    """Why nbgrader gave a test cell no points: its error, else what it wrote to stderr (nbgrader
    counts any stderr output, a warning included, as a failure)."""
    for out in outputs:
        if out.get("output_type") == "error":
            value = _ANSI.sub("", str(out.get("evalue", ""))).strip().splitlines()
            first = value[0] if value else ""
            return _short(f"{out.get('ename', 'Error')}: {first}".rstrip(": "))
    for out in outputs:
        if out.get("output_type") == "stream" and out.get("name") == "stderr":
            lines = [line for line in _ANSI.sub("", out.get("text", "")).splitlines() if line.strip()]
            return _short("wrote to stderr (a warning fails the cell): " + (lines[-1] if lines else ""))
    return None


class Course:
    """A course folder of its own (copy of the real course's config and sources) with its own
    gradebook: nothing here touches the instructor's gradebook or submissions."""

    def __init__(self, root: Path, db_url: str):
        self.root = Path(root)
        self.db_url = db_url

    @classmethod
    def create(cls, root: str | os.PathLike, assignments: list[str], *,
               course_root: str | os.PathLike | None = None, source: str = "solutions") -> Course:
        """Make a course in ``root`` (emptied first) holding ``assignments`` copied from
        ``course_root/source`` (default: the real course's ``solutions/``), and release them."""
        course_root = find_course_root(course_root)
        root = Path(root).resolve()
        if root.exists():
            shutil.rmtree(root)
        (root / "solutions").mkdir(parents=True)
        shutil.copy(course_root / "nbgrader_config.py", root / "nbgrader_config.py")
        for name in assignments:
            src = course_root / source / name
            if not src.is_dir():
                known = sorted(p.name for p in (course_root / source).iterdir() if p.is_dir())
                raise FileNotFoundError(f"no assignment {name!r} in {course_root / source}; "
                                        f"known: {', '.join(known) or 'none'}")
            shutil.copytree(src, root / "solutions" / name,
                            ignore=shutil.ignore_patterns(".ipynb_checkpoints", "__pycache__"))
        course = cls(root, f"sqlite:///{root / 'gradebook.db'}")
        for name in assignments:
            course.nbgrader("generate_assignment", name, "--force")
        return course

    def nbgrader(self, *args: str) -> subprocess.CompletedProcess:
        """Run ``nbgrader ARGS --db <this course's gradebook>`` in the course folder."""
        cmd = [sys.executable, "-m", "nbgrader", *args, f"--db={self.db_url}"]
        env = {k: v for k, v in os.environ.items() if not k.startswith("NBGRADER")}
        # nbgrader shells out to `alembic`, and the kernel must be this environment's python
        env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
        proc = subprocess.run(cmd, cwd=self.root, capture_output=True, text=True, env=env)
        if proc.returncode != 0:
            raise RuntimeError(f"`nbgrader {' '.join(args)}` failed with exit code "
                               f"{proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
        return proc

    def release(self, assignment: str) -> dict[str, nbformat.NotebookNode]:
        """The released notebooks of ``assignment``, by file name."""
        folder = self.root / "exercises" / assignment
        return {p.name: nbformat.read(p, as_version=4) for p in sorted(folder.glob("*.ipynb"))}

    def autograde(self, assignment: str,
                  submissions: Mapping[str, Mapping[str, nbformat.NotebookNode | str | Path]],
                  *nbgrader_args: str) -> dict[str, list[NotebookGrade]]:
        """Autograde ``submissions`` ({student: {notebook file name: notebook or path}}) in one
        real ``nbgrader autograde --force`` run (``nbgrader_args`` appended, e.g. a config
        override); returns {student: [NotebookGrade per notebook]}."""
        for student, notebooks in submissions.items():
            if not re.fullmatch(r"[A-Za-z0-9_.-]+", student):
                raise ValueError(f"student ids are letters, digits, '_', '-' and '.', got {student!r}")
            folder = self.root / "submitted" / student / assignment
            if folder.exists():
                shutil.rmtree(folder)
            folder.mkdir(parents=True)
            for name, nb in notebooks.items():
                if isinstance(nb, str | Path):
                    nb = nbformat.read(nb, as_version=4)
                nbformat.write(nb, folder / name)
        self.nbgrader("autograde", assignment, "--force", *nbgrader_args)
        return {s: self.grades(assignment, s) for s in submissions}

    def grades(self, assignment: str, student: str) -> list[NotebookGrade]:
        """Read one student's autograded results from the gradebook and the autograded notebooks."""
        from nbgrader.api import Gradebook

        results = []
        with Gradebook(self.db_url) as gb:
            submission = gb.find_submission(assignment, student)
            for nb_sub in submission.notebooks:
                path = self.root / "autograded" / student / assignment / f"{nb_sub.name}.ipynb"
                errors = {}
                if path.exists():
                    graded = nbformat.read(path, as_version=4)
                    for c in graded.cells:
                        meta = c.metadata.get("nbgrader", {})
                        if meta.get("grade") and c.cell_type == "code":
                            errors[meta["grade_id"]] = _failure(c.get("outputs", []))
                order = {c.name: i for i, c in enumerate(nb_sub.notebook.grade_cells)}
                cells = tuple(
                    CellGrade(g.name, float(g.score), float(g.max_score),
                              (errors.get(g.name) or "no points") if g.score < g.max_score else None)
                    for g in sorted(nb_sub.grades, key=lambda g: order.get(g.name, 0))
                    if g.cell.cell_type == "code")
                results.append(NotebookGrade(student, assignment, nb_sub.name + ".ipynb",
                                             float(nb_sub.score), float(nb_sub.max_score), cells))
        return results


def assignment_of(path: Path, course_root: Path) -> str:
    """The assignment a notebook belongs to, from its file name (``01_topic.ipynb``)."""
    names = {p.name for p in (course_root / "solutions").glob("*") if p.is_dir()}
    names |= {p.name for p in (course_root / "exercises").glob("*") if p.is_dir()}
    stem = re.sub(r"( \(\d+\)|-checkpoint|_copy\d*)$", "", path.stem)
    if stem in names:
        return stem
    if path.parent.name in names:
        return path.parent.name
    raise ValueError(f"cannot tell the assignment of {path.name}: its name is not one of "
                     f"{', '.join(sorted(names))}; pass --assignment NAME")


def grade_notebook(path: str | os.PathLike, *, assignment: str | None = None,
                   course_root: str | os.PathLike | None = None,
                   workdir: str | os.PathLike | None = None) -> tuple[NotebookGrade, str]:
    """Grade one notebook with real nbgrader in a temporary course; returns the grade and which
    tests were used ("solutions": visible and hidden, "exercises": visible only)."""
    import tempfile

    path = Path(path).resolve()
    if not path.is_file():
        raise FileNotFoundError(f"no notebook at {path}")
    try:
        submitted = nbformat.read(path, as_version=4)
    except Exception as exc:  # noqa: BLE001 - any unreadable file gets the same advice
        raise ValueError(f"{path.name} is not a readable notebook ({exc}); re-download it from "
                         f"exercises/ and copy your answers over") from None
    root = find_course_root(course_root or path)
    assignment = assignment or assignment_of(path, root)
    source = "solutions" if (root / "solutions" / assignment).is_dir() else "exercises"
    notebook_files = sorted(p.name for p in (root / source / assignment).glob("*.ipynb"))
    name = path.name if path.name in notebook_files else (notebook_files or [path.name])[0]
    with tempfile.TemporaryDirectory(prefix="il_course_grade_", dir=workdir) as tmp:
        course = Course.create(Path(tmp) / "course", [assignment], course_root=root, source=source)
        grades = course.autograde(assignment, {"student": {name: submitted}})["student"]
    return grades[0], source
