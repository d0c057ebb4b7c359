# The student edition's commands: `make lab` to work, `make grade` to check your exercises.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
LAB_ARGS ?=
NB ?= $(wildcard work/*.ipynb)

.PHONY: lab venv grade check work

$(STAMP): environment.txt pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || \
	  { echo "error: the course needs Python >= 3.11; run with PYTHON=/path/to/python3.11"; exit 1; }
	@[ -x $(PY) ] || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r environment.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -e .
	@touch $(STAMP)

venv: $(STAMP)

# JupyterLab on your copies in work/ (below); lectures/ and exercises/ are shown read-only (jupyter/student/,
# il_course/lab.py), so that `git pull` always updates them cleanly. (--allow-root only where make runs as root)
lab: $(STAMP) work
	JUPYTER_CONFIG_PATH="$(CURDIR)/jupyter/student:$(CURDIR)/jupyter/common$${JUPYTER_CONFIG_PATH:+:$$JUPYTER_CONFIG_PATH}" \
	  $(VENV)/bin/jupyter lab --ServerApp.root_dir="$(CURDIR)" $(if $(filter 0,$(shell id -u)),--allow-root) $(LAB_ARGS)

# Your copy of each exercise, work/NN_topic.ipynb, made once from exercises/ and never overwritten: answer,
# check and submit that copy. A new unit's exercise gets its copy at the next `make lab` (or `make work`).
work:
	@mkdir -p work
	@for nb in exercises/*/*.ipynb; do [ -e "$$nb" ] || continue; copy="work/$$(basename "$$nb")"; \
	  [ -e "$$copy" ] || { cp "$$nb" "$$copy" && echo "new exercise: $$copy (your copy of $$nb)"; }; done

# Grade each notebook in NB (default: your copy of every exercise, work/*.ipynb) on the visible tests.
grade: $(STAMP) work
	@status=0; for nb in $(NB); do \
	  PATH="$(abspath $(VENV))/bin:$$PATH" $(PY) -m il_course grade "$$nb" || status=1; echo; \
	done; exit $$status

# One notebook, as the exercises' text says: make check NB=work/NN_topic.ipynb
check: $(STAMP)
	@[ -n "$(NB)" ] || { echo "usage: make check NB=path/to/notebook.ipynb"; exit 2; }
	PATH="$(abspath $(VENV))/bin:$$PATH" $(PY) -m il_course grade "$(NB)"
