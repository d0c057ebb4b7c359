"""`make lab` serves the course: lectures listed, nbgrader's JupyterLab extension loaded."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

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
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)


def _serve(target: str, cwd, port: int, token: str) -> subprocess.Popen:
    venv = Path(sys.executable).parent.parent  # this environment, never rebuilt from the copy
    args = f"--no-browser --port={port} --ServerApp.ip=127.0.0.1 --IdentityProvider.token={token}"
    return subprocess.Popen(["make", target, f"VENV={venv}", "-o", f"{venv}/.installed", f"LAB_ARGS={args}"],
                            cwd=cwd, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def _wait(proc, base: str, token: str, seconds: float = 90):
    deadline = time.monotonic() + seconds
    while True:
        try:
            if _get(f"{base}/api/status?token={token}")[0] == 200:
                return
        except OSError:
            pass
        assert proc.poll() is None, f"the server exited:\n{proc.stdout.read()[-3000:]}"
        assert time.monotonic() < deadline, f"JupyterLab did not answer within {seconds} s"
        time.sleep(0.5)


def _send(url: str, model: dict, method: str = "PUT"):
    request = urllib.request.Request(url, data=json.dumps(model).encode(), method=method,
                                     headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=30) as response:
        return json.loads(response.read())


@pytest.mark.slow
def test_make_lab_instructor_edits_a_source_as_a_notebook(tmp_path):
    """`make lab-instructor`: formgrader served, and a notebook source opened as a notebook through jupytext
    (what *Open With > Notebook* does) and saved back: unchanged, it is the same script to the byte; with a
    test cell's points changed (what the Create Assignment toolbar does), the script says so, in the short form the sources keep, and builds."""
    import nbsource  # tools/ (conftest puts it on the path)

    course = tmp_path / "course"
    course.mkdir()
    for name in ("Makefile", "nbgrader_config.py", "environment.txt", "pyproject.toml"):
        shutil.copy2(ROOT / name, course / name)
    for name in ("jupyter", "notebooks", "solutions", "tools"):
        shutil.copytree(ROOT / name, course / name)
    port, token = _free_port(), "il-course-test"
    proc = _serve("lab-instructor", course, port, token)
    base = f"http://127.0.0.1:{port}"
    try:
        _wait(proc, base, token)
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
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
