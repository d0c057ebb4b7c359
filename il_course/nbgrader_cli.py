"""``python -m il_course.nbgrader_cli ARGS``: nbgrader's command line (``python -m nbgrader ARGS``),
started without an import that costs every grading process more than a second of CPU.

jsonschema (which nbformat, and so nbgrader, imports) imports ``rfc3987_syntax`` where it is
installed (here a dependency of jupyter-events) only to check strings of the JSON-schema formats
"iri" and "iri-reference", and importing it compiles about 40 lark grammars: 1.3 s of CPU on this
course's machine, in every process that reads a notebook. No schema nbgrader or nbformat validates
uses those formats. :func:`defer_rfc3987_syntax` puts a stand-in in its place that imports the real
module the first time such a string is checked, so every check gives what it gave before and only a
process that makes one pays for the import. ``make grade`` (:func:`il_course.grading.grade_course`),
its workers (:mod:`il_course.parallel`), :class:`il_course.grading.Course` and ``python -m
il_course`` start nbgrader this way.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import types

_MODULE = "rfc3987_syntax"


def defer_rfc3987_syntax() -> None:
    """Make ``rfc3987_syntax`` import on first use (see the module docstring). Does nothing once
    jsonschema is imported, or where the module is not installed."""
    if _MODULE in sys.modules or "jsonschema" in sys.modules:
        return
    try:
        spec = importlib.util.find_spec(_MODULE)
    except (ImportError, ValueError):
        return
    if spec is None:
        return
    stub = types.ModuleType(_MODULE, "stand-in until rfc3987_syntax is first used (il_course.nbgrader_cli)")
    stub.__spec__ = spec

    def is_valid_syntax(*args, **kwargs):
        if sys.modules.get(_MODULE) is stub:
            del sys.modules[_MODULE]
        real = importlib.import_module(_MODULE)
        stub.is_valid_syntax = real.is_valid_syntax
        return real.is_valid_syntax(*args, **kwargs)

    def __getattr__(name):  # anything else of the module: the real one, imported now
        if name.startswith("__"):  # the import system asking what the stand-in is (__path__, ...)
            raise AttributeError(name)
        if sys.modules.get(_MODULE) is stub:
            del sys.modules[_MODULE]
        return getattr(importlib.import_module(_MODULE), name)

    stub.is_valid_syntax = is_valid_syntax
    stub.__getattr__ = __getattr__
    sys.modules[_MODULE] = stub


def main() -> None:
    defer_rfc3987_syntax()
    from nbgrader.apps.nbgraderapp import main as nbgrader_main

    nbgrader_main()


if __name__ == "__main__":
    main()
