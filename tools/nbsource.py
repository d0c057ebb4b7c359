"""Percent-format notebook sources -> notebooks (see DEVELOPING.md, "Notebook source format").

    python tools/nbsource.py build           # notebooks/**/*.py -> lectures/*.ipynb, solutions/NN/NN.ipynb
    python tools/nbsource.py check           # exit 1 when a committed notebook differs from its source

The committed notebooks are outputs-free and byte-identical to what ``build`` writes, so a diff in
review is a diff of the ``.py`` source.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "notebooks"
MARKER = re.compile(r"^# %%(.*)$")
KINDS = {"solution", "tests", "locked"}
KERNELSPEC = {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"}


class SourceError(ValueError):
    """A notebook source that cannot be built; the message names file and line."""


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


def parse(text: str, name: str = "<source>") -> nbformat.NotebookNode:
    """Build a notebook (nbformat 4, outputs-free) from percent-format ``text``."""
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


def targets() -> dict[Path, Path]:
    """Map each source file to the notebook it builds."""
    out = {}
    for src in sorted((SRC / "lectures").glob("*.py")):
        out[src] = ROOT / "lectures" / (src.stem + ".ipynb")
    for src in sorted((SRC / "solutions").glob("*.py")):
        out[src] = ROOT / "solutions" / src.stem / (src.stem + ".ipynb")
    return out


def render(src: Path) -> str:
    return nbformat.writes(parse(src.read_text(), str(src.relative_to(ROOT)))) + "\n"


def main(argv: list[str]) -> int:
    command = argv[0] if argv else "build"
    if command not in {"build", "check"}:
        print(__doc__)
        return 2
    stale = []
    for src, dst in targets().items():
        text = render(src)
        if command == "build":
            dst.parent.mkdir(parents=True, exist_ok=True)
            if not dst.exists() or dst.read_text() != text:
                dst.write_text(text)
                print(f"built {dst.relative_to(ROOT)}")
        elif not dst.exists() or dst.read_text() != text:
            stale.append(str(dst.relative_to(ROOT)))
    if stale:
        print("out of date with notebooks/ (run `make notebooks`): " + ", ".join(stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
