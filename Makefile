# The course's commands. `make lab` and `make test` are all a newcomer needs (see README.md).
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# nbgrader shells out to `alembic`, and its kernels must be this environment's python
NBGRADER := PATH="$(abspath $(VENV))/bin:$$PATH" $(PY) -m nbgrader
LAB_ARGS ?=
PYTEST_ARGS ?=

.PHONY: lab test venv notebooks release html grade feedback bench clean lab-instructor work

# (Re)build .venv when it is missing or older than the pins. torch comes as the CPU build pinned there.
$(STAMP): environment.txt pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || \
	  { echo "error: the course needs Python >= 3.11; run with PYTHON=/path/to/python3.11"; exit 1; }
	@[ -x $(PY) ] || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r environment.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -e .
	@touch $(STAMP)

venv: $(STAMP)

# The student's JupyterLab: answers in work/ (below), lectures/ and exercises/ read-only, no instructor
# tools (jupyter/student/, il_course/lab.py). lab-instructor: every nbgrader tool, and jupytext to open
# the sources in notebooks/ as notebooks. (--allow-root only where make runs as root, e.g. in a container)
# (jupyter/common: both; the kernels' transport encrypted, so they print no warning about it. jupyter/instructor:
# a source saved from JupyterLab keeps its nbgrader metadata in the short form, tools/nbsource.py)
JUPYTER_PATHS = JUPYTER_CONFIG_PATH="$(1)$${JUPYTER_CONFIG_PATH:+:$$JUPYTER_CONFIG_PATH}"
LAB := $(VENV)/bin/jupyter lab --ServerApp.root_dir="$(CURDIR)" $(if $(filter 0,$(shell id -u)),--allow-root)
lab: $(STAMP) work
	$(call JUPYTER_PATHS,$(CURDIR)/jupyter/student:$(CURDIR)/jupyter/common) $(LAB) $(LAB_ARGS)

lab-instructor: $(STAMP)
	$(call JUPYTER_PATHS,$(CURDIR)/jupyter/instructor:$(CURDIR)/jupyter/common) $(LAB) $(LAB_ARGS)

# Each exercise's working copy, work/NN_topic.ipynb (gitignored), made once from exercises/ and never
# overwritten: exercises/ stays as released, so `git pull` brings new units without conflicts.
work:
	@mkdir -p work
	@for nb in exercises/*/*.ipynb; do [ -e "$$nb" ] || continue; copy="work/$$(basename "$$nb")"; \
	  [ -e "$$copy" ] || { cp "$$nb" "$$copy" && echo "new exercise: $$copy (your copy of $$nb)"; }; done

test: $(STAMP)
	$(PY) -m pytest -n 2 --dist loadgroup $(PYTEST_ARGS)

# notebooks/**/*.py -> lectures/*.ipynb and solutions/NN/NN.ipynb (outputs-free)
notebooks: $(STAMP)
	$(PY) tools/nbsource.py build

# solutions/ -> exercises/ (the student release), registered in the course gradebook
release: notebooks
	@for d in solutions/[0-9]*/; do a=$$(basename "$$d"); \
	  echo "release $$a"; \
	  $(NBGRADER) generate_assignment "$$a" --force --log-level=WARN || exit 1; \
	done

# The course as a static site in _build/html/ (built, never committed): the lectures executed, as pages,
# and a home page, index.html (units in order: learning goals, a figure, the lecture and the exercise).
# HTML_NOTEBOOKS picks other lectures.
HTML_NOTEBOOKS ?= lectures/*.ipynb
HTML_DIR ?= _build/html
html: $(STAMP)
	$(PY) tools/course_page.py --out "$(HTML_DIR)" $(HTML_NOTEBOOKS)

# Autograde everything in submitted/<student>/<assignment>/ into gradebook.db, export grades.csv
# (its status column says graded, not submitted or not graded). Each submission runs in the grading
# kernel inside a bubblewrap sandbox (docs/grading_security.md); where there is none, make grade
# stops unless UNSANDBOXED=1. Already graded students are skipped; `make grade FORCE=1` grades
# everyone again; TIMEOUT=seconds overrides a cell's time limit. A submission nbgrader cannot
# process (say, a corrupt or renamed notebook) does not stop the others: they are graded and
# exported, and make fails at the end, naming it.
grade: $(STAMP)
	@PATH="$(abspath $(VENV))/bin:$$PATH" $(PY) -m il_course grade-course $(if $(FORCE),--force) \
	  $(if $(UNSANDBOXED),--unsandboxed) $(if $(TIMEOUT),--timeout $(TIMEOUT)) $(if $(JOBS),--jobs $(JOBS))

feedback: $(STAMP)
	@for d in solutions/[0-9]*/; do a=$$(basename "$$d"); \
	  if ls autograded/*/"$$a" >/dev/null 2>&1; then \
	    $(NBGRADER) generate_feedback "$$a" --force || exit 1; \
	  fi; \
	done
	@echo "HTML feedback: feedback/<student>/<assignment>/"

bench: $(STAMP)
	$(PY) benchmarks/bench_envs.py
	$(PY) benchmarks/bench_irl.py
	$(PY) benchmarks/bench_notebooks.py
	$(PY) benchmarks/bench_grading.py
	$(PY) benchmarks/bench_scale.py $(BENCH_SCALE_ARGS)

clean:
	rm -rf autograded feedback _build .pytest_cache

# Grade one notebook the way the autograder will (hidden tests included where solutions/ exists),
# with this course's environment, from any terminal (JupyterLab's `python` may be another one):
#   make check NB=exercises/01_trajectory_likelihoods/01_trajectory_likelihoods.ipynb
.PHONY: check
check: $(STAMP)
	@[ -n "$(NB)" ] || { echo "usage: make check NB=path/to/notebook.ipynb"; exit 2; }
	$(PY) -m il_course grade "$(NB)"

# The student distribution of a graded class in $(STUDENT_DIST): lectures, exercises, il_course,
# environment.txt, a student README and Makefile; no solutions/, hidden tests or mutants (the
# build checks that nothing of them is in it).
STUDENT_DIST ?= dist/student
.PHONY: student-dist
student-dist: $(STAMP)
	$(PY) -m il_course student-dist --out "$(STUDENT_DIST)"

# Style and the repository's own configuration (DEVELOPING.md, "Checks before a commit"): ruff on every Python
# file and notebook source, the GitHub workflows against their schema, the pre-commit configuration. About 2 s.
# .ci/run (and so the workflow) runs it before the tests. `make hooks` installs the pre-commit hooks in this clone.
WORKFLOWS = $(wildcard .github/workflows/*.yml student/.github/workflows/*.yml)
.PHONY: lint hooks
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/check-jsonschema --builtin-schema vendor.github-workflows $(WORKFLOWS)
	$(VENV)/bin/pre-commit validate-config .pre-commit-config.yaml

hooks: $(STAMP)
	$(VENV)/bin/pre-commit install

# At class scale (docs/class_scale.md). `make grade JOBS=N` grades in N worker processes, with the scores
# of a serial run. DB selects the gradebook for every nbgrader command (release, grade, feedback, export):
#   make grade JOBS=2 DB=postgresql+psycopg2://grader@dbhost/il_course
# (default: SQLite, gradebook.db in the course folder). The same as the environment variable IL_COURSE_DB.
ifdef DB
export IL_COURSE_DB := $(DB)
endif

# nbgrader's exchange, for a class that fetches and submits through it (docs/class_scale.md). EXCHANGE is its
# folder (default: nbgrader's own, or what a hub's global nbgrader_config.py sets).
#   make publish ASSIGNMENT=01_trajectory_likelihoods   # exercises/<it> -> the exchange (FORCE=1 replaces it)
#   make collect                                        # each student's latest submission -> submitted/
#   make grade feedback return-feedback                 # grade, write feedback, hand it out
ifdef EXCHANGE
export IL_COURSE_EXCHANGE := $(abspath $(EXCHANGE))
endif
.PHONY: publish collect return-feedback
publish: $(STAMP)
	@[ -n "$(ASSIGNMENT)" ] || { echo "usage: make publish ASSIGNMENT=NN_topic"; exit 2; }
	$(NBGRADER) release_assignment "$(ASSIGNMENT)" $(if $(FORCE),--force)

collect: $(STAMP)
	@for d in solutions/[0-9]*/; do a=$$(basename "$$d"); \
	  $(NBGRADER) collect "$$a" --update || exit 1; \
	done

return-feedback: $(STAMP)
	@for d in solutions/[0-9]*/; do a=$$(basename "$$d"); \
	  if ls feedback/*/"$$a" >/dev/null 2>&1; then \
	    $(NBGRADER) release_feedback "$$a" || exit 1; \
	  fi; \
	done
