"""The student distribution of a graded class: what students get, and nothing they must not see.

``python -m il_course student-dist --out dist/student`` (``make student-dist``) copies the
lectures, the released exercises, the ``il_course`` package, ``environment.txt`` and
``pyproject.toml``, ``nbgrader_config.py`` (the grade command needs it) and the student README,
Makefile, .gitignore and CI workflow (``.github/workflows/grade.yml``, docs/student_ci.md) from ``student/``,
and the student's JupyterLab configuration (``jupyter/student``, ``jupyter/common``).
It leaves out ``solutions/``, ``notebooks/`` (their sources), ``tests/`` (mutants, equivalents),
``tools/``, ``benchmarks/``, ``deploy/`` and ``docs/``, then checks the result: no hidden-test or
solution marker in any file, and no line of any reference answer.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from il_course.grading import answer_cells, find_course_root, solution_answer

COPY = ["lectures", "exercises", "il_course", "environment.txt", "pyproject.toml", "nbgrader_config.py"]
MARKERS = ("BEGIN HIDDEN TESTS", "END HIDDEN TESTS", "BEGIN SOLUTION", "END SOLUTION")


def build_student_distribution(course: str | os.PathLike = ".", out: str | os.PathLike = "dist/student") -> Path:
    """Build the distribution in ``out`` (emptied first) and check it; returns its path."""
    root = find_course_root(course)
    out = Path(out).resolve()
    if out == root or root in out.parents and out.relative_to(root).parts[0] in COPY:
        raise ValueError(f"cannot build the distribution into {out}: pick a folder of its own")
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".ipynb_checkpoints", "*.db", "*.egg-info")
    for name in COPY:
        src = root / name
        if src.is_dir():
            shutil.copytree(src, out / name, ignore=ignore)
        elif src.is_file():
            shutil.copy2(src, out / name)
        else:
            raise FileNotFoundError(f"the course has no {name}")
    for name in ("README.md", "Makefile", ".gitignore"):
        shutil.copy2(root / "student" / name, out / name)
    for name in ("student", "common"):  # the student's JupyterLab (make lab): released folders read-only
        shutil.copytree(root / "jupyter" / name, out / "jupyter" / name, ignore=ignore)
    shutil.copytree(root / "student" / ".github", out / ".github", ignore=ignore)
    leaks = find_leaks(out, root)
    if leaks:
        shutil.rmtree(out)
        raise ValueError("the distribution would ship secrets:\n  " + "\n  ".join(leaks[:20]))
    return out


def _reference_answers(root: Path) -> dict[str, set[str]]:
    """{answer cell: its distinctive lines} of every reference answer (the solution blocks)."""
    import nbformat

    answers = {}
    for path in sorted((root / "solutions").glob("*/*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        for grade_id, cell in answer_cells(nb).items():
            if "### BEGIN SOLUTION" not in cell.source:
                continue
            body = cell.source.split("### BEGIN SOLUTION", 1)[1].split("### END SOLUTION", 1)[0]
            lines = {line.strip() for line in solution_answer(body).splitlines()}
            lines = {line for line in lines if len(line) >= 25 and not line.startswith("#")}
            if lines:
                answers[f"{path.parent.name}/{grade_id}"] = lines
    return answers


def find_leaks(folder: Path, root: Path) -> list[str]:
    """What in ``folder`` should not be there: solution or hidden-test markers, lines of the
    reference answers, or the folders that hold them."""
    leaks = []
    for name in ("solutions", "notebooks", "tests"):
        if (folder / name).exists():
            leaks.append(f"{name}/ is in the distribution")
    answers = _reference_answers(root)
    for path in sorted(folder.rglob("*")):
        if not path.is_file():
            continue
        try:
            text = path.read_text()
        except (UnicodeDecodeError, OSError):
            continue
        rel = path.relative_to(folder)
        for marker in MARKERS:
            if marker in text and not str(rel).startswith("il_course/"):
                leaks.append(f"{rel}: contains '{marker}'")
        # a reference answer is in a file when more than two thirds of its distinctive lines are
        # (plumbing such as a backward-induction loop may share a few lines with an answer)
        for name, lines in answers.items():
            found = sum(line in text for line in lines)
            if found >= 2 and 3 * found > 2 * len(lines):
                leaks.append(f"{rel}: contains the reference answer {name} ({found} of {len(lines)} lines)")
    return leaks
