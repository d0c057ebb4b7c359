"""`make lab` serves the course: lectures listed, nbgrader's JupyterLab extension loaded; `make lab-instructor`
edits sources as notebooks; and a test's server never outlives the test run (tests/lab_server.py)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import lab_server
import pytest
from conftest import ROOT


def _get(url: str):
    with urllib.request.urlopen(url, timeout=5) as response:
        return response.status, response.read()


def _serve_in_child(target: str, cwd: Path, token: str, log: Path):
    """``make <target>`` started through tests/lab_server.py in a child process (as a test's fixture starts
    it); (the child, the server's process group, its port) once it answers."""
    child = subprocess.Popen([sys.executable, str(Path(__file__).with_name("lab_server.py")), target, str(cwd),
                              token, str(log)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = child.stdout.readline()  # the child gives up after lab_server's own time limit
    if not line:
        child.wait(timeout=60)
        pytest.fail(f"make {target} did not start:\n{child.stderr.read()[-3000:]}")
    pgid, port = map(int, line.split())
    return child, pgid, port


def _end_child(child: subprocess.Popen, sig: int, pgid: int, port: int):
    """Signal the child as a CI runner or a user would stop pytest; the server must not outlive it."""
    if child.poll() is None:
        os.kill(child.pid, sig)
    child.wait(timeout=90)
    deadline = time.monotonic() + 60
    while (lab_server.port_open(port) or lab_server.group_alive(pgid)) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert not lab_server.port_open(port), f"after {signal.Signals(sig).name} the server still answers on {port}"
    assert not lab_server.group_alive(pgid), f"after {signal.Signals(sig).name} the server's processes live on"


@pytest.mark.slow
def test_make_lab_serves_the_course(tmp_path):
    """The student's `make lab` (in the checkout); and a server started the way the tests start theirs
    (tests/lab_server.py) is gone, port closed, when the process that started it is SIGTERM'd."""
    token = "il-course-test"
    child, pgid, port = _serve_in_child("lab", ROOT, token, tmp_path / "lab.log")
    base = f"http://127.0.0.1:{port}"
    try:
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
        # the student's JupyterLab: released notebooks read-only, no formgrader or exchange handlers
        _, body = _get(f"{base}/api/contents/lectures?token={token}")
        assert not any(c["writable"] for c in json.loads(body)["content"])
        for handler in ("formgrader", "formgraders", "assignments", "courses"):
            try:
                status, _ = _get(f"{base}/{handler}?token={token}")
            except urllib.error.HTTPError as exc:
                status = exc.code
            assert status == 404, f"/{handler} answers {status} in the student's JupyterLab"
        assert (ROOT / "work").is_dir()  # make lab made the copies of the exercises
    finally:
        _end_child(child, signal.SIGTERM, pgid, port)


def _send(url: str, model: dict, method: str = "PUT"):
    request = urllib.request.Request(url, data=json.dumps(model).encode(), method=method,
                                     headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=30) as response:
        return json.loads(response.read())


@pytest.mark.slow
def test_make_lab_instructor_edits_a_source_as_a_notebook(tmp_path):
    """`make lab-instructor`: formgrader served, and a notebook source opened as a notebook through jupytext
    (what *Open With > Notebook* does) and saved back: unchanged, it is the same script to the byte; with a
    test cell's points changed (what the Create Assignment toolbar does), the script says so, in the short form the
    sources keep, and builds. The server is gone, port closed, when the process that started it is SIGKILL'd."""
    import nbsource  # tools/ (conftest puts it on the path)

    course = tmp_path / "course"
    course.mkdir()
    for name in ("Makefile", "nbgrader_config.py", "environment.txt", "pyproject.toml"):
        shutil.copy2(ROOT / name, course / name)
    for name in ("jupyter", "notebooks", "solutions", "tools"):
        shutil.copytree(ROOT / name, course / name)
    token = "il-course-test"
    child, pgid, port = _serve_in_child("lab-instructor", course, token, tmp_path / "lab.log")
    base = f"http://127.0.0.1:{port}"
    try:
        # (/formgrader redirects here, dropping the token from the URL)
        status, page = _get(f"{base}/formgrader/manage_assignments?token={token}")
        assert status == 200 and b"Manage Assignments" in page, page[:2000]
        src = sorted((course / "notebooks" / "solutions").glob("*.py"))[0]
        rel = src.relative_to(course).as_posix()
        url = f"{base}/api/contents/{rel}?token={token}"
        model = json.loads(_get(f"{url}&type=notebook&content=1")[1])
        assert model["type"] == "notebook"
        cells = model["content"]["cells"]
        tests = [c for c in cells if c["metadata"].get("nbgrader", {}).get("grade")]
        assert tests, "the source's nbgrader metadata did not reach the notebook"
        before = src.read_bytes()
        _send(url, {"type": "notebook", "format": "json", "content": model["content"]})
        assert src.read_bytes() == before, "saving the source unchanged from JupyterLab changed the script"
        meta = tests[0]["metadata"]["nbgrader"]
        meta["points"] = meta["points"] + 1
        tests[0]["metadata"]["nbgrader"] = {**meta, "task": False}  # as the toolbar writes it
        _send(url, {"type": "notebook", "format": "json", "content": model["content"]})
        text = src.read_text()  # in the short form (jupyter/instructor's hook), the toolbar's full form gone
        assert f'nbgrader={{"grade": true, "grade_id": "{meta["grade_id"]}", "points": {meta["points"]}}}' in text
        assert "schema_version" not in text and '"task"' not in text
        assert text == nbsource.canonical(text), "saved from JupyterLab, the script differs from `make notebooks`'"
        built = nbsource.parse(text, rel)
        (edited,) = [c for c in built.cells if c.metadata.get("nbgrader", {}).get("grade_id") == meta["grade_id"]]
        assert edited.metadata["nbgrader"]["points"] == meta["points"]
    finally:  # no handler survives SIGKILL: lab_server's watchdog stops the server then
        _end_child(child, signal.SIGKILL, pgid, port)
