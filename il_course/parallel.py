"""Parallel autograding: N worker processes share one queue of submissions (``make grade JOBS=N``).

Each worker is a process of its own (forked from the grading process once that has imported
nbgrader, see :func:`_context`) that loads the course's nbgrader configuration once and then
runs nbgrader's own ``Autograde`` converter, the one ``nbgrader autograde`` runs, on one
(assignment, student) at a time, taken from the queue as soon as it is free: a fast submission (a
blank) never waits behind a slow one. The queue holds the largest submissions first
(:func:`longest_first`), so that a run does not end with one worker on a long submission while the
other idles. Every worker is its own grader process, so each gets its own sandbox user
(:mod:`il_course.sandbox`) and none shares the process limit of another; every submission gets a
kernel and a sandbox of its own, so nothing one submission does reaches the next one its worker
grades (``tests/test_scale.py``). The workers are started first and load the configuration while
the gradebook is made ready.

Where the results go depends on the gradebook:

- **SQLite** (the embedded default) takes one writer at a time, and parallel writers fail with
  "database is locked". Each worker grades into a private copy of the gradebook, made before it
  takes its first submission; as each submission is done, the parent process (otherwise idle)
  writes what the worker's ``autograde`` wrote into the course gradebook (:func:`merge_submissions`:
  the submission's timestamp, every cell's automatic score and comment, the late penalty), one
  transaction per submission, while the workers go on. Manual grades already in the gradebook stay
  as they are, as with a serial run.
- **A database server** (PostgreSQL, ``IL_COURSE_DB=postgresql+psycopg2://...``): every worker
  writes into it directly, at the same time.

The scores are those of a serial ``nbgrader autograde`` run, exactly (``tests/test_scale.py``
compares the gradebooks row by row). Before the workers take a submission, every student to be
graded is created in the gradebook (two workers grading one student's two assignments would
otherwise both try to create that student).
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import sqlite3
import sys
import tempfile
import traceback
from dataclasses import dataclass
from pathlib import Path

Task = tuple[str, str]  # (assignment, student)


@dataclass(frozen=True)
class TaskResult:
    """What a worker did with one submission: ``processed`` is False when nbgrader skipped it
    (already graded, no ``--force``); ``ok`` is False when nbgrader could not grade it."""

    assignment: str
    student: str
    worker: int
    processed: bool
    ok: bool
    error: str | None = None


def sqlite_path(db_url: str, root: str | os.PathLike = ".") -> Path | None:
    """The file of a SQLite gradebook URL (relative paths are taken from ``root``), else None."""
    from sqlalchemy.engine import make_url

    url = make_url(db_url)
    if url.get_backend_name() != "sqlite":
        return None
    if not url.database or url.database == ":memory:":
        raise ValueError(f"parallel grading needs a gradebook in a file, got {db_url!r}")
    path = Path(url.database)
    return path if path.is_absolute() else Path(root).resolve() / path


def _worker(number: int, root: str, argv: list[str], env: dict[str, str], tasks, results) -> None:
    """One worker: nbgrader's autograde app, initialised once, run on one submission at a time."""
    os.environ.clear()
    os.environ.update(env)
    os.chdir(root)
    import warnings

    from il_course.nbgrader_cli import defer_rfc3987_syntax

    defer_rfc3987_syntax()

    from nbgrader.apps.autogradeapp import AutogradeApp
    from nbgrader.converters import Autograde
    from nbgrader.converters.base import NbGraderException

    class TrackedAutograde(Autograde):
        processed = False

        def init_destination(self, assignment_id, student_id):
            go = super().init_destination(assignment_id, student_id)
            self.processed = self.processed or go
            return go

    # nbgrader's add_submission, for a student already in the gradebook (all of them here, see
    # prepare_gradebook), lets SQLAlchemy autoflush a submission it adds itself a line later
    warnings.filterwarnings("ignore", message=r"Object of type <Submitted\w+> not in session")
    app = AutogradeApp()
    app.initialize(argv)
    while True:
        task = tasks.get()
        if task is None:
            return
        assignment, student = task
        results.put(("start", number, assignment, student))
        app.coursedir.assignment_id = assignment
        app.coursedir.student_id = student
        converter = TrackedAutograde(coursedir=app.coursedir, parent=app)
        ok, error = True, None
        try:
            converter.start()
        except NbGraderException:  # nbgrader has logged why
            ok, error = False, "nbgrader could not process it (see its ERROR lines above)"
        except Exception:  # noqa: BLE001 - one broken submission must not stop the worker
            ok, error = False, traceback.format_exc(limit=3)
            app.log.error("There was an error processing assignment '%s' for student '%s':\n%s",
                          assignment, student, error)
        results.put(("done", TaskResult(assignment, student, number, converter.processed, ok, error)))


def prepare_gradebook(db_url: str, students: list[str]) -> None:
    """Create the students (and nbgrader's default course row) before the workers start."""
    from nbgrader.api import Gradebook

    with Gradebook(db_url) as gb:
        for student in sorted(set(students)):
            gb.update_or_create_student(student)


def _copy_sqlite(src: Path, dest: Path) -> None:
    """A consistent copy of a SQLite database (the backup API, not a file copy)."""
    with sqlite3.connect(src) as a, sqlite3.connect(dest) as b:
        a.backup(b)
    a.close()
    b.close()


def merge_submissions(source_url: str, dest_url: str, tasks: list[Task]) -> None:
    """Write what ``autograde`` wrote for ``tasks`` in the gradebook ``source_url`` into
    ``dest_url``: the student, the submission and its timestamp, each cell's ``auto_score``,
    ``needs_manual_grade`` and ``auto_comment``, each notebook's late penalty. Both gradebooks
    hold the same assignments (the source is a copy of the destination made before grading)."""
    from nbgrader.api import Gradebook

    with Gradebook(source_url) as src, Gradebook(dest_url) as dst:
        _merge(src, dst, tasks)


def _merge(src, dst, tasks: list[Task]) -> None:
    """:func:`merge_submissions` between two open gradebooks."""
    from nbgrader.api import MissingEntry

    src.db.rollback()  # a fresh look at what the worker has written since the last merge
    for assignment, student in sorted(tasks):
        try:
            sub = src.find_submission(assignment, student)
        except MissingEntry:  # nbgrader failed before it recorded the submission
            dst.update_or_create_student(student)
            continue
        dst.update_or_create_student(student)
        with dst.db.no_autoflush:  # nbgrader's add_submission adds and commits itself (else: an SAWarning)
            target = dst.update_or_create_submission(assignment, student)
        target.timestamp = sub.timestamp
        target.extension = sub.extension
        # through the submission's own relationships: nbgrader's find_grade / find_comment join
        # six unindexed tables per cell, which grows with the class (minutes for 200 students)
        notebooks = {tnb.name: tnb for tnb in target.notebooks}
        for nb in sub.notebooks:
            tnb = notebooks[nb.name]
            tnb.late_submission_penalty = nb.late_submission_penalty
            grades = {g.name: g for g in tnb.grades}
            for grade in nb.grades:
                grades[grade.name].auto_score = grade.auto_score
                grades[grade.name].needs_manual_grade = grade.needs_manual_grade
            comments = {c.name: c for c in tnb.comments}
            for comment in nb.comments:
                comments[comment.name].auto_comment = comment.auto_comment
        dst.db.commit()
    src.db.rollback()  # no read lock left on the worker's copy while it goes on writing


def longest_first(root: str | os.PathLike, tasks: list[Task]) -> list[Task]:
    """``tasks`` in the order workers take them: the largest submissions (the most code, so as a
    rule the longest to run) first, so that the last ones, which decide when the run ends, are short
    (blanks, a missing answer) and no worker idles while another finishes a long one."""
    root = Path(root)

    def size(task: Task) -> int:
        assignment, student = task
        return sum(p.stat().st_size for p in (root / "submitted" / student / assignment).glob("*.ipynb"))

    sizes = {t: size(t) for t in tasks}
    return sorted(tasks, key=lambda t: -sizes[t])  # stable: equal sizes keep their order


def autograde_parallel(root: str | os.PathLike, tasks: list[Task], *, jobs: int, db_url: str,
                       nbgrader_args: list[str], env: dict[str, str], out=None) -> list[TaskResult]:
    """Autograde ``tasks`` in ``jobs`` worker processes in the course folder ``root`` whose
    gradebook is ``db_url``; ``nbgrader_args`` are ``nbgrader autograde`` options (``--force``,
    ``--ExecutePreprocessor.timeout=...``), ``env`` the workers' environment. Returns one result per
    task, in the order of ``tasks``."""
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise ValueError(f"jobs must be a positive number of worker processes, got {jobs!r}")
    out = out or sys.stdout
    root = Path(root).resolve()
    tasks = list(dict.fromkeys(tasks))
    if not tasks:
        return []
    jobs = min(jobs, len(tasks))
    db_file = sqlite_path(db_url, root)
    ctx = _context()
    todo, results = ctx.Queue(), ctx.Queue()
    with tempfile.TemporaryDirectory(prefix="il_course_workers_") as tmp:
        urls = [db_url if db_file is None else f"sqlite:///{Path(tmp) / f'worker-{k + 1}.db'}" for k in range(jobs)]
        argv = [[*nbgrader_args, f"--db={urls[k]}",
                 f"--NbGrader.log_format=[%(name)s {k + 1} | %(levelname)s] %(message)s"] for k in range(jobs)]
        workers = [ctx.Process(target=_worker, name=f"il_course-grader-{k + 1}",
                               args=(k + 1, str(root), argv[k], env, todo, results)) for k in range(jobs)]
        print(f"autograde {len(tasks)} submission(s) in {jobs} workers", file=out, flush=True)
        # the workers load the configuration while the gradebook is made ready: they
        # open it only once their first task is in the queue
        for w in workers:
            w.start()
        prepare_gradebook(db_url, [s for _, s in tasks])
        if db_file is not None:
            for url in urls:
                _copy_sqlite(db_file, sqlite_path(url))
        for task in longest_first(root, tasks):
            todo.put(task)
        for _ in range(jobs):
            todo.put(None)
        done: dict[Task, TaskResult] = {}
        running: dict[int, Task] = {}
        gradebooks = _Merger(db_file, urls)
        try:
            while len(done) < len(tasks):
                try:
                    message = results.get(timeout=1.0)
                except queue.Empty:
                    for k, w in enumerate(workers, start=1):
                        if not w.is_alive() and k in running:  # died while grading: report, go on
                            a, s = running.pop(k)
                            done[(a, s)] = TaskResult(a, s, k, True, False, f"worker {k} died (exit code {w.exitcode})")
                    if all(not w.is_alive() for w in workers):
                        try:
                            message = results.get(timeout=1.0)
                        except queue.Empty:
                            break
                    else:
                        continue
                if message[0] == "start":
                    _, k, a, s = message
                    running[k] = (a, s)
                else:
                    result = message[1]
                    running.pop(result.worker, None)
                    done[(result.assignment, result.student)] = result
                    if result.processed:  # into the course gradebook now, while the workers go on
                        gradebooks.merge(result.worker, (result.assignment, result.student))
        finally:
            gradebooks.close()
        for w in workers:
            w.join()
        counts = [sum(r.worker == k and r.processed for r in done.values()) for k in range(1, jobs + 1)]
        print("graded per worker: " + ", ".join(f"worker {k}: {n}" for k, n in enumerate(counts, start=1)),
              file=out, flush=True)
    lost = [t for t in tasks if t not in done]
    for a, s in lost:
        done[(a, s)] = TaskResult(a, s, 0, False, False, "no worker graded it (all workers stopped)")
    return [done[t] for t in tasks]


def _context():
    """How workers start: forked from this process, which imports nbgrader's autograde app first, so
    that N workers do not each import it again (about 1.3 s of CPU and more of wall time per worker).
    The fork is clean: no thread runs here yet (a queue starts its feeder thread on its first put,
    after the workers started), no gradebook connection is open, and each worker replaces its
    environment, so it still is a grader process of its own with its own sandbox user (the
    sandbox's user id is taken from the worker's process id). Where fork is missing: spawn."""
    if "fork" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    from il_course.nbgrader_cli import defer_rfc3987_syntax

    defer_rfc3987_syntax()
    import nbgrader.apps.autogradeapp  # noqa: F401
    import nbgrader.converters  # noqa: F401

    sys.stdout.flush()
    sys.stderr.flush()
    return multiprocessing.get_context("fork")


class _Merger:
    """The course's SQLite gradebook and the workers' copies, each opened once, merged one submission
    at a time as the workers report them (:func:`merge_submissions`). Nothing to do for a server."""

    def __init__(self, db_file: Path | None, urls: list[str]):
        self.db_file, self.urls = db_file, urls
        self.open: dict[int, object] = {}

    def _gradebook(self, key: int, url: str):
        from nbgrader.api import Gradebook

        if key not in self.open:
            self.open[key] = Gradebook(url)
        return self.open[key]

    def merge(self, worker: int, task: Task) -> None:
        if self.db_file is None:
            return
        dst = self._gradebook(0, f"sqlite:///{self.db_file}")
        _merge(self._gradebook(worker, self.urls[worker - 1]), dst, [task])

    def close(self) -> None:
        for gb in self.open.values():
            gb.close()
        self.open.clear()
