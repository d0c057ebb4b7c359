"""A JupyterLab server for the tests (`make lab` or `make lab-instructor`, headless, on a free port), stopped
whatever ends the test run: the test's own teardown, an exception, a SIGTERM or SIGHUP of pytest (a CI
timeout, Ctrl-C's cousin), interpreter exit, or even a SIGKILL of pytest.

- The server runs in a process group of its own, and stopping it signals the whole group (make and
  jupyter-lab; jupyter-lab shuts its kernels down on SIGTERM), with SIGKILL after a grace period.
- ``stop`` is idempotent and is called by the test's teardown, by ``atexit``, by a finaliser, and by a
  SIGTERM/SIGHUP handler (installed only while a server runs, then the signal takes its course as before).
- A watchdog process, its stdin a pipe from this process, stops the group when that pipe closes without
  the word "done": that is, when this process is gone without stopping the server, which no handler
  survives (SIGKILL, a crash).

tests/test_lab.py checks this from outside: it runs a server through this module in a child process,
SIGTERMs (or SIGKILLs) the child, and asserts that the server's port is closed and its group gone.
"""

from __future__ import annotations

import atexit
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
import weakref
from pathlib import Path

GRACE_S = 30
WATCHDOG = f"""
import os, signal, sys, time
pgid = int(sys.argv[1])
if sys.stdin.buffer.read() == b"done":  # EOF: the test process is gone (or says the server is stopped)
    sys.exit(0)
for sig, wait in ((signal.SIGTERM, {GRACE_S}), (signal.SIGKILL, 10)):
    try:
        os.killpg(pgid, sig)
    except ProcessLookupError:
        sys.exit(0)
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        time.sleep(0.2)
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            sys.exit(0)
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def port_open(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(1)
        return s.connect_ex(("127.0.0.1", port)) == 0


def group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _stop_group(proc: subprocess.Popen, watchdog: subprocess.Popen | None):
    if proc.poll() is None or group_alive(proc.pid):
        for sig, wait in ((signal.SIGTERM, GRACE_S), (signal.SIGKILL, 10)):
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                proc.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                continue
            deadline = time.monotonic() + wait  # make has gone; jupyter-lab may still be shutting down
            while group_alive(proc.pid) and time.monotonic() < deadline:
                time.sleep(0.2)
            if not group_alive(proc.pid):
                break
    proc.poll()
    if watchdog is not None and watchdog.poll() is None:
        try:
            watchdog.stdin.write(b"done")
            watchdog.stdin.close()
        except OSError:
            pass
        watchdog.wait(timeout=10)


class LabServer:
    """``make <target>`` in ``cwd`` with this environment's venv (never rebuilt from a copy), headless."""

    def __init__(self, target: str, cwd: Path, token: str, log: Path, port: int | None = None, args: str = ""):
        self.target, self.cwd, self.token, self.log = target, Path(cwd), token, Path(log)
        self.port = port or free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.args = f"--no-browser --port={self.port} --ServerApp.ip=127.0.0.1 --IdentityProvider.token={token} {args}"
        self.proc: subprocess.Popen | None = None
        self._previous: dict[int, object] = {}

    def start(self) -> LabServer:
        venv = Path(sys.executable).parent.parent
        with open(self.log, "w") as log:
            self.proc = subprocess.Popen(["make", self.target, f"VENV={venv}", "-o", f"{venv}/.installed",
                                          f"LAB_ARGS={self.args}"], cwd=self.cwd, start_new_session=True,
                                         stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
        self.pgid = self.proc.pid
        self.watchdog = subprocess.Popen([sys.executable, "-c", WATCHDOG, str(self.pgid)], stdin=subprocess.PIPE,
                                         start_new_session=True)
        self._finalizer = weakref.finalize(self, _stop_group, self.proc, self.watchdog)
        atexit.register(self.stop)
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGHUP):
                self._previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def _on_signal(self, signum, frame):
        self.stop()
        previous = self._previous.get(signum, signal.SIG_DFL)
        if callable(previous):
            previous(signum, frame)
        else:
            signal.signal(signum, signal.SIG_DFL if previous is None else previous)
            os.kill(os.getpid(), signum)

    def wait_ready(self, seconds: float = 120):
        deadline = time.monotonic() + seconds
        while True:
            try:
                with urllib.request.urlopen(f"{self.base}/api/status?token={self.token}", timeout=5) as r:
                    if r.status == 200:
                        return self
            except OSError:
                pass
            if self.proc.poll() is not None:
                raise RuntimeError(f"make {self.target} exited:\n{self.log.read_text()[-3000:]}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"JupyterLab did not answer within {seconds} s:\n{self.log.read_text()[-3000:]}")
            time.sleep(0.5)

    def stop(self):
        if self.proc is None:
            return
        self._finalizer()  # stops the group once; later calls do nothing
        for sig, previous in self._previous.items():
            if signal.getsignal(sig) == self._on_signal and threading.current_thread() is threading.main_thread():
                signal.signal(sig, previous)
        self._previous.clear()
        atexit.unregister(self.stop)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


if __name__ == "__main__":  # tests/test_lab.py: a server in a child process, SIGTERM'd or SIGKILL'd there
    target, cwd, token, log = sys.argv[1:5]
    server = LabServer(target, Path(cwd), token, Path(log)).start().wait_ready()
    print(f"{server.pgid} {server.port}", flush=True)
    time.sleep(600)
