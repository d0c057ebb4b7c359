"""Notebook sources (jupytext's percent format) -> notebooks (see DEVELOPING.md, "Notebook source format").

    python tools/nbsource.py build           # notebooks/**/*.py -> lectures/lecture_*.ipynb, solutions/NN/NN.ipynb
    python tools/nbsource.py check           # exit 1 when a committed notebook differs from its source

A source is a Python script in jupytext's percent format with the settings of notebooks/jupytext.toml:
cells start at ``# %%`` lines, markdown cells at ``# %% [markdown]``, and an nbgrader cell carries
on its marker line the nbgrader metadata that says what it is, and nothing that follows from that:

    # %% nbgrader={"grade_id": "setup", "locked": true}               read-only
    # %% nbgrader={"grade_id": "f", "solution": true}                 an answer (unlocked)
    # %% nbgrader={"grade": true, "grade_id": "test_f", "points": 2}  autograder tests (locked)

This is nbgrader's own cell metadata with the keys that are false or implied left out, which is how
nbgrader's Create Assignment toolbar reads it (a missing key is false; a graded cell is locked), and
jupytext's own ``key=value`` cell metadata, so JupyterLab opens a source as a notebook with its cell
types shown. The build fills in the rest (``expand``: locked, schema 3, false flags); a source whose
metadata the toolbar wrote in full (``"locked": true, "schema_version": 3, "task": false``) builds
the same notebook, and ``build`` writes it back in the short form (``compact``), as does the
instructor's JupyterLab when it saves a source (jupyter/instructor/jupyter_server_config.py).

The committed notebooks are outputs-free and byte-identical to what ``build`` writes, so a diff in
review is a diff of the ``.py`` source. ``build`` also rewrites a source into jupytext's own layout
(blank lines between cells) when it differs, so that saving it from JupyterLab changes nothing.
"""

from __future__ import annotations

import copy
import json
import re
import sys
from pathlib import Path

import jupytext
import nbformat
from jupytext.config import JupytextConfiguration

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "notebooks"
CONFIG = SRC / "jupytext.toml"
FORMAT = "py:percent"
KERNELSPEC = {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"}
# A lecture's file name says what it is, so that its tab in JupyterLab differs from its exercise's.
LECTURE_PREFIX = "lecture_"
MARKER = re.compile(r"^# %%(.*)$")
HEADER = re.compile(r"^(?P<markdown> \[markdown\])?(?: nbgrader=(?P<meta>\{.*\}))?\s*$")
OLD_WORDS = re.compile(r"(?:^|\s)(?:locked|solution|tests|id=\S*|points=\S*)(?=\s|$)")
CONVERTER = "python tools/convert_sources.py"


class SourceError(ValueError):
    """A notebook source that cannot be built; the message names file and line."""


# notebooks/jupytext.toml says the same for JupyterLab (tested); a copy of the course without it builds alike
SETTINGS = {"notebook_metadata_filter": "-all", "cell_metadata_filter": "nbgrader,-all"}


def config() -> JupytextConfiguration:
    return JupytextConfiguration(**SETTINGS)


def is_old_format(text: str) -> bool:
    """True for a source in the course's first, hand-parsed format (``# %% tests id=... points=2``)."""
    for line in text.splitlines():
        match = MARKER.match(line)
        if match and not HEADER.match(match.group(1)) and OLD_WORDS.search(match.group(1).split(" #")[0]):
            return True
    return False


def _check_layout(text: str, name: str) -> None:
    """What jupytext would accept silently but the course does not: text before the first cell, a
    marker jupytext would read as a title or as other metadata, uncommented markdown."""
    if is_old_format(text):
        raise SourceError(f"{name}: written in the old source format (`# %% tests id=... points=...`); "
                          f"convert it with `{CONVERTER} {name}`")
    markdown, seen = False, False
    for number, line in enumerate(text.splitlines(), start=1):
        where = f"{name}:{number}"
        match = MARKER.match(line)
        if match:
            header = HEADER.match(match.group(1))
            if not header:
                raise SourceError(f"{where}: a cell marker is `# %%`, `# %% [markdown]` or `# %% nbgrader={{...}}` "
                                  f"(JSON), got {line!r}")
            if header["meta"]:
                try:
                    json.loads(header["meta"])
                except ValueError as exc:
                    raise SourceError(f"{where}: nbgrader metadata is not JSON ({exc})") from None
            markdown, seen = bool(header["markdown"]), True
        elif not seen and line.strip():
            raise SourceError(f"{where}: text before the first '# %%' cell marker")
        elif markdown and line.strip() and not line.startswith("#"):
            raise SourceError(f"{where}: markdown lines start with '# ', got {line!r}")


# the keys an nbgrader cell may carry (nbgrader's schema 3); the course uses three of its cell types
NBGRADER_ALL_KEYS = {"grade", "grade_id", "locked", "points", "schema_version", "solution", "task"}


def expand(meta: object, where: str = "<cell>", markdown: bool = False) -> dict:
    """nbgrader's full metadata (schema 3, as the built notebooks carry it) of a cell whose source says
    ``meta``: the short form (``compact``) or the full one, as nbgrader's toolbar writes it."""
    if not isinstance(meta, dict) or not meta.get("grade_id") or not isinstance(meta["grade_id"], str):
        raise SourceError(f"{where}: nbgrader metadata needs a grade_id, e.g. "
                          f'nbgrader={{"grade_id": "f", "solution": true}}, got {meta!r}')
    unknown = sorted(set(meta) - NBGRADER_ALL_KEYS)
    if unknown:
        raise SourceError(f"{where}: unknown nbgrader metadata {unknown} (the keys are {sorted(NBGRADER_ALL_KEYS)})")
    flags = {key: meta.get(key, False) for key in ("grade", "solution", "task")}
    for key, value in [*flags.items(), ("locked", meta.get("locked", False))]:
        if not isinstance(value, bool):
            raise SourceError(f"{where}: nbgrader's {key!r} is true or false, got {value!r}")
    if meta.get("schema_version", 3) != 3:
        raise SourceError(f"{where}: nbgrader metadata follows schema 3, got {meta['schema_version']!r}")
    if flags["task"] or flags["grade"] and flags["solution"]:
        raise SourceError(f"{where}: manually graded cells (tasks, answers with points) are not used in this "
                          f"course: a cell is read-only, an answer (solution) or autograder tests (grade)")
    grade, solution = flags["grade"], flags["solution"]
    locked = meta.get("locked", grade)
    if solution and locked or grade and not locked:
        raise SourceError(f"{where}: solution cells are unlocked and tests cells locked, got {meta!r}")
    if not (grade or solution or locked):
        raise SourceError(f"{where}: an nbgrader cell is read-only (\"locked\": true), an answer "
                          f"(\"solution\": true) or autograder tests (\"grade\": true), got {meta!r}")
    points = meta.get("points")
    if grade and (isinstance(points, bool) or not (isinstance(points, (int, float)) and points > 0)):
        raise SourceError(f"{where}: a graded (tests) cell needs points > 0, got {points!r}")
    if not grade and points is not None:
        raise SourceError(f"{where}: only graded (tests) cells carry points")
    if markdown and (grade or solution):
        raise SourceError(f"{where}: markdown cells cannot be solution or tests cells here")
    full = {"grade": grade, "grade_id": meta["grade_id"], "locked": locked, "schema_version": 3, "solution": solution}
    if grade:
        full["points"] = points
    return dict(sorted(full.items()))


def compact(meta: dict) -> dict:
    """The short form of nbgrader metadata ``meta`` (full or short): the grade_id, the one flag that is
    true (grade, solution or locked) and a graded cell's points; ``expand`` gives the rest back."""
    full = expand(meta)
    short = {"grade_id": full["grade_id"]}
    if full["grade"]:
        short.update(grade=True, points=full["points"])
    elif full["solution"]:
        short["solution"] = True
    else:
        short["locked"] = True
    return dict(sorted(short.items()))


def canonical(text: str, name: str = "<source>") -> str:
    """Source ``text`` as the course keeps it: laid out as jupytext writes it, nbgrader metadata short."""
    return write_source(parse(text, name))


def parse(text: str, name: str = "<source>") -> nbformat.NotebookNode:
    """Build a notebook (nbformat 4, outputs-free) from a percent-format source ``text``."""
    _check_layout(text, name)
    nb = jupytext.reads(text, fmt=FORMAT, config=config())
    ids = []
    for i, cell in enumerate(nb.cells):
        meta = cell.metadata.get("nbgrader")
        cell.metadata = nbformat.NotebookNode()
        if meta is not None:
            meta = expand(meta, f"{name}: cell {i + 1}", markdown=cell.cell_type == "markdown")
            cell.metadata["nbgrader"] = meta
            ids.append(meta["grade_id"])
        cell["id"] = f"cell-{i:03d}"
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    dupes = sorted({i for i in ids if ids.count(i) > 1})
    if dupes:
        raise SourceError(f"{name}: grade_id used twice: {', '.join(dupes)}")
    nb.metadata = nbformat.NotebookNode(kernelspec=dict(KERNELSPEC), language_info={"name": "python"})
    nbformat.validate(nb)
    return nb


def compact_markers(text: str) -> str:
    """``text`` with the nbgrader metadata of each marker line in the short form, nothing else changed
    (what the instructor's JupyterLab applies to a source it saves; a line it cannot read stays)."""
    from jupytext.cell_metadata import dumps

    lines = text.split("\n")
    for i, line in enumerate(lines):
        match = MARKER.match(line)
        header = HEADER.match(match.group(1)) if match else None
        if header and header["meta"]:
            try:
                short = compact(json.loads(header["meta"]))
            except (ValueError, SourceError):
                continue
            lines[i] = "# %%" + (" [markdown]" if header["markdown"] else "") + " nbgrader=" + dumps(short)
    return "\n".join(lines)


def write_source(nb: nbformat.NotebookNode) -> str:
    """The source of notebook ``nb``, as jupytext (and so JupyterLab) writes it, nbgrader metadata short."""
    nb = copy.deepcopy(nb)
    for cell in nb.cells:
        if "nbgrader" in cell.metadata:
            cell.metadata["nbgrader"] = compact(cell.metadata["nbgrader"])
    return jupytext.writes(nb, fmt=FORMAT, config=config())


def targets() -> dict[Path, Path]:
    """Map each source file to the notebook it builds."""
    out = {}
    for src in sorted((SRC / "lectures").glob("*.py")):
        out[src] = ROOT / "lectures" / (LECTURE_PREFIX + src.stem + ".ipynb")
    for src in sorted((SRC / "solutions").glob("*.py")):
        out[src] = ROOT / "solutions" / src.stem / (src.stem + ".ipynb")
    return out


def build(src: Path) -> tuple[str, str]:
    """(the notebook's text, the source in jupytext's canonical layout) of source file ``src``."""
    nb = parse(src.read_text(), str(src.relative_to(ROOT)))
    return nbformat.writes(nb) + "\n", write_source(nb)


def render(src: Path) -> str:
    return build(src)[0]


def main(argv: list[str]) -> int:
    command = argv[0] if argv else "build"
    if command not in {"build", "check"}:
        print(__doc__)
        return 2
    stale, errors = [], []
    built = targets()
    for src, dst in built.items():
        try:
            text, canonical = build(src)
        except SourceError as exc:
            errors.append(str(exc))
            continue
        if command == "build":
            if canonical != src.read_text():
                src.write_text(canonical)
                print(f"laid out {src.relative_to(ROOT)} as jupytext writes it")
            dst.parent.mkdir(parents=True, exist_ok=True)
            if not dst.exists() or dst.read_text() != text:
                dst.write_text(text)
                print(f"built {dst.relative_to(ROOT)}")
        elif not dst.exists() or dst.read_text() != text or canonical != src.read_text():
            stale.append(str(dst.relative_to(ROOT)))
    # a lecture notebook whose source is gone (or renamed) would be served and tested as if current
    for orphan in sorted(set((ROOT / "lectures").glob("*.ipynb")) - set(built.values())):
        if command == "build":
            orphan.unlink()
            print(f"removed {orphan.relative_to(ROOT)} (no source in notebooks/lectures/)")
        else:
            stale.append(str(orphan.relative_to(ROOT)))
    for message in errors:
        print(f"error: {message}", file=sys.stderr)
    if stale:
        print("out of date with notebooks/ (run `make notebooks`): " + ", ".join(stale))
    return 1 if stale or errors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
