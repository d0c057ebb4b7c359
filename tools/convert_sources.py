"""Convert notebook sources to the course's current format (tools/nbsource.py); idempotent.

    python tools/convert_sources.py                      # every source in notebooks/
    python tools/convert_sources.py notebooks/lectures/04_dagger.py ...

It converts from either earlier format:

- the first, parsed by hand: ``# %% locked id=setup``, ``# %% solution id=f``,
  ``# %% tests id=test_f points=2``;
- jupytext's percent format with nbgrader's metadata in full on the marker line,
  ``# %% nbgrader={"grade": true, "grade_id": "test_f", "locked": true, "points": 2, "schema_version": 3,
  "solution": false}``;

to jupytext's percent format with the short form of that metadata, ``# %% nbgrader={"grade": true,
"grade_id": "test_f", "points": 2}`` (``nbsource.compact``). A converted source builds the same
notebook, byte for byte, as its original built; a source already in the current format is left as it
is. (``make notebooks`` also rewrites a source in the second format, or saved from JupyterLab with
the toolbar's full metadata, into the short form.) The old parser is kept below, as it was, to do the
first conversion; remove this file once no source in the first format is left anywhere.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import nbformat

sys.path.insert(0, str(Path(__file__).resolve().parent))
import nbsource  # noqa: E402

MARKER = re.compile(r"^# %%(.*)$")
KINDS = {"solution", "tests", "locked"}
KERNELSPEC = {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"}


SourceError = nbsource.SourceError


def _parse_header(words: str, where: str) -> dict:
    header = {"markdown": False, "kind": None, "id": None, "points": None}
    for word in words.split():
        if word == "[markdown]":
            header["markdown"] = True
        elif word in KINDS:
            if header["kind"] is not None:
                raise SourceError(f"{where}: a cell is one of {sorted(KINDS)}, got two kinds")
            header["kind"] = word
        elif word.startswith("id="):
            header["id"] = word[3:]
        elif word.startswith("points="):
            try:
                header["points"] = float(word[7:])
            except ValueError:
                raise SourceError(f"{where}: points must be a number, got {word!r}") from None
        elif word.startswith("#"):
            break  # a trailing comment on the marker line
        else:
            raise SourceError(f"{where}: unknown cell option {word!r} (use [markdown], "
                              f"{', '.join(sorted(KINDS))}, id=..., points=...)")
    kind = header["kind"]
    if kind and not header["id"]:
        raise SourceError(f"{where}: a {kind} cell needs id=<grade_id>")
    if kind == "tests" and header["points"] is None:
        raise SourceError(f"{where}: a tests cell needs points=<number>")
    if kind != "tests" and header["points"] is not None:
        raise SourceError(f"{where}: only tests cells carry points")
    if header["markdown"] and kind in {"solution", "tests"}:
        raise SourceError(f"{where}: markdown cells cannot be {kind} cells here")
    return header


def _nbgrader_metadata(header: dict) -> dict | None:
    kind = header["kind"]
    if kind is None:
        return None
    meta = {"grade": kind == "tests", "grade_id": header["id"], "locked": kind != "solution",
            "schema_version": 3, "solution": kind == "solution"}
    if kind == "tests":
        points = header["points"]
        meta["points"] = int(points) if points == int(points) else points
    return meta


def _markdown(lines: list[str], where: str) -> str:
    out = []
    for i, line in enumerate(lines):
        if line == "#":
            out.append("")
        elif line.startswith("# "):
            out.append(line[2:])
        elif line.strip() == "":
            out.append("")
        else:
            raise SourceError(f"{where}+{i + 1}: markdown lines start with '# ', got {line!r}")
    return "\n".join(out).strip("\n")


def parse_old(text: str, name: str = "<source>") -> nbformat.NotebookNode:
    """The notebook the old builder made from ``text`` (nbformat 4, outputs-free), unchanged."""
    cells, header, body, start = [], None, [], 0
    lines = text.splitlines()

    def flush():
        if header is None:
            if any(line.strip() for line in body):
                raise SourceError(f"{name}:1: text before the first '# %%' cell marker")
            return
        where = f"{name}:{start}"
        if header["markdown"]:
            cell = nbformat.v4.new_markdown_cell(_markdown(body, where))
        else:
            cell = nbformat.v4.new_code_cell("\n".join(body).strip("\n"))
        meta = _nbgrader_metadata(header)
        if meta:
            cell.metadata["nbgrader"] = meta
        cells.append(cell)

    for number, line in enumerate(lines, start=1):
        match = MARKER.match(line)
        if match:
            flush()
            header = _parse_header(match.group(1), f"{name}:{number}")
            body, start = [], number
        else:
            body.append(line)
    flush()

    ids = [c.metadata["nbgrader"]["grade_id"] for c in cells if "nbgrader" in c.metadata]
    dupes = sorted({i for i in ids if ids.count(i) > 1})
    if dupes:
        raise SourceError(f"{name}: grade_id used twice: {', '.join(dupes)}")
    nb = nbformat.v4.new_notebook(cells=cells)
    for i, cell in enumerate(nb.cells):
        cell["id"] = f"cell-{i:03d}"
    nb.metadata = {"kernelspec": dict(KERNELSPEC), "language_info": {"name": "python"}}
    nbformat.validate(nb)
    return nb


def convert(text: str, name: str = "<source>") -> str:
    """``text`` in the current format: converted from the first format, or from the second (nbgrader's
    metadata in full), and laid out as jupytext writes it. The converted source must build the notebook
    the original built, byte for byte, or the conversion stops."""
    nb = parse_old(text, name) if nbsource.is_old_format(text) else nbsource.parse(text, name)
    new = nbsource.write_source(nb)
    built = nbsource.parse(new, name)
    if nbformat.writes(built) != nbformat.writes(nb):
        raise SourceError(f"{name}: the converted source would build another notebook; convert it by hand")
    return new


def main(argv: list[str]) -> int:
    paths = [Path(a) for a in argv] or sorted((nbsource.SRC).glob("*/*.py"))
    status = 0
    for path in paths:
        text = path.read_text()
        try:
            new = convert(text, str(path))
        except SourceError as exc:
            print(f"error: {exc}", file=sys.stderr)
            status = 1
            continue
        if new != text:
            path.write_text(new)
            print(f"converted {path}")
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
