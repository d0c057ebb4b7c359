"""Command line: ``python -m il_course grade PATH.ipynb [--assignment NAME] [--json]``.

Grades one notebook with real nbgrader in a temporary course (visible and hidden tests, taken from
the course's ``solutions/``) and prints a table of test cells with points and the total. Exit code 0
when grading ran (whatever the score), 2 when it could not (no such file, unknown assignment, ...).
``--json`` prints the result as a JSON document (``il_course/grade_result.schema.json``,
docs/student_ci.md), also when grading could not run; ``python -m il_course summary FILES``
renders such documents as a Markdown table (a CI job summary).
"""

from __future__ import annotations

import argparse
import json
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m il_course", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    grade = sub.add_parser("grade", help="grade one notebook with real nbgrader")
    grade.add_argument("notebook", help="path to the .ipynb to grade")
    grade.add_argument("--assignment", help="assignment name (default: from the notebook's name)")
    grade.add_argument("--course", help="course checkout (default: found from the notebook's path)")
    grade.add_argument("--json", action="store_true", help="print the result as JSON")
    course = sub.add_parser("grade-course", help="autograde everything in submitted/ (what `make grade` runs)")
    course.add_argument("--course", default=".", help="the course folder (default: here)")
    course.add_argument("--force", action="store_true", help="grade already graded students again")
    course.add_argument("--unsandboxed", action="store_true",
                        help="grade without the OS sandbox (where there is none; see docs/grading_security.md)")
    course.add_argument("--timeout", type=int, help="seconds a cell may run (default: nbgrader_config.py)")
    course.add_argument("--jobs", type=int, default=1, help="worker processes grading at once (default: 1)")
    summary = sub.add_parser("summary", help="Markdown table of `grade --json` results (a CI job summary)")
    summary.add_argument("results", nargs="+", help="JSON files written by `grade --json`")
    dist = sub.add_parser("student-dist", help="build the student distribution (no solutions, hidden tests, mutants)")
    dist.add_argument("--out", default="dist/student", help="where to build it (emptied first)")
    dist.add_argument("--course", default=".", help="the course checkout (default: here)")
    args = parser.parse_args(argv)
    from il_course.nbgrader_cli import defer_rfc3987_syntax

    defer_rfc3987_syntax()  # before anything imports nbformat: a second of CPU per command

    if args.command == "grade-course":
        from il_course.grading import grade_course

        return grade_course(args.course, force=args.force, unsandboxed=args.unsandboxed, timeout=args.timeout,
                            jobs=args.jobs)
    if args.command == "student-dist":
        from il_course.distribution import build_student_distribution

        try:
            out = build_student_distribution(args.course, args.out)
        except (FileNotFoundError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(f"student distribution: {out}")
        return 0

    if args.command == "summary":
        return _summary(args.results)

    from il_course.grading import failure_json, grade_notebook, result_json

    try:
        result, source = grade_notebook(args.notebook, assignment=args.assignment,
                                        course_root=args.course)
    except (FileNotFoundError, ValueError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        if args.json:
            print(json.dumps(failure_json(args.notebook, str(exc).strip("'\"")), indent=2))
        return 2
    if args.json:
        print(json.dumps(result_json(result, source, args.notebook), indent=2))
    else:
        print(f"{result.assignment} / {result.notebook}")
        print(result.table())
        if source != "solutions":
            print("(visible tests only: this checkout has no solutions/, so hidden tests were not run)")
    return 0


def _summary(paths: list[str]) -> int:
    """Print the Markdown summary of grade results; 2 when a file is not one (named on stderr)."""
    from il_course.grading import markdown_summary, validate_result

    documents, status = [], 0
    for path in paths:
        try:
            with open(path) as f:
                document = json.load(f)
            validate_result(document)
        except (OSError, ValueError) as exc:  # json.JSONDecodeError is a ValueError
            print(f"error: {path}: {exc}", file=sys.stderr)
            documents.append({"schema_version": 1, "path": path, "error": f"no grade result ({exc})"})
            status = 2
            continue
        documents.append(document)
    print(markdown_summary(documents), end="")
    return status


if __name__ == "__main__":
    sys.exit(main())
