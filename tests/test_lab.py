"""`make lab` serves the course: lectures listed, nbgrader's JupyterLab extension loaded."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import time
import urllib.request

import pytest
from conftest import ROOT


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _get(url: str):
    with urllib.request.urlopen(url, timeout=5) as response:
        return response.status, response.read()


@pytest.mark.slow
def test_make_lab_serves_the_course():
    port, token = _free_port(), "il-course-test"
    args = f"--no-browser --port={port} --ServerApp.ip=127.0.0.1 --IdentityProvider.token={token}"
    proc = subprocess.Popen(["make", "lab", f"LAB_ARGS={args}"], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 90
        while True:
            try:
                status, _ = _get(f"{base}/api/status?token={token}")
                if status == 200:
                    break
            except OSError:
                pass
            assert proc.poll() is None, f"make lab exited:\n{proc.stdout.read()[-3000:]}"
            assert time.monotonic() < deadline, "JupyterLab did not answer within 90 s"
            time.sleep(0.5)
        status, _ = _get(f"{base}/lab?token={token}")
        assert status == 200
        _, body = _get(f"{base}/api/contents/lectures?token={token}")
        listed = {c["name"] for c in json.loads(body)["content"]}
        assert {p.name for p in (ROOT / "lectures").glob("*.ipynb")} <= listed
        _, body = _get(f"{base}/lab/api/extensions?token={token}")
        data = json.loads(body)
        extensions = data["data"] if isinstance(data, dict) else data
        nbgrader = [e for e in extensions if "nbgrader" in e["name"]]
        assert nbgrader, f"nbgrader's lab extension is missing: {[e['name'] for e in extensions]}"
        assert nbgrader[0]["enabled"] and nbgrader[0]["status"] == "ok", nbgrader[0]
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
