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

import hashlib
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
    notes: tuple[str, ...] = ()  # the grading kernel's notes in answer cells' outputs (il_course.kernel)

    def table(self) -> str:
        """A plain-text table of test cells with points, and the total (then the grader's notes)."""
        width = max([len("test cell")] + [len(c.grade_id) for c in self.cells])
        lines = [f"{'test cell':<{width}}  points  result", f"{'-' * width}  ------  ------"]
        for c in self.cells:
            result = "passed" if c.error is None else c.error
            lines.append(f"{c.grade_id:<{width}}  {_num(c.score):>2} / {_num(c.max_score):<2} {result}")
        lines.append(f"{'total':<{width}}  {_num(self.score):>2} / {_num(self.max_score):<2}")
        for note in self.notes:
            lines += ["", note]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"student": self.student, "assignment": self.assignment, "notebook": self.notebook,
                "score": self.score, "max_score": self.max_score,
                "cells": [c.__dict__ for c in self.cells]}


def _grader_notes(outputs: list, cell: str | None) -> list[str]:
    """The grading kernel's "note (grader)" blocks in a cell's printed output, each headed by the cell."""
    text = "".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream" and o.get("name") == "stdout")
    where = f"in answer cell {cell}" if cell else "in a cell you added"
    return [f"{where}: {block.rstrip()}" for block in re.findall(r"note \(grader\):.*?(?=note \(grader\):|\Z)",
                                                                   text, flags=re.S)]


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


def _sandbox_env(sandbox: bool | None) -> str:
    """IL_COURSE_SANDBOX for a grading run: "on" or "off". ``None``: on where the sandbox exists."""
    from il_course.sandbox import sandbox_status

    if sandbox is None:
        sandbox = sandbox_status()[0]
    return "on" if sandbox else "off"


class Course:
    """A course folder of its own (copy of the real course's config and sources) with its own
    gradebook: nothing here touches the instructor's gradebook or submissions.

    Submissions run in the grading kernel inside the OS sandbox where it exists (``sandbox=None``,
    the default), else in the grading kernel alone; ``sandbox=True`` / ``False`` forces either.
    """

    def __init__(self, root: Path, db_url: str, sandbox: bool | None = None):
        self.root = Path(root)
        self.db_url = db_url
        self.sandbox = sandbox

    @classmethod
    def create(cls, root: str | os.PathLike, assignments: list[str], *,
               course_root: str | os.PathLike | None = None, source: str = "solutions",
               sandbox: bool | None = None, db_url: str | None = None,
               notebooks: list[str] | None = None) -> Course:
        """Make a course in ``root`` (emptied first) holding ``assignments`` copied from
        ``course_root/source`` (default: the real course's ``solutions/``), and release them into
        its gradebook: ``db_url`` (an empty database), else ``gradebook.db`` in ``root``.
        ``notebooks``: copy only these notebook files of the assignments (default: all)."""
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
            skip = shutil.ignore_patterns(".ipynb_checkpoints", "__pycache__")

            def ignore(folder, names, skip=skip):
                return set(skip(folder, names)) | {n for n in names if notebooks is not None
                                                   and n.endswith(".ipynb") and n not in notebooks}

            shutil.copytree(src, root / "solutions" / name, ignore=ignore)
        course = cls(root, db_url or f"sqlite:///{root / 'gradebook.db'}", sandbox=sandbox)
        for name in assignments:
            course.nbgrader("generate_assignment", name, "--force")
        return course

    def nbgrader(self, *args: str) -> subprocess.CompletedProcess:
        """Run ``nbgrader ARGS --db <this course's gradebook>`` in the course folder."""
        cmd = [sys.executable, "-m", "nbgrader", *args, f"--db={self.db_url}"]
        env = {k: v for k, v in os.environ.items() if not k.startswith("NBGRADER")}
        # nbgrader shells out to `alembic`, and the kernel must be this environment's python
        env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
        env["IL_COURSE_SANDBOX"] = _sandbox_env(self.sandbox)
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
                errors, notes = {}, []
                if path.exists():
                    graded = nbformat.read(path, as_version=4)
                    for c in graded.cells:
                        meta = c.metadata.get("nbgrader", {})
                        if meta.get("grade") and c.cell_type == "code":
                            errors[meta["grade_id"]] = _failure(c.get("outputs", []))
                        elif c.cell_type == "code" and not meta.get("locked"):
                            notes += _grader_notes(c.get("outputs", []), meta.get("grade_id"))
                order = {c.name: i for i, c in enumerate(nb_sub.notebook.grade_cells)}
                cells = tuple(
                    CellGrade(g.name, float(g.score), float(g.max_score),
                              (errors.get(g.name) or "no points") if g.score < g.max_score else None)
                    for g in sorted(nb_sub.grades, key=lambda g: order.get(g.name, 0))
                    if g.cell.cell_type == "code")
                results.append(NotebookGrade(student, assignment, nb_sub.name + ".ipynb",
                                             float(nb_sub.score), float(nb_sub.max_score), cells, tuple(notes)))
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
    if source == "exercises" and f"{assignment}.ipynb" in notebook_files:
        # a student's folder: the release is NN_topic.ipynb; other notebooks there (a "-Copy1", a
        # broken download) are the student's files, not part of the assignment
        notebook_files = [f"{assignment}.ipynb"]
    name = path.name if path.name in notebook_files else (notebook_files or [path.name])[0]
    with tempfile.TemporaryDirectory(prefix="il_course_grade_", dir=workdir) as tmp:
        course = released_course(Path(tmp) / "course", assignment, course_root=root, source=source,
                                 notebooks=notebook_files)
        grades = course.autograde(assignment, {"student": {name: submitted}})["student"]
    return grades[0], source


def _release_cache() -> Path | None:
    """Where released throw-away courses are kept between grading runs (``IL_COURSE_CACHE``, else
    ``$XDG_CACHE_HOME/il_course/releases``), private to the user; None: no caching (``IL_COURSE_CACHE=off``)."""
    setting = os.environ.get("IL_COURSE_CACHE", "")
    if setting.lower() in ("off", "0", "no"):
        return None
    base = Path(setting) if setting else Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "il_course"
    return base / "releases"


def _release_key(course_root: Path, source: str, assignment: str, notebooks: list[str] | None) -> str:
    """A digest of everything ``nbgrader generate_assignment`` reads: the assignment's files, the course's
    nbgrader_config.py, and the nbgrader and Python versions."""
    import nbgrader

    digest = hashlib.sha256()
    for part in (nbgrader.__version__, sys.version, source, assignment):
        digest.update(part.encode() + b"\0")
    digest.update((course_root / "nbgrader_config.py").read_bytes() + b"\0")
    folder = course_root / source / assignment
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder)
        if not path.is_file() or {".ipynb_checkpoints", "__pycache__"} & set(rel.parts):
            continue
        if notebooks is not None and path.suffix == ".ipynb" and len(rel.parts) == 1 and path.name not in notebooks:
            continue
        digest.update(str(rel).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:32]


def released_course(root: str | os.PathLike, assignment: str, *, course_root: str | os.PathLike | None = None,
                    source: str = "solutions", notebooks: list[str] | None = None,
                    sandbox: bool | None = None) -> Course:
    """``Course.create(root, [assignment], ...)``, from a copy of an earlier identical release when one is
    cached: ``nbgrader generate_assignment`` then runs once per version of the assignment instead of on
    every ``make check`` (seconds each). The cache (see `_release_cache`) holds the reference answers, so it
    is made readable by its owner only, and it is outside what the grading sandbox mounts."""
    course_root = find_course_root(course_root)
    root = Path(root).resolve()
    cache = _release_cache()
    if cache is None:
        return Course.create(root, [assignment], course_root=course_root, source=source, notebooks=notebooks,
                             sandbox=sandbox)
    cached = cache / f"{assignment}-{_release_key(course_root, source, assignment, notebooks)}"
    if not (cached / "gradebook.db").is_file():
        import tempfile

        try:
            cache.mkdir(parents=True, exist_ok=True)
            os.chmod(cache.parent, 0o700)
            build = Path(tempfile.mkdtemp(prefix=".build-", dir=cache))
        except OSError:  # no writable cache (a read-only home): release without one
            return Course.create(root, [assignment], course_root=course_root, source=source,
                                 notebooks=notebooks, sandbox=sandbox)
        try:
            Course.create(build / "course", [assignment], course_root=course_root, source=source,
                          notebooks=notebooks, sandbox=sandbox)
            try:
                os.rename(build / "course", cached)  # atomic: a grader next to this one sees all or nothing
            except OSError:
                pass  # another grading run cached the same release first
        finally:
            shutil.rmtree(build, ignore_errors=True)
    if not (cached / "gradebook.db").is_file():  # a damaged cache entry: release afresh, leave it be
        return Course.create(root, [assignment], course_root=course_root, source=source, notebooks=notebooks,
                             sandbox=sandbox)
    if root.exists():
        shutil.rmtree(root)
    shutil.copytree(cached, root)
    return Course(root, f"sqlite:///{root / 'gradebook.db'}", sandbox=sandbox)


def check_submissions(root: Path, assignment: str) -> tuple[list[str], list[str], list[str]]:
    """Look at ``submitted/*/<assignment>/`` before grading: (students to grade, students who
    submitted nothing, messages about submissions nbgrader would reject, naming the fix)."""
    expected = sorted(p.name for p in (root / "solutions" / assignment).glob("*.ipynb"))
    ok, empty, problems = [], [], []
    for folder in sorted((root / "submitted").glob(f"*/{assignment}")):
        if not folder.is_dir():
            continue
        student = folder.parent.name
        found = sorted(p.name for p in folder.glob("*.ipynb"))
        if any(name in found for name in expected):
            ok.append(student)
        elif not found:
            empty.append(student)
        else:
            problems.append(f"{folder.relative_to(root)}/: found {', '.join(found)} but expected "
                            f"{', '.join(expected)}; rename the notebook to {expected[0]} and grade again")
    return ok, empty, problems


def course_db_url(root: str | os.PathLike) -> str:
    """The gradebook URL the course's ``nbgrader_config.py`` selects (``IL_COURSE_DB``, else the
    SQLite file in the course folder), with a relative SQLite path made absolute."""
    from traitlets.config.loader import PyFileConfigLoader

    from il_course.parallel import sqlite_path

    root = Path(root).resolve()
    config = PyFileConfigLoader("nbgrader_config.py", path=str(root)).load_config()
    url = config.CourseDirectory.get("db_url") or f"sqlite:///{root / 'gradebook.db'}"
    path = sqlite_path(url, root)
    return f"sqlite:///{path}" if path is not None else url


def grade_course(root: str | os.PathLike = ".", *, force: bool = False, unsandboxed: bool = False,
                 timeout: int | None = None, jobs: int = 1, out=None) -> int:
    """``make grade``: autograde every ``submitted/<student>/<assignment>/`` of the course in
    ``root`` into its gradebook, in the sandbox, and export ``grades.csv``. ``jobs`` > 1 grades in
    that many worker processes (:mod:`il_course.parallel`), with the same scores. Returns the exit
    code: 0 when everything was graded, 1 when some submissions could not be, 2 when grading did
    not start (no sandbox and no opt-in, or a bad argument)."""
    from il_course.sandbox import sandbox_status

    out = out or sys.stdout
    root = Path(root).resolve()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        print(f"error: JOBS must be a positive number of worker processes, got {jobs!r}", file=out)
        return 2
    available, why = sandbox_status()
    if unsandboxed:
        print("warning: grading WITHOUT the OS sandbox (UNSANDBOXED=1): submissions run in the grading "
              "kernel with resource limits, but can read and write everything this user can (the "
              "gradebook, solutions/, other submissions). See docs/grading_security.md.", file=out)
    elif not available:
        print(f"error: no sandbox to grade in: {why}.\n"
              f"Install bubblewrap, or grade without the OS sandbox (submissions then run with your "
              f"rights) with: make grade UNSANDBOXED=1. See docs/grading_security.md.", file=out)
        return 2
    else:
        print(f"grading in the sandbox ({why})", file=out)
    env = {k: v for k, v in os.environ.items() if not k.startswith("NBGRADER")}
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["IL_COURSE_SANDBOX"] = "off" if unsandboxed else "on"
    nbgrader = [sys.executable, "-m", "nbgrader"]
    db_url = course_db_url(root)
    failed, problems, nothing, tasks = [], [], [], []
    for source in sorted((root / "solutions").glob("[0-9]*/")):
        assignment = source.name
        students, empty, bad = check_submissions(root, assignment)
        problems += bad
        nothing += [f"{s}/{assignment}" for s in empty]
        if empty:
            _register_students(db_url, empty)
        if not students:
            continue
        if jobs > 1:
            tasks += [(assignment, s) for s in students]
            continue
        skip = sorted({p.parent.name for p in (root / "submitted").glob(f"*/{assignment}")} - set(students))
        args = [*nbgrader, "autograde", assignment]
        if force:
            args.append("--force")
        if skip:
            args.append(f"--CourseDirectory.student_id_exclude={','.join(skip)}")
        if timeout:
            args.append(f"--ExecutePreprocessor.timeout={int(timeout)}")
        print(f"autograde {assignment}", file=out, flush=True)
        if subprocess.run(args, cwd=root, env=env).returncode != 0:
            failed.append(assignment)
    if tasks:
        from il_course.parallel import autograde_parallel

        options = ["--force"] if force else []
        if timeout:
            options.append(f"--ExecutePreprocessor.timeout={int(timeout)}")
        results = autograde_parallel(root, tasks, jobs=jobs, db_url=db_url, nbgrader_args=options, env=env, out=out)
        for r in results:
            if not r.ok:
                print(f"error: submitted/{r.student}/{r.assignment}/ could not be graded: {r.error}", file=out)
        failed += sorted({r.assignment for r in results if not r.ok})
    export = subprocess.run([*nbgrader, "export", "--to", "grades.csv"], cwd=root, env=env)
    if export.returncode != 0:
        print("error: nbgrader export failed (see above)", file=out)
        return 1
    print("scores: grades.csv", file=out)
    for line in nothing:
        print(f"not submitted: {line} (an empty folder)", file=out)
    for line in problems:
        print(f"error: {line}", file=out)
    if failed:
        print(f"error: some submissions of {' '.join(failed)} could not be graded (see the ERROR lines above)",
              file=out)
    return 1 if failed or problems else 0


def _register_students(db_url: str, students: list[str]) -> None:
    """Put students into the course gradebook (so the export lists them as not submitted)."""
    from nbgrader.api import Gradebook

    with Gradebook(db_url) as gb:
        for student in students:
            gb.update_or_create_student(student)


# ---------------------------------------------------------------------------------------------
# `python -m il_course grade --json` and the per-test table of a CI job summary

SCHEMA_VERSION = 1
SCHEMA_PATH = Path(__file__).with_name("grade_result.schema.json")


def result_json(result: NotebookGrade, tests: str, path: str | os.PathLike) -> dict:
    """The ``--json`` document of a graded notebook (``il_course/grade_result.schema.json``)."""
    return {"schema_version": SCHEMA_VERSION, "path": str(path), "assignment": result.assignment,
            "notebook": result.notebook, "tests": tests, "score": result.score, "max_score": result.max_score,
            "cells": [{"grade_id": c.grade_id, "score": c.score, "max_score": c.max_score,
                       "passed": c.error is None and c.score == c.max_score, "error": c.error} for c in result.cells]}


def failure_json(path: str | os.PathLike, error: str) -> dict:
    """The ``--json`` document of a notebook that could not be graded."""
    return {"schema_version": SCHEMA_VERSION, "path": str(path), "error": error}


def validate_result(document: dict) -> None:
    """Raise ``ValueError`` (naming the field) unless ``document`` follows the schema."""
    from jsonschema import Draft202012Validator
    from jsonschema.exceptions import best_match

    if not isinstance(document, dict):
        raise ValueError(f"not an il_course grade result: a JSON object is expected, got {type(document).__name__}")
    # checked against the shape it claims (graded, or not graded: has "error"), so the message names the field
    shape = json.loads(SCHEMA_PATH.read_text())["oneOf"][1 if "error" in document else 0]
    error = best_match(Draft202012Validator(shape).iter_errors(document))
    if error is not None:
        where = "/".join(str(p) for p in error.absolute_path) or "the document"
        raise ValueError(f"not an il_course grade result (schema version {SCHEMA_VERSION}): {where}: "
                         f"{error.message[:300]}")
    if "cells" in document and abs(sum(c["score"] for c in document["cells"]) - document["score"]) > 1e-9:
        raise ValueError("not an il_course grade result: score is not the sum of the cells' scores")


def _md(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def markdown_summary(documents: list[dict]) -> str:
    """A Markdown report of grade results (a CI job summary): a line per notebook with its total,
    then each notebook's per-test table."""
    lines = ["## Exercise checks", "", "| notebook | points | tests |", "|---|---|---|"]
    for d in documents:
        if "error" in d:
            lines.append(f"| `{_md(d['path'])}` | not graded | {_md(d['error'])} |")
        else:
            passed = sum(c["passed"] for c in d["cells"])
            tests = "visible and hidden" if d["tests"] == "solutions" else "visible only"
            lines.append(f"| `{_md(d['path'])}` | {_num(d['score'])} / {_num(d['max_score'])} | "
                         f"{passed} of {len(d['cells'])} passed ({tests}) |")
    for d in documents:
        if "error" in d:
            continue
        lines += ["", f"### {_md(d['assignment'])}: {_num(d['score'])} / {_num(d['max_score'])}", "",
                  "| test cell | points | result |", "|---|---|---|"]
        for c in d["cells"]:
            result = "passed" if c["passed"] else _md(c["error"] or "no points")
            lines.append(f"| `{c['grade_id']}` | {_num(c['score'])} / {_num(c['max_score'])} | {result} |")
    if any(d.get("tests") == "exercises" for d in documents):
        lines += ["", "Visible tests only: the grader also runs hidden tests (other inputs and seeds)."]
    return "\n".join(lines) + "\n"
