"""Execution time of every lecture and solution notebook (budget: 60 s each on 2 cores; exercises
aim for 20 s since the autograder tests run them many times).

    python benchmarks/bench_notebooks.py [PATH.ipynb ...]

Exit code 1 when a notebook fails or exceeds its budget.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
BUDGET = {"lectures": 60.0, "solutions": 20.0}


def main(paths: list[str]) -> int:
    notebooks = [Path(p).resolve() for p in paths] or (
        sorted((ROOT / "lectures").glob("*.ipynb")) + sorted((ROOT / "solutions").glob("*/*.ipynb")))
    failed = False
    print(f"{'notebook':<62} {'seconds':>8} {'budget':>7}  verdict")
    for path in notebooks:
        nb = nbformat.read(path, as_version=4)
        kind = path.relative_to(ROOT).parts[0]
        budget = BUDGET.get(kind, 60.0)
        start = time.perf_counter()
        try:
            NotebookClient(nb, timeout=300, kernel_name="python3",
                           resources={"metadata": {"path": str(path.parent)}}).execute()
            seconds = time.perf_counter() - start
            verdict = "PASS" if seconds <= budget else "SLOW"
        except Exception as exc:  # noqa: BLE001 - report and go on to the next notebook
            seconds, verdict = time.perf_counter() - start, f"ERROR {type(exc).__name__}"
        failed |= verdict != "PASS"
        print(f"{str(path.relative_to(ROOT)):<62} {seconds:8.1f} {budget:7.0f}  {verdict}", flush=True)
    return int(failed)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
