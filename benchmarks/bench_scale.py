"""Grading at class scale: the real `make grade` (sandboxed) on a synthetic class of one assignment,
a repeating mix of solutions, blanks and mutants (tests/classroom.py).

1. Throughput: the same class graded with JOBS=1 and JOBS=2; submissions per minute of wall time
   and the speed-up ratio (target >= 1.7x on 2 cores). The two gradebooks must be identical.
   Then each `make grade` again, with everyone graded (nothing to do but start, skip and export):
   its CPU time is the run's fixed cost F, and (CPU - F) / submissions the CPU per submission c.
   On a loaded machine the wall-time ratio says little, so the ratio expected on two idle cores is
   printed too, from CPU times only: (F1 + n c1) / (F2 + n c2 / 2), where the fixed part F2 of the
   parallel run counts as serial (its two workers start at once, so this errs low).
2. Class size: ``--class-size`` (default 200) submissions graded with ``--jobs`` (default 2)
   workers: wall and CPU time, and the peak memory of everything `make grade` runs.

CPU time counts every process (bench_grading.CpuMeter). Memory is sampled every 0.5 s over the
process tree of `make grade` (workers, nbgrader, kernels, sandboxes): the peak of the summed PSS
(shared pages split between the processes that share them, so they are not counted twice) and of
the summed RSS (an upper bound). Wall times on a shared machine are inflated by other load: the
load average is printed before and after each run.

    .venv/bin/python benchmarks/bench_scale.py [--assignment 01_...] [--throughput-size 16]
                                               [--class-size 200] [--jobs 2]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import psutil  # noqa: E402
from bench_grading import CpuMeter  # noqa: E402
from classroom import VENV, gradebook_rows, kinds, make_course, submissions, submit  # noqa: E402
from conftest import ASSIGNMENTS, load_mutants  # noqa: E402


class TreeMemory:
    """Peak summed PSS and RSS (bytes) of a process and its descendants, sampled in a thread."""

    def __init__(self, pid: int, every: float = 0.5):
        self.pid, self.every = pid, every
        self.peak_pss = self.peak_rss = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                root = psutil.Process(self.pid)
                procs = [root, *root.children(recursive=True)]
            except psutil.NoSuchProcess:
                return
            pss = rss = 0
            for p in procs:
                try:
                    info = p.memory_full_info()
                except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
                    continue
                pss += getattr(info, "pss", info.rss)
                rss += info.rss
            self.peak_pss, self.peak_rss = max(self.peak_pss, pss), max(self.peak_rss, rss)
            self._stop.wait(self.every)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def grade(folder: Path, jobs: int, meter: CpuMeter, log_dir: Path | None = None) -> dict:
    """`make grade JOBS=jobs` in ``folder`` (its output to ``log_dir/<folder>.log`` if given):
    wall s, CPU s, peak memory, load average before and after."""
    load = os.getloadavg()[0]
    log_path = (log_dir or folder) / f"{folder.name}.log"
    before = meter.seconds()
    t0 = time.perf_counter()
    with open(log_path, "w") as log:
        proc = subprocess.Popen(["make", "grade", f"JOBS={jobs}", f"VENV={VENV}", "-o", f"{VENV}/.installed"],
                                cwd=folder, stdout=log, stderr=subprocess.STDOUT, text=True)
        memory = TreeMemory(proc.pid)
        proc.wait()
        memory.stop()
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"make grade JOBS={jobs} failed ({proc.returncode}):\n{log_path.read_text()[-4000:]}")
    return {"wall": wall, "cpu": meter.seconds() - before, "pss": memory.peak_pss, "rss": memory.peak_rss,
            "load": (load, os.getloadavg()[0])}


def make_class(folder: Path, assignment: str, n: int):
    course = make_course(folder, assignment)
    n_mutants = len(load_mutants(assignment))
    submit(course.root, assignment, submissions(course, assignment, kinds(n, n_mutants)))
    return course


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--assignment", default=ASSIGNMENTS[0])
    parser.add_argument("--throughput-size", type=int, default=16, help="submissions of the JOBS=1 / JOBS=2 runs")
    parser.add_argument("--class-size", type=int, default=200, help="submissions of the class-size run (0: skip)")
    parser.add_argument("--jobs", type=int, default=2, help="workers of the class-size run")
    parser.add_argument("--log-dir", type=Path, help="keep each `make grade` output here (default: thrown away)")
    args = parser.parse_args(argv)
    meter = CpuMeter()
    print(f"assignment {args.assignment}; {os.cpu_count()} CPUs; CPU time from {meter.how}")
    with tempfile.TemporaryDirectory(prefix="il_course_bench_scale_") as tmp:
        template = make_class(Path(tmp) / "template", args.assignment, args.throughput_size)
        runs, rows = {}, {}
        for jobs in (1, 2):
            folder = Path(tmp) / f"jobs{jobs}"
            subprocess.run(["cp", "-a", str(template.root), str(folder)], check=True)
            runs[jobs] = grade(folder, jobs, meter, args.log_dir)
            rows[jobs] = gradebook_rows(f"sqlite:///{folder / 'gradebook.db'}")
            r = runs[jobs]
            print(f"JOBS={jobs}: {args.throughput_size} submissions in {r['wall']:.1f} s wall, {r['cpu']:.1f} s CPU: "
                  f"{60 * args.throughput_size / r['wall']:.1f} submissions/min "
                  f"(load average {r['load'][0]:.1f} -> {r['load'][1]:.1f})", flush=True)
        fixed = {jobs: grade(Path(tmp) / f"jobs{jobs}", jobs, meter, args.log_dir) for jobs in (1, 2)}
        n = args.throughput_size
        per = {jobs: (runs[jobs]["cpu"] - fixed[jobs]["cpu"]) / n for jobs in (1, 2)}
        for jobs in (1, 2):
            print(f"JOBS={jobs}: fixed cost (nothing left to grade) {fixed[jobs]['cpu']:.1f} s CPU, "
                  f"{fixed[jobs]['wall']:.1f} s wall; {per[jobs]:.2f} s CPU per submission")
        bound = (fixed[1]["cpu"] + n * per[1]) / (fixed[2]["cpu"] + n * per[2] / 2)
        if rows[1] != rows[2]:
            print("error: JOBS=2 gave another gradebook than JOBS=1")
            return 1
        print(f"gradebooks identical ({len(rows[1])} graded cells)")
        print(f"speed-up JOBS=2 / JOBS=1: {runs[1]['wall'] / runs[2]['wall']:.2f}x wall (target >= 1.7x); "
              f"CPU per submission, fixed costs included, {runs[1]['cpu'] / n:.2f} s vs {runs[2]['cpu'] / n:.2f} s")
        print(f"speed-up expected on 2 idle cores, from the CPU times: {bound:.2f}x "
              f"(load average now {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)")
        if args.class_size > 0:
            big = make_class(Path(tmp) / "class", args.assignment, args.class_size)
            r = grade(big.root, args.jobs, meter, args.log_dir)
            scores = gradebook_rows(f"sqlite:///{big.root / 'gradebook.db'}")
            graded = len({(row[0], row[1]) for row in scores if row[0] != "student"})  # not the students list
            print(f"{args.class_size} submissions, JOBS={args.jobs}: {r['wall']:.1f} s wall "
                  f"({r['wall'] / 60:.1f} min, {60 * args.class_size / r['wall']:.1f}/min), {r['cpu']:.1f} s CPU "
                  f"({r['cpu'] / args.class_size:.2f} s per submission); peak memory {r['pss'] / 2**20:.0f} MiB PSS "
                  f"({r['rss'] / 2**20:.0f} MiB summed RSS); {graded} graded "
                  f"(load average {r['load'][0]:.1f} -> {r['load'][1]:.1f})")
            if graded != args.class_size:
                print(f"error: {graded} of {args.class_size} submissions are in the gradebook")
                return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
