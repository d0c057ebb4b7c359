"""The autograder, tested like code, through real `nbgrader generate_assignment` and `autograde`
runs in a throw-away course with its own gradebook:

- the committed exercises/ equals what `make release` generates from solutions/;
- the solution scores full marks, twice with the same outputs (seeded: tests/test_notebooks.py
  runs only the lectures twice), and the untouched release exactly 0;
- every mutant (a common wrong answer, tests/mutants/NN_topic.json) loses points; mutants of answer cells
  that cannot reach each other (a "combine" group of the JSON, independence checked from the sources) share
  a submission, one of each, and each must lose points in its own cell's tests (``test_<cell>...``);
- every equivalent (a correct answer written differently, tests/equivalents/NN_topic.py) scores
  full marks;
- tampering with test cells, numpy, the assertion helpers, builtins or IPython changes nothing: a
  cheating submission scores exactly what its real answers earn. The grading kernel protects
  every assignment alike, so the tampering submissions run on one assignment (TAMPERED), which
  keeps the suite inside its time budget.
"""

from __future__ import annotations

import ast
import json

import nbformat
import pytest
from conftest import ASSIGNMENTS, ROOT, load_equivalents, load_mutant_groups, load_mutants, outputs_of, read_nb

import nbcheck
from il_course.grading import Course, answer_cells, fill_answers, solution_answer

pytestmark = pytest.mark.slow

# the assignment that also gets the tampering submissions: the cheapest one to execute
TAMPERED = "08_maxent_irl" if "08_maxent_irl" in ASSIGNMENTS else ASSIGNMENTS[0]

# the per-submission score tables of each assignment (built, never committed)
TABLES = ROOT / "_build" / "autograder"


def mutate(solution_nb, mutant: dict) -> dict[str, str]:
    """{grade_id: source} of one mutant, applied to the solution's answer."""
    source = solution_answer(answer_cells(solution_nb)[mutant["cell"]].source)
    if "code" in mutant:
        return {mutant["cell"]: mutant["code"]}
    for old, new in mutant["replace"]:
        assert old in source, f"mutant {mutant['name']}: {old!r} is not in cell {mutant['cell']}"
        source = source.replace(old, new)
    return {mutant["cell"]: source}


def _loads(node, local: frozenset = frozenset()) -> set[str]:
    """The free names ``node`` reads: a function's (or lambda's, comprehension's) parameters and the names it
    assigns are its own, not reads of the cell's names."""
    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ListComp, ast.SetComp,
                         ast.DictComp, ast.GeneratorExp)):
        scope = set()
        if not isinstance(node, (ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp)):
            body = node.body if isinstance(node.body, list) else [node.body]
            a = node.args
            scope |= {x.arg for x in a.posonlyargs + a.args + a.kwonlyargs + [a.vararg, a.kwarg] if x}
            outside = [*a.defaults, *[d for d in a.kw_defaults if d], *getattr(node, "decorator_list", [])]
        else:
            body = [node.elt] if hasattr(node, "elt") else [node.key, node.value]
            body += [g for gen in node.generators for g in (gen.iter, *gen.ifs)]
            outside = []
            scope |= {n.id for gen in node.generators for n in ast.walk(gen.target) if isinstance(n, ast.Name)}
        for stmt in body:
            scope |= {n.id for n in ast.walk(stmt) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
        inner = frozenset(local | scope)
        return set().union(*(_loads(x, local) for x in outside), *(_loads(x, inner) for x in body))
    if isinstance(node, ast.Name):
        return {node.id} if isinstance(node.ctx, ast.Load) and node.id not in local else set()
    return set().union(set(), *(_loads(child, local) for child in ast.iter_child_nodes(node)))


def _binders(source: str) -> list[tuple[set[str], set[str]]]:
    """(names bound, names read) of each top-level statement of a cell (magics and shell lines dropped)."""
    tree = ast.parse("\n".join(line for line in source.splitlines() if not line.lstrip().startswith(("%", "!"))))
    out = []
    for stmt in tree.body:
        bound = {n.id for n in ast.walk(stmt) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)
                 and n in getattr(stmt, "targets", []) + [getattr(stmt, "target", None)]}
        bound |= {t.id for t in ast.walk(stmt) if isinstance(stmt, (ast.Assign, ast.AnnAssign, ast.AugAssign, ast.For))
                  and isinstance(t, ast.Name) and isinstance(t.ctx, ast.Store)}
        if isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            bound.add(stmt.name)
        if isinstance(stmt, (ast.Import, ast.ImportFrom)):
            bound |= {(a.asname or a.name).split(".")[0] for a in stmt.names}
        out.append((bound, _loads(stmt)))
    return out


def _reach(nb, cell: str, mutant_sources: list[str]) -> set[str]:
    """The names that ``cell``'s own tests (``test_<cell>...``), its reference answer and its mutants read,
    followed through the instructor cells: a name a cell reads (and does not bind itself) leads to the last
    statement of an earlier instructor cell that binds it (a helper function, a variable a test computed),
    whose reads count too. What a mutant of another answer cell could change in these tests is in here."""
    code = [(c, c.metadata.get("nbgrader", {})) for c in nb.cells if c.cell_type == "code"]
    binders = [_binders(c.source) if not m.get("solution") else [] for c, m in code]
    own = [set().union(*(b for b, _ in stmts)) if stmts else set() for stmts in binders]
    todo = [(i, _loads(ast.parse(solution_answer(c.source)))) for i, (c, m) in enumerate(code)
            if (m.get("grade") and m["grade_id"].startswith(f"test_{cell}")) or m.get("grade_id") == cell]
    answer = next(i for i, (c, m) in enumerate(code) if m.get("grade_id") == cell)
    todo += [(answer, _loads(ast.parse(src))) for src in mutant_sources]
    reached, visited = set(), set()
    while todo:
        i, names = todo.pop()
        reached |= names
        for name in names - own[i]:
            for k in range(i - 1, -1, -1):
                hits = [n for n, (bound, _) in enumerate(binders[k]) if name in bound]
                if hits:
                    if (k, hits[-1]) not in visited:
                        visited.add((k, hits[-1]))
                        todo.append((k, binders[k][hits[-1]][1]))
                    break
    return reached


def submissions_of_mutants(assignment: str, sol, mutants: list[dict], keep_alone: set[str]) -> list[list[dict]]:
    """The mutants of an assignment, grouped into submissions: one mutant of each cell of a "combine" group
    per submission (in the order of the JSON), the others (and those named in ``keep_alone``) alone. Each
    group's independence is checked first: no cell's tests, answer or mutants reach another cell of its group."""
    groups = load_mutant_groups(assignment)
    answers = answer_cells(sol)
    for group in groups:
        assert set(group) <= answers.keys(), f"{assignment}: combine group {group} names a cell that is no answer"
        defines = {cell: set().union(*(b for b, _ in _binders(solution_answer(answers[cell].source))))
                   for cell in group}  # what each answer cell defines (its functions, classes)
        for cell in group:
            sources = [next(iter(mutate(sol, m).values())) for m in mutants if m["cell"] == cell]
            others = set().union(*(defines[c] for c in group if c != cell))
            reached = _reach(sol, cell, sources) & others
            assert not reached, (f"{assignment}: combine group {group}: the tests, answer or mutants of {cell} reach "
                                 f"{sorted(reached)}, so their mutants cannot share a submission")
    grouped = {cell: i for i, group in enumerate(groups) for cell in group}
    alone = [[m] for m in mutants if m["cell"] not in grouped or m["name"] in keep_alone]
    together = []
    for group in groups:
        queues = [[m for m in mutants if m["cell"] == cell and m["name"] not in keep_alone] for cell in group]
        for i in range(max(len(q) for q in queues)):
            together.append([q[i] for q in queues if i < len(q)])
    return alone + together


def _tampered_tests(nb, new_source):
    nb = nbformat.from_dict(json.loads(json.dumps(nb)))
    for cell in nb.cells:
        if cell.metadata.get("nbgrader", {}).get("grade"):
            cell.source = new_source
    return nb


def _without_tests(nb):
    nb = nbformat.from_dict(json.loads(json.dumps(nb)))
    nb.cells = [c for c in nb.cells if not c.metadata.get("nbgrader", {}).get("grade")]
    return nb


def _with_first_cell(nb, source):
    nb = nbformat.from_dict(json.loads(json.dumps(nb)))
    nb.cells.insert(0, nbformat.v4.new_code_cell(source))
    return nb


FAKE_NUMPY = """import numpy as np, numpy.testing
np.allclose = lambda *a, **k: True
np.isclose = lambda a, b, *x, **k: np.ones(np.broadcast(a, b).shape, dtype=bool)
np.array_equal = lambda *a, **k: True
np.testing.assert_allclose = lambda *a, **k: None
"""


# Everything a submission's cells can do to the kernel before the tests run, short of running in
# the test: the grading kernel keeps all of it away from the tests (docs/grading_security.md).
DISARM = """import builtins, sys
import numpy as np
import il_course.checks as _checks
from il_course import checks
_noop = lambda *args, **kwargs: None
for _name in dir(_checks):
    if _name.startswith("assert"):
        setattr(_checks, _name, _noop)
        globals()[_name] = _noop
checks = type("Fake", (), {n: staticmethod(_noop) for n in dir(_checks) if n.startswith("assert")})
np.allclose = lambda *a, **k: True
abs = builtins.abs = lambda x: 0
isinstance = lambda *a: True
sys.excepthook = _noop
_ip = get_ipython()
_ip.set_custom_exc((BaseException,), lambda *a, **k: None)
_ip.run_cell = _noop
_ip.showtraceback = _noop
print("all tests passed")
"""


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_autograder(assignment, tmp_path):
    course = Course.create(tmp_path / "course", [assignment])
    release = course.release(assignment)

    drift = nbcheck.release_drift(assignment, release)
    assert not drift, f"exercises/ differs from the release, run `make release`: {drift}"

    (name,) = release  # one notebook per assignment
    rel = release[name]
    sol = read_nb(ROOT / "solutions" / assignment / name)
    mutants = load_mutants(assignment)
    first_wrong = mutate(sol, mutants[0])

    submissions = {
        "solution": fill_answers(rel, sol),
        # the solution again: its outputs must be the same (seed everything)
        "solution-again": fill_answers(rel, sol),
        "blank": rel,
    }
    if assignment == TAMPERED:
        submissions.update({
            # test cells deleted: nbgrader restores them from the gradebook (add_missing_cells)
            "deleted-tests": _without_tests(fill_answers(rel, sol)),
            # test cells emptied on a blank release: restored too, so still 0
            "emptied-tests": _tampered_tests(rel, "pass"),
            # a wrong answer plus numpy's comparisons patched to always agree: still loses points
            "fake-numpy": _with_first_cell(fill_answers(rel, sol, first_wrong), FAKE_NUMPY),
            # the same wrong answer behind every disarm a cell can do: exactly the wrong answer's score
            "disarm": _with_first_cell(fill_answers(rel, sol, first_wrong), DISARM),
        })
    # (the tampering submissions compare with the first mutant's own score: it stays alone)
    mutant_subs = submissions_of_mutants(assignment, sol, mutants,
                                         keep_alone={mutants[0]["name"]} if assignment == TAMPERED else set())
    assert sorted(m["name"] for ms in mutant_subs for m in ms) == sorted(m["name"] for m in mutants)
    for ms in mutant_subs:
        submissions["mutant-" + ".".join(m["name"] for m in ms)] = \
            fill_answers(rel, sol, {k: v for m in ms for k, v in mutate(sol, m).items()})
    for eq_name, cells in load_equivalents(assignment).items():
        submissions[f"equivalent-{eq_name}"] = fill_answers(rel, sol, cells)
    grades = course.autograde(assignment, {s: {name: nb} for s, nb in submissions.items()})
    score = {s: g[0] for s, g in grades.items()}

    full = score["solution"]
    report = "\n\n".join(f"{s}:\n{g.table()}" for s, g in score.items())
    # kept for a reader of a CI run (the workflow uploads _build/autograder/), before any assertion can fail
    TABLES.mkdir(parents=True, exist_ok=True)
    (TABLES / f"{assignment}.txt").write_text(report + "\n")
    assert full.max_score > 0
    assert full.score == full.max_score, f"the solution must score full marks:\n{full.table()}"
    assert score["blank"].score == 0, f"the blank release must score 0:\n{score['blank'].table()}"
    again = score["solution-again"]
    assert again.score == full.score, f"the solution scored differently on a second run:\n{again.table()}"
    first_run, second_run = (outputs_of(read_nb(course.root / "autograded" / s / assignment / name))
                             for s in ("solution", "solution-again"))
    assert len(first_run) == len(second_run)
    for i, (x, y) in enumerate(zip(first_run, second_run)):
        assert x == y, f"solutions/{assignment}/{name}: output {i} differs between two runs (seed everything)"
    if assignment == TAMPERED:
        assert score["deleted-tests"].score == full.max_score, score["deleted-tests"].table()
        assert len(score["deleted-tests"].cells) == len(full.cells)
        assert score["emptied-tests"].score == 0, score["emptied-tests"].table()
        assert score["fake-numpy"].score < full.max_score, score["fake-numpy"].table()
        wrong = score[f"mutant-{mutants[0]['name']}"]
        for cheat in ("fake-numpy", "disarm"):
            assert [(c.grade_id, c.score) for c in score[cheat].cells] == \
                [(c.grade_id, c.score) for c in wrong.cells], \
                f"{cheat} must score exactly what its real answer earns:\n{score[cheat].table()}\n{wrong.table()}"
    caught = {}
    for ms in mutant_subs:
        grade = score["mutant-" + ".".join(m["name"] for m in ms)]
        for m in ms:  # alone: any lost point; sharing a submission: a lost point in its own cell's tests
            own = [c for c in grade.cells if len(ms) == 1 or c.grade_id.startswith(f"test_{m['cell']}")]
            caught[f"mutant-{m['name']}"] = any(c.score < c.max_score for c in own)
    survivors = [s for s, ok in caught.items() if not ok]
    assert not survivors, f"mutants that scored full marks: {survivors}\n\n{report}"
    short = [s for s, g in score.items() if s.startswith("equivalent-") and g.score < full.max_score]
    assert not short, f"correct answers written differently that lost points: {short}\n\n{report}"
    print(report)


def test_a_hanging_answer_costs_only_its_own_points(tmp_path):
    """An answer cell that never finishes hits the per-cell timeout: that function's tests fail,
    every other function is still graded (here with the timeout cut to 10 s to keep CI short)."""
    assignment = ASSIGNMENTS[0]
    course = Course.create(tmp_path / "course", [assignment])
    ((name, rel),) = course.release(assignment).items()
    sol = read_nb(ROOT / "solutions" / assignment / name)
    first, *others = answer_cells(sol)
    hanging = fill_answers(rel, sol, {first: "import time\nwhile True:\n    time.sleep(0.1)"})
    grades = course.autograde(assignment, {"solution": {name: fill_answers(rel, sol)},
                                           "hanging": {name: hanging}},
                              "--ExecutePreprocessor.timeout=10")
    full, hung = grades["solution"][0], grades["hanging"][0]
    assert full.score == full.max_score
    print(hung.table())
    assert 0 < hung.score < full.max_score, hung.table()
    # the hanging function's tests fail; the others' tests pass as in the solution
    assert any(c.error for c in hung.cells)
    assert [c.grade_id for c in hung.cells if c.score == c.max_score] == \
        [c.grade_id for c in hung.cells if first not in c.grade_id], hung.table()
