"""The course in a real browser, as a student uses it: `make lab` served headless on a free port and driven
through Debian's Chromium by playwright's Python package (no browser download).

- The student's JupyterLab shows no error and no instructor tool.
- Every lecture: Run All, wait for the kernel; no error or warning in any output, and as many figures on
  the page as the lecture makes. The same lecture runs once more through nbclient at the same time, and
  the two runs give the same outputs: the determinism check of tests/test_notebooks.py, which leaves
  lectures to this file where a browser runs (each lecture still executes twice in the suite, not three
  times). Saving a lecture is refused: the file on disk is unchanged. The nbclient run also checks every
  figure as it is drawn (il_course.plotting.palette): x and y labels, colours of the course's palette.
- An exercise, Validate: failures for the untouched copy in work/, success for the solution.
- The course home page (tools/course_page.py), built from the lectures as they ran in the browser:
  every link on it is followed.

Screenshots go to _build/browser/ (built, never committed). The server runs in a copy of the course and
is stopped, its kernels with it, even when a test fails. Where there is no Chromium or no playwright the
tests skip, saying why; with IL_COURSE_REQUIRE_BROWSER=1 (CI, .ci/run) they fail instead.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import resource
import shutil
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import nbformat
import pytest
from conftest import ASSIGNMENTS, CHROMIUM, LECTURES, ROOT, browser_missing, outputs_of, read_nb
from lab_server import LabServer

from il_course.grading import fill_answers

# one worker runs the whole module (one server; the home page is built from the lectures run before it)
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("browser")]

SHOTS = ROOT / "_build" / "browser"
# Chromium on a closed network: no background connections (each would be refused, many at a time)
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"]
TOKEN = "il-course-browser-test"
SERVER_START_S, RUN_ALL_S, VALIDATE_S = 120, 300, 240
COPY = ["Makefile", "nbgrader_config.py", "environment.txt", "pyproject.toml", "jupyter", "lectures", "exercises"]


def _skip_or_fail(why: str):
    if os.environ.get("IL_COURSE_REQUIRE_BROWSER") == "1":
        pytest.fail(f"IL_COURSE_REQUIRE_BROWSER=1 but the browser tests cannot run: {why}")
    pytest.skip(why)


def _get(url: str, timeout: float = 5):
    with urllib.request.urlopen(url, timeout=timeout) as response:
        return response.status, response.read()


@pytest.fixture(scope="module")
def course(tmp_path_factory):
    """A copy of the course (the browser's saves, work/ and the server's files stay out of the checkout),
    with a solved copy of the first exercise next to the student's untouched one."""
    why = browser_missing()
    if why:
        _skip_or_fail(why)
    root = tmp_path_factory.mktemp("browser") / "course"
    root.mkdir()
    for name in COPY:
        (shutil.copytree if (ROOT / name).is_dir() else shutil.copy2)(ROOT / name, root / name)
    assignment = ASSIGNMENTS[0]
    (release,) = (ROOT / "exercises" / assignment).glob("*.ipynb")
    solved = root / "work" / "solved" / release.name
    solved.parent.mkdir(parents=True)
    nbformat.write(fill_answers(read_nb(release), read_nb(ROOT / "solutions" / assignment / release.name)), solved)
    SHOTS.mkdir(parents=True, exist_ok=True)
    return root


@pytest.fixture(scope="module")
def lab(course):
    """`make lab` on a free port, headless; its URL. Stopped (with its kernels) whatever happens, a SIGTERM'd
    or killed pytest included (tests/lab_server.py)."""
    state = course.parent / "jupyter-state"  # workspaces and settings of this run only
    args = (f"--LabApp.expose_app_in_browser=True --LabApp.workspaces_dir={state}/workspaces "
            f"--LabApp.user_settings_dir={state}/settings")
    with LabServer("lab", course, TOKEN, course.parent / "lab.log", args=args) as server:
        server.wait_ready(SERVER_START_S)
        yield server.base


@pytest.fixture(scope="module")
def browser():
    why = browser_missing()  # (the first fixture a test sets up)
    if why:
        _skip_or_fail(why)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=str(CHROMIUM), args=FLAGS, timeout=60_000)
        try:
            yield chromium
        finally:
            chromium.close()


def _new_page(browser):
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    page = context.new_page()
    page.set_default_timeout(60_000)
    errors = page.console_errors = []  # what the page's console shows, and each resource it could not load
    page.on("console", lambda m: m.type == "error" and errors.append(f"{m.text} ({m.location.get('url')})"))
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: r.failure != "net::ERR_ABORTED" and errors.append(f"{r.url}: {r.failure}"))
    page.on("response", lambda r: r.status >= 400 and errors.append(f"{r.url}: HTTP {r.status}"))
    return context, page


@pytest.fixture
def page(browser, lab):
    context, page = _new_page(browser)
    try:
        yield page
    finally:
        context.close()
        _shut_down_kernels(lab)


@pytest.fixture(scope="module")
def lecture_app(browser, lab):
    """One JupyterLab page for all the lectures, as a student keeps one open: loading JupyterLab costs Chromium
    about 6 s of CPU, as much as running a short lecture."""
    context, page = _new_page(browser)
    try:
        _open(page, lab)
        page.evaluate("async () => { await window.jupyterapp.restored; }")  # its plugins loaded, commands too
        page.wait_for_function("() => window.jupyterapp.commands.hasCommand('docmanager:open')", timeout=60_000)
        yield page
    finally:
        context.close()


@pytest.fixture
def lecture_page(lecture_app, lab):
    """The JupyterLab page with nothing open; afterwards the lecture is closed (disposed: it is read-only and
    changed, so closing it would ask about saving) and its kernel shut down."""
    lecture_app.console_errors.clear()
    try:
        yield lecture_app
    finally:
        lecture_app.evaluate("() => { for (const w of Array.from(window.jupyterapp.shell.widgets('main'))) w.dispose(); }")
        _shut_down_kernels(lab)


def _proc_cpu(pid: int) -> float:
    """CPU seconds (user + system) a live process has used so far; 0 once it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _descendants(pid: int) -> list[int]:
    children = {}
    for entry in os.scandir("/proc"):
        if entry.name.isdigit():
            try:
                with open(f"/proc/{entry.name}/stat") as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        kids = children.get(todo.pop(), [])
        out += kids
        todo += kids
    return out


def _cpu_of(pids) -> float:
    return sum(_proc_cpu(pid) for pid in pids)


def _kernel_pids(base: str) -> list[int]:
    """The processes of the server's running kernels (found by their connection file, kernel-<id>.json)."""
    _, body = _get(f"{base}/api/kernels?token={TOKEN}")
    ids = [k["id"] for k in json.loads(body)]
    pids = []
    for entry in os.scandir("/proc"):
        if entry.name.isdigit():
            try:
                with open(f"/proc/{entry.name}/cmdline", "rb") as f:
                    cmdline = f.read().decode(errors="replace")
            except OSError:
                continue
            if any(f"kernel-{i}.json" in cmdline for i in ids):
                pids.append(int(entry.name))
    return pids


def _server_pids() -> list[int]:
    """This test process's JupyterLab server (make lab started it), kernels not included."""
    pids = []
    for pid in _descendants(os.getpid()):
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                if b"jupyter-lab" in f.read():
                    pids.append(pid)
        except OSError:
            continue
    return pids


def _chromium_pids() -> list[int]:
    """This test process's Chromium (playwright's driver launched it): its browser, renderer and GPU processes."""
    pids = []
    for pid in _descendants(os.getpid()):
        try:
            if os.path.basename(os.path.realpath(f"/proc/{pid}/exe")).startswith("chrom"):
                pids.append(pid)
        except OSError:
            continue
    return pids


def _shut_down_kernels(base: str):
    _, body = _get(f"{base}/api/kernels?token={TOKEN}")
    for kernel in json.loads(body):
        request = urllib.request.Request(f"{base}/api/kernels/{kernel['id']}?token={TOKEN}", method="DELETE")
        urllib.request.urlopen(request, timeout=30).close()


def _open(page, base: str, path: str = ""):
    """JupyterLab in a workspace of its own (nothing restored from another test), ``path`` open."""
    workspace = f"t{time.monotonic_ns()}"
    tree = f"/tree/{path}" if path else ""
    page.goto(f"{base}/lab/workspaces/{workspace}{tree}?token={TOKEN}")
    page.wait_for_function("() => window.jupyterapp && window.jupyterapp.started !== undefined", timeout=60_000)
    if path:
        page.wait_for_function(
            """path => { const w = window.jupyterapp.shell.currentWidget;
                return w && w.context && w.context.path === path && w.context.isReady
                  && w.sessionContext.session?.kernel?.status === 'idle'; }""", arg=path, timeout=120_000)


def _open_in_app(page, path: str):
    """``path`` opened in the JupyterLab already on ``page`` (as a double click in the file browser does)."""
    page.evaluate("path => window.jupyterapp.commands.execute('docmanager:open', {path})", path)
    page.wait_for_function(
        """path => { const w = window.jupyterapp.shell.currentWidget;
            return w && w.context && w.context.path === path && w.context.isReady
              && w.sessionContext.session?.kernel?.status === 'idle'; }""", arg=path, timeout=120_000)


def test_the_student_sees_no_errors_and_no_instructor_tools(page, lab):
    _open(page, lab)
    page.wait_for_selector(".jp-DirListing-item", timeout=60_000)
    time.sleep(3)  # what a plugin reports after start-up (the exchange lists did, at once)
    page.screenshot(path=str(SHOTS / "student_lab.png"))
    text = page.inner_text("body")
    for shown in ("Error fetching courses", "exchange directory", "Formgrader", "Create Assignment"):
        assert shown not in text, f"the student's JupyterLab shows {shown!r}"
    menus = page.locator(".lm-MenuBar-item").all_inner_texts()
    assert "Nbgrader" not in menus, menus
    commands = page.evaluate("""() => ['nbgrader:open-formgrader', 'nbgrader:open-create-assignment',
        'nbgrader:open-assignment-list', 'nbgrader:open-course-list']
        .filter(c => window.jupyterapp.commands.hasCommand(c))""")
    assert not commands, f"instructor or exchange commands loaded for the student: {commands}"
    assert not page.locator(".jp-Dialog").count(), page.inner_text(".jp-Dialog")
    assert not page.console_errors, page.console_errors
    listed = {name.strip() for name in page.locator(".jp-DirListing-itemName").all_inner_texts()}
    assert {"lectures", "exercises", "work"} <= listed, listed


NBCLIENT_RUN = """
import json, sys, nbformat
from jupyter_client.manager import AsyncKernelManager
from nbclient import NotebookClient
nb = nbformat.read(sys.argv[1], 4)
# every figure checked as it is drawn (il_course.plotting.palette): axis labels, the course's colours
nb.cells.insert(0, nbformat.v4.new_code_cell("from il_course.plotting.palette import audit_figures; audit_figures();"))
nb.cells.append(nbformat.v4.new_code_cell("import json; from il_course.plotting.palette import AUDIT; print(json.dumps(AUDIT))"))
# the kernel's transport encrypted, as make lab has it (jupyter/common): a run that warns is a failure
km = AsyncKernelManager(kernel_name="python3", transport_encryption="auto")
NotebookClient(nb, km=km, timeout=300, resources={"metadata": {"path": sys.argv[3]}}).execute(cleanup_kc=True)
audit = nb.cells.pop().outputs
nb.cells.pop(0)
nbformat.write(nb, sys.argv[2])
with open(sys.argv[2] + ".figures.json", "w") as f:
    f.write(audit[0]["text"])
"""


def _run_with_nbclient(path: Path, out: Path) -> subprocess.Popen:
    """The lecture executed through nbclient in another process, at the same time as in the browser; the
    problems of its figures (il_course.plotting.palette.figure_problems) in ``out`` + ".figures.json"."""
    return subprocess.Popen([sys.executable, "-c", NBCLIENT_RUN, str(path), str(out), str(path.parent)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _lab_notebook(model: dict) -> nbformat.NotebookNode:
    """The notebook of JupyterLab's model (``toJSON()``), valid: the model gives a cell without attachments
    ``"attachments": null``, which nbformat rejects (JupyterLab leaves it out when it saves)."""
    for cell in model["cells"]:
        if cell.get("attachments", {}) is None:
            del cell["attachments"]
    nb = nbformat.from_dict(model)
    nbformat.validate(nb)
    return nb


# lectures whose figures do not pass il_course.plotting.palette's check yet (their units' owners fix them):
# 06, a bar chart of goals reached without an x label; 07, three bar charts (success, collisions, mode
# switches) without y labels. The test fails once they pass: then take them off this list.
FIGURES_OWED: set[str] = set()
EXECUTED: dict[str, nbformat.NotebookNode] = {}  # lectures as they ran in the browser (for the home page)


@pytest.mark.parametrize("path", LECTURES, ids=lambda p: p.name)
def test_lecture_runs_in_jupyterlab(lecture_page, lab, course, path, tmp_path):
    page = lecture_page
    rel = f"lectures/{path.name}"
    before = (course / rel).read_bytes()
    chromium_before = {pid: _proc_cpu(pid) for pid in _chromium_pids()}
    server_before = _cpu_of(_server_pids())
    children_before = resource.getrusage(resource.RUSAGE_CHILDREN)
    nbclient_run = _run_with_nbclient(course / rel, tmp_path / path.name)
    try:
        _open_in_app(page, rel)
        page.get_by_role("menuitem", name="Run", exact=True).click()
        page.get_by_role("menuitem", name="Run All Cells", exact=True).click()
        start = time.monotonic()
        page.wait_for_function(
            """() => { const w = window.jupyterapp.shell.currentWidget, cells = w.content.model.cells;
                if (w.sessionContext.session?.kernel?.status !== 'idle') return false;
                let pending = 0, failed = false;
                for (let i = 0; i < cells.length; i++) {
                  const c = cells.get(i);
                  if (c.type !== 'code') continue;
                  if (c.executionCount === null) pending++;
                  for (let j = 0; j < c.outputs.length; j++) failed ||= c.outputs.get(j).type === 'error';
                }
                return pending === 0 || failed; }""", timeout=RUN_ALL_S * 1000, polling=1000)
        seconds = time.monotonic() - start
        kernel_cpu = _cpu_of(_kernel_pids(lab))  # before the kernel is shut down (its CPU time goes with it)
        chromium_cpu = sum(_proc_cpu(pid) - chromium_before.get(pid, 0.0) for pid in _chromium_pids())
        server_cpu = _cpu_of(_server_pids()) - server_before
        browser_nb = _lab_notebook(page.evaluate("window.jupyterapp.shell.currentWidget.content.model.toJSON()"))
        images = page.locator(".jp-RenderedImage img")
        if images.count():
            images.first.scroll_into_view_if_needed()
        page.screenshot(path=str(SHOTS / f"{path.stem}.png"))
        problems = [f"cell {i}: {o.get('ename', o.get('name'))}: {o.get('evalue', o.get('text', ''))[:300]}"
                    for i, c in enumerate(browser_nb.cells) for o in c.get("outputs", [])
                    if o.output_type == "error" or o.get("name") == "stderr"]
        assert not problems, f"{rel} in JupyterLab: error or warning output\n" + "\n".join(problems)
        refused = page.locator(".Toastify__toast:has-text('read-only')")
        page.evaluate("() => window.jupyterapp.commands.execute('apputils:dismiss-notification')")  # the last one's
        page.wait_for_function("() => !document.querySelector('.Toastify__toast')", timeout=30_000)
        page.keyboard.press("Control+s")  # a student's habit: refused, the released file stays as it was
        refused.first.wait_for(timeout=30_000)
        time.sleep(1)
        assert (course / rel).read_bytes() == before, f"{rel} was rewritten on disk"
        _, err = nbclient_run.communicate(timeout=RUN_ALL_S)
        assert nbclient_run.returncode == 0, f"{rel} through nbclient:\n{err[-3000:]}"
        assert not err.strip(), f"{rel} through nbclient wrote to stderr (a warning?):\n{err[-3000:]}"
        children = resource.getrusage(resource.RUSAGE_CHILDREN)  # the nbclient process and its kernel
        nbclient_cpu = (children.ru_utime + children.ru_stime) - (children_before.ru_utime + children_before.ru_stime)
    finally:
        if nbclient_run.poll() is None:
            nbclient_run.kill()
            nbclient_run.wait()
    reference = read_nb(tmp_path / path.name)
    figure_problems = json.loads((tmp_path / f"{path.name}.figures.json").read_text())
    if path.name in FIGURES_OWED:  # fixed? then take it off the list
        assert figure_problems, f"{rel}: its figures pass the check now: remove it from FIGURES_OWED"
    else:
        assert not figure_problems, f"{rel}: figures without axis labels or in other colours\n" + "\n".join(
            figure_problems)
    figures = sum("image/png" in o.get("data", {}) for c in reference.cells for o in c.get("outputs", []))
    assert figures > 0, f"{rel} makes no figure"
    assert images.count() == figures, f"{rel}: {images.count()} figures on the page, the lecture makes {figures}"
    a, b = outputs_of(browser_nb), outputs_of(reference)
    assert len(a) == len(b), f"{rel}: {len(a)} outputs in JupyterLab, {len(b)} through nbclient"
    for i, (x, y) in enumerate(zip(a, b)):
        assert x == y, f"{rel}: output {i} differs between JupyterLab and nbclient (seed everything)"
    EXECUTED[path.name] = browser_nb
    times = {"run_all_wall_s": round(seconds, 1), "kernel_cpu_s": round(kernel_cpu, 1),
             "chromium_cpu_s": round(chromium_cpu, 1), "server_cpu_s": round(server_cpu, 1),
             "nbclient_cpu_s": round(nbclient_cpu, 1)}
    (SHOTS / f"{path.stem}.times.json").write_text(json.dumps(times) + "\n")
    print(f"{rel}: Run All in JupyterLab {seconds:.0f} s wall, its kernel {kernel_cpu:.1f} s CPU, Chromium "
          f"{chromium_cpu:.1f} s, the server {server_cpu:.1f} s; the nbclient run {nbclient_cpu:.1f} s CPU; "
          f"{figures} figures")


def _validate(page, lab, path: str) -> str:
    _open(page, lab, path)
    page.locator(".jp-Toolbar-item").get_by_text("Validate", exact=True).click()
    dialog = page.locator(".jp-Dialog")
    dialog.wait_for(timeout=VALIDATE_S * 1000)
    page.get_by_text("Validation Results").wait_for()
    text = dialog.inner_text()
    page.screenshot(path=str(SHOTS / f"validate_{path.replace('/', '_').removesuffix('.ipynb')}.png"))
    page.locator(".jp-Dialog-button.jp-mod-accept").click()
    return text


def test_validate_reports_failures_for_the_untouched_exercise_and_success_for_the_solution(page, lab, course):
    name = next((ROOT / "exercises" / ASSIGNMENTS[0]).glob("*.ipynb")).name
    untouched = _validate(page, lab, f"work/{name}")
    assert "failed" in untouched and "NotImplementedError" in untouched, untouched[:2000]
    assert "Success" not in untouched
    solved = _validate(page, lab, f"work/solved/{name}")
    assert "Success! Your notebook passes all the tests." in solved, solved[:2000]
    released = Path("exercises") / ASSIGNMENTS[0] / name
    assert (course / released).read_bytes() == (ROOT / released).read_bytes(), f"Validate rewrote {released}"


@pytest.fixture
def site(tmp_path):
    """The course page (tools/course_page.py) built from the lectures as they ran in the browser above, served
    over HTTP on a free port."""
    import course_page

    if set(EXECUTED) != {p.name for p in LECTURES}:
        pytest.skip("the home page is built from the lectures run in the browser above: run the whole module")
    course_page.build(tmp_path / "html", LECTURES, EXECUTED)
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                             functools.partial(Quiet, directory=str(tmp_path / "html")))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


def test_the_home_page_lists_every_unit_and_every_link_works(page, site):
    response = page.goto(f"{site}/index.html")
    assert response.status == 200
    page.screenshot(path=str(SHOTS / "home_page.png"), full_page=True)
    units = page.locator("section.unit h2").all_inner_texts()
    numbers = [title.split(" ")[0] for title in units]
    assert numbers == sorted(numbers) and len(units) == len(LECTURES), units
    for section in page.locator("section.unit").all():
        assert section.locator("ol li").count() >= 3, section.inner_text()[:500]  # the learning goals
        image = section.locator("img")
        loaded = image.count() == 1 and image.evaluate("img => img.complete && img.naturalWidth > 0")
        assert loaded, f"no figure, or one that does not load: {section.inner_text()[:200]}"
    links = page.locator("a[href]").evaluate_all("links => links.map(a => a.href)")
    assert len(links) >= 3 * len(LECTURES), links
    for url in dict.fromkeys(links):
        if url.endswith(".ipynb"):  # the exercise to download: a notebook
            response = page.request.get(url)
            assert response.status == 200, url
            assert nbformat.reads(response.text(), as_version=4).cells, url
            continue
        response = page.goto(url)
        assert response.status == 200, url
        assert page.locator(".jp-Cell").count() > 0, f"{url}: no notebook cells on the page"
        assert not page.locator(".jp-OutputArea-output:has-text('Traceback')").count(), url
        if "/exercises/" not in url:  # an executed lecture shows its figures
            assert page.locator(".jp-OutputArea-output img").count() > 0, f"{url}: no figure"
        assert page.locator("a", has_text="home page").count() == 1, f"{url}: no way back to the home page"
    assert not page.console_errors, page.console_errors
