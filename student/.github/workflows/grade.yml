# Checks every exercise on every push, with the course's own grader, and shows the per-test table
# as the job summary (the run's page on GitHub). It runs the visible tests only, as `make grade`
# does on your machine: the grader also runs hidden tests. The job fails only when a notebook could
# not be graded at all (an unreadable notebook, or one outside its exercise folder), not because of the score.
name: grade
on:
  push:
  workflow_dispatch:
permissions:
  contents: read
jobs:
  grade:
    runs-on: ubuntu-24.04
    timeout-minutes: 60
    env:
      # torch's CPU build (the default wheel on Linux pulls several GB of CUDA)
      PIP_EXTRA_INDEX_URL: https://download.pytorch.org/whl/cpu
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
          cache-dependency-path: environment.txt
      - name: Install the pinned environment
        run: make venv PYTHON=python3
      - name: Grade each exercise
        run: |
          mkdir -p grades
          status=0
          # your copies (work/, made by make lab); a repository without any yet: the exercises as released
          notebooks=$(ls work/*.ipynb 2>/dev/null || ls exercises/*/*.ipynb)
          for nb in $notebooks; do
            name=$(basename "$nb" .ipynb)
            .venv/bin/python -m il_course grade "$nb" --json > "grades/$name.json" || status=1
          done
          .venv/bin/python -m il_course summary grades/*.json >> "$GITHUB_STEP_SUMMARY"
          exit $status
      - name: Keep the results
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: grades
          path: grades/
