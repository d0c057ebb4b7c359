"""Notebook sources in jupytext's percent format (tools/nbsource.py), and the converter from the first,
hand-parsed format (tools/convert_sources.py): the round trip source -> notebook -> source changes
nothing, and a converted source builds the notebook the old builder built, byte for byte."""

from __future__ import annotations

import jupytext
import nbformat
import pytest
from conftest import LECTURES, ROOT, SOLUTIONS, read_nb

import convert_sources
import nbsource

SOURCES = sorted(nbsource.targets())

NEW = '''# %% [markdown]
# # Title
#
# text

# %%
x = 1


# %% nbgrader={"grade_id": "f", "solution": true}
def f():
    ### BEGIN SOLUTION
    return 1
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_f", "points": 2}
assert f() == 1
'''

OLD = '''# %% [markdown]
# # Title
#
# text

# %%
x = 1

# %% solution id=f
def f():
    ### BEGIN SOLUTION
    return 1
    ### END SOLUTION

# %% tests id=test_f points=2  # comment
assert f() == 1
'''


def _rel(p):
    return str(p.relative_to(ROOT))


def test_jupyterlab_writes_sources_with_the_builders_settings():
    from jupytext.config import find_jupytext_configuration_file, load_jupytext_configuration_file

    for src in SOURCES:  # the file jupytext finds for each source, as JupyterLab's extension does
        assert find_jupytext_configuration_file(str(src.parent)) == str(nbsource.CONFIG)
    lab = load_jupytext_configuration_file(str(nbsource.CONFIG))
    for key, value in nbsource.SETTINGS.items():
        assert getattr(lab, key) == value


def test_nbsource_builds_nbgrader_cells():
    nb = nbsource.parse(NEW)
    assert [c.cell_type for c in nb.cells] == ["markdown", "code", "code", "code"]
    assert nb.cells[0].source == "# Title\n\ntext"
    assert nb.cells[2].metadata == {"nbgrader": {
        "grade": False, "grade_id": "f", "locked": False, "schema_version": 3, "solution": True}}
    assert nb.cells[3].metadata["nbgrader"]["points"] == 2
    assert [c.id for c in nb.cells] == ["cell-000", "cell-001", "cell-002", "cell-003"]
    assert nb.metadata == {"kernelspec": nbsource.KERNELSPEC, "language_info": {"name": "python"}}
    assert nbsource.parse(NEW) == nb  # deterministic, ids included
    assert nbsource.write_source(nb) == NEW


META = '{"grade": %s, "grade_id": "a", "locked": %s, "schema_version": 3, "solution": %s%s}'
TESTS = META % ("true", "true", "false", ', "points": 1')


@pytest.mark.parametrize("bad, message", [
    ("# %% tests id=t points=1\nassert 1\n", "old source format.*convert_sources.py"),
    ("# %% locked id=setup\nx = 1\n", "old source format.*convert_sources.py"),
    ("# %% solution id=f  # why\nx = 1\n", "old source format.*convert_sources.py"),
    ("x = 1\n# %%\n", "before the first"),
    ("# %% [markdown]\nnot a comment\n", "markdown lines start with"),
    ("# %% my title\nx = 1\n", "a cell marker is"),
    ("# %% tags=[\"x\"]\nx = 1\n", "a cell marker is"),
    ("# %% nbgrader={\"grade\": tru}\nx = 1\n", "not JSON"),
    ("# %% nbgrader={\"grade_id\": \"a\"}\nx = 1\n", "is read-only .* an answer .* or autograder tests"),
    ("# %% nbgrader={\"locked\": true}\nx = 1\n", "needs a grade_id"),
    ("# %% nbgrader={\"grade_id\": \"a\", \"locked\": true, \"hidden\": true}\nx = 1\n", "unknown nbgrader metadata"),
    ("# %% nbgrader={\"grade_id\": \"a\", \"locked\": \"yes\"}\nx = 1\n", "true or false"),
    ("# %% nbgrader={\"grade_id\": \"a\", \"task\": true}\nx = 1\n", "manually graded"),
    ("# %% nbgrader={\"grade\": true, \"grade_id\": \"a\", \"points\": 1, \"solution\": true}\nx = 1\n",
     "manually graded"),
    ("# %% nbgrader={\"grade\": true, \"grade_id\": \"a\", \"points\": true}\nx = 1\n", "needs points > 0"),
    ("# %% nbgrader={\"grade_id\": \"a\", \"locked\": true, \"schema_version\": 2}\nx = 1\n", "schema 3"),
    ("# %% nbgrader=" + META % ("true", "true", "false", "") + "\nassert 1\n", "needs points > 0"),
    ("# %% nbgrader=" + META % ("true", "true", "false", ', "points": 0') + "\nassert 1\n", "needs points > 0"),
    ("# %% nbgrader=" + META % ("false", "true", "false", ', "points": 1') + "\nx = 1\n", "only graded"),
    ("# %% [markdown] nbgrader=" + TESTS + "\n# text\n", "markdown cells cannot"),
    ("# %% nbgrader=" + META % ("false", "true", "true", "") + "\nx = 1\n", "unlocked"),
    ("# %% nbgrader=" + TESTS + "\nassert 1\n\n# %% nbgrader=" + TESTS + "\nassert 1\n", "grade_id used twice"),
])
def test_nbsource_rejects_bad_sources(bad, message):
    with pytest.raises(nbsource.SourceError, match=message):
        nbsource.parse(bad)


@pytest.mark.parametrize("src", SOURCES, ids=_rel)
def test_source_notebook_source_round_trip_changes_nothing(src):
    """The committed notebook, written back as a script, is its source to the byte. So is a notebook as
    JupyterLab holds it, with the metadata the frontend and nbgrader's toolbar add (trusted, editable,
    jupytext's own, nbgrader's metadata in full with a task flag), once jupytext has written it the way
    the instructor's JupyterLab saves it: its hook (compact_markers) shortens the marker lines, and that
    script builds the committed notebook too."""
    text = src.read_text()
    committed = read_nb(nbsource.targets()[src])
    assert nbsource.write_source(committed) == text, f"run `make notebooks` ({_rel(src)} is not laid out)"
    assert nbformat.writes(nbsource.parse(text, _rel(src))) + "\n" == nbformat.writes(committed) + "\n"
    in_lab = read_nb(nbsource.targets()[src])
    in_lab.metadata["jupytext"] = {"formats": "py:percent"}
    for cell in in_lab.cells:
        cell.metadata["trusted"] = True
        cell.metadata["editable"] = "nbgrader" not in cell.metadata
        if "nbgrader" in cell.metadata:
            cell.metadata["nbgrader"]["task"] = False
    assert nbsource.write_source(in_lab) == text
    saved = jupytext.writes(in_lab, fmt=nbsource.FORMAT, config=nbsource.config())
    assert nbformat.writes(nbsource.parse(saved)) == nbformat.writes(committed)
    assert nbsource.compact_markers(saved) == text


def test_short_and_full_nbgrader_metadata_build_the_same_cell():
    """The short form is what nbgrader's toolbar reads as the same cell type (a missing key is false, a
    graded cell locked): the build fills in the rest, exactly as nbgrader writes it."""
    full = {"tests": {"grade": True, "grade_id": "t", "locked": True, "points": 2, "schema_version": 3,
                      "solution": False},
            "solution": {"grade": False, "grade_id": "t", "locked": False, "schema_version": 3, "solution": True},
            "readonly": {"grade": False, "grade_id": "t", "locked": True, "schema_version": 3, "solution": False}}
    short = {"tests": {"grade": True, "grade_id": "t", "points": 2}, "solution": {"grade_id": "t", "solution": True},
             "readonly": {"grade_id": "t", "locked": True}}
    for kind in full:
        assert nbsource.expand(short[kind]) == full[kind] == nbsource.expand({**full[kind], "task": False})
        assert nbsource.compact(full[kind]) == short[kind] == nbsource.compact(short[kind])
        assert list(nbsource.expand(short[kind])) == sorted(full[kind])  # nbgrader's (sorted) key order
    assert nbsource.expand({"grade": True, "grade_id": "t", "points": 0.5})["points"] == 0.5


def _old_format(nb: nbformat.NotebookNode) -> str:
    """The source the first, hand-parsed format had for ``nb`` (DEVELOPING.md before jupytext)."""
    cells = []
    for cell in nb.cells:
        header = "# %%"
        if cell.cell_type == "markdown":
            header += " [markdown]"
            body = "\n".join("# " + line if line else "#" for line in cell.source.split("\n"))
        else:
            body = cell.source
        meta = cell.metadata.get("nbgrader")
        if meta:
            kind = "solution" if meta["solution"] else "tests" if meta["grade"] else "locked"
            header += f" {kind} id={meta['grade_id']}" + (f" points={meta['points']}" if kind == "tests" else "")
        cells.append(header + "\n" + body)
    return "\n\n".join(cells) + "\n"


@pytest.mark.parametrize("path", LECTURES + SOLUTIONS, ids=_rel)
def test_a_source_in_the_old_format_converts_to_the_same_notebook(path):
    """Each committed notebook, written in the old format: the old parser builds it again (so the
    writer above is faithful), the builder rejects it naming the converter, and the converter turns
    it into exactly the committed source, which builds exactly the committed notebook."""
    committed = read_nb(path)
    old = _old_format(committed)
    assert nbformat.writes(convert_sources.parse_old(old)) == nbformat.writes(committed)
    (src,) = [s for s, dst in nbsource.targets().items() if dst == path]
    if any("nbgrader" in c.metadata for c in committed.cells):
        assert nbsource.is_old_format(old)
        with pytest.raises(nbsource.SourceError, match="convert_sources.py"):
            nbsource.parse(old)
    new = convert_sources.convert(old, _rel(src))
    assert new == src.read_text()
    assert convert_sources.convert(new) == new  # idempotent
    assert nbformat.writes(nbsource.parse(new)) == nbformat.writes(committed)


def test_the_converter_keeps_what_the_old_format_said(tmp_path):
    new = convert_sources.convert(OLD)
    assert new == NEW
    assert nbformat.writes(nbsource.parse(new)) == nbformat.writes(convert_sources.parse_old(OLD))
    path = tmp_path / "04_topic.py"
    path.write_text(OLD)
    assert convert_sources.main([str(path)]) == 0
    assert path.read_text() == NEW
    assert convert_sources.main([str(path)]) == 0 and path.read_text() == NEW


@pytest.mark.parametrize("bad, message", [
    ("# %% tests id=t\nassert 1\n", "needs points"),
    ("# %% solution\nx = 1\n", "needs id="),
    ("# %% bogus id=a\n", "unknown cell option"),
    ("# %% solution id=a\n# %% solution id=a\n", "grade_id used twice"),
    ("# %% locked id=a points=1\n", "only tests cells carry points"),
])
def test_the_old_parser_still_rejects_what_it_rejected(bad, message):
    with pytest.raises(convert_sources.SourceError, match=message):
        convert_sources.parse_old(bad)
