"""The grading kernel: a submission's own cells cannot touch the process its tests run in.

``python -m il_course.kernel -f CONNECTION_FILE`` is an IPython kernel that the autograder starts
for every submission (see :mod:`il_course.sandbox`, which also wraps it in an OS sandbox). It
knows which cells are the instructor's: the grader passes the SHA-256 of every locked and test
cell of the assignment (taken from the gradebook) in ``IL_COURSE_TRUSTED_CELLS``. Then:

- an instructor cell (setup, tests) runs in the kernel as usual;
- every other cell (answers, cells the student added or edited) runs in a child forked from the
  kernel just for that cell. Its output is shown as usual; whatever it does to modules, builtins,
  IPython, ``sys`` or the kernel dies with the child. Only the names it bound come back, rebuilt
  by :mod:`il_course.transfer` without running the student's code;
- the tests see the student's names only where no instructor cell bound that name and it is
  not a builtin: a student who rebinds ``assert_close``, ``np``, ``abs`` or ``__builtins__``
  changes only what their own functions see.

So no top-level code of a submission ever runs where the tests run; the only student code that
does is what the tests call (the graded functions), while they call it. Top-level statements of
answer cells therefore cannot set state for the tests (global seeds, default dtypes, warning
filters): only the names they define reach them.

Resource limits (``IL_COURSE_LIMITS``, JSON of RLIMIT names to values) are applied first thing,
before any other import, and bind the kernel and every process it forks. Without
``IL_COURSE_TRUSTED_CELLS`` every cell counts as the student's.
"""

from __future__ import annotations

import json
import os
import resource
import sys

LIMITS_ENV = "IL_COURSE_LIMITS"
TRUSTED_ENV = "IL_COURSE_TRUSTED_CELLS"


def apply_limits(limits: dict[str, int]) -> None:
    """Set soft and hard rlimits (``{"AS": bytes, "CPU": seconds, ...}``); never raises one."""
    for name, value in limits.items():
        which = getattr(resource, "RLIMIT_" + name)
        soft, hard = resource.getrlimit(which)
        value = int(value)
        if hard != resource.RLIM_INFINITY:
            value = min(value, hard)
        resource.setrlimit(which, (value, value))


if __name__ == "__main__":  # before the heavy imports: the limits bind everything after them
    apply_limits(json.loads(os.environ.pop(LIMITS_ENV, "{}")))

import hashlib  # noqa: E402
import pickle  # noqa: E402
import re  # noqa: E402
import select  # noqa: E402
import signal  # noqa: E402
import struct  # noqa: E402
import types  # noqa: E402

from ipykernel.ipkernel import IPythonKernel  # noqa: E402
from ipykernel.kernelapp import IPKernelApp  # noqa: E402

from il_course import transfer  # noqa: E402

# IPython's own bookkeeping names, never carried between namespaces
_INTERNAL = re.compile(r"_|__|___|_i{1,3}|_i\d+|_\d+|_ih|_oh|_dh|In|Out|get_ipython|exit|quit")
_MAX_RESULT = 512 * 2**20  # bytes a cell's child may send back


def cell_digest(source: str) -> str:
    """The SHA-256 hex digest the grader and the kernel use to recognise an instructor cell."""
    return hashlib.sha256(source.encode("utf-8")).hexdigest()


class GuardedKernel(IPythonKernel):
    """IPython kernel that runs every cell not known to be the instructor's in a forked child."""

    implementation = "il_course-guarded"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        try:
            trusted = json.loads(os.environ.pop(TRUSTED_ENV, "[]"))
        except ValueError:
            trusted = []
        self._trusted: frozenset[str] = frozenset(x for x in trusted if isinstance(x, str))
        # the globals of the student's functions: a module's namespace, so that a child can run a
        # cell in it (IPython runs cells in its user module's __dict__)
        self._student_module = types.ModuleType("__main__")
        self._student_ns: dict = self._student_module.__dict__
        self._student_ns.update(self.shell.user_ns)
        self._owned: set[str] = set()  # names an instructor cell bound: the tests' own
        self._cells: dict[int, tuple[str, int, str]] = {}  # key -> (transformed source, flags, filename)
        self._codes: dict[int, list[types.CodeType]] = {}
        self._registry: dict[int, tuple[tuple, types.CodeType]] = {}  # id(code) -> (key, code)
        self._roots = transfer.trusted_roots()
        self._next_key = 0

    # ------------------------------------------------------------------ dispatch
    async def do_execute(self, code, silent, store_history=True, user_expressions=None, allow_stdin=False,
                         *, cell_meta=None, cell_id=None):
        if cell_digest(code) in self._trusted:
            ns = self.shell.user_ns
            before = dict(ns)
            reply = await super().do_execute(code, silent, store_history, user_expressions, allow_stdin,
                                             cell_meta=cell_meta, cell_id=cell_id)
            for name, value in list(ns.items()):
                if name not in before or before[name] is not value:
                    self._student_ns[name] = value
                    if not _INTERNAL.fullmatch(name):
                        self._owned.add(name)
            for name in before:
                if name not in ns:
                    self._student_ns.pop(name, None)
            return reply
        return self._run_isolated(code, silent, store_history, allow_stdin)

    def _visible(self, name: str) -> bool:
        """Whether a name the student bound is what the tests see under that name."""
        return (name.isidentifier() and not name.startswith("__") and name not in transfer.BUILTIN_NAMES
                and name not in self._owned and not _INTERNAL.fullmatch(name))

    # ------------------------------------------------------------------ the student's cells
    def _run_isolated(self, code: str, silent: bool, store_history: bool, allow_stdin: bool) -> dict:
        shell = self.shell
        number = shell.execution_count
        key = self._next_key
        self._next_key += 1
        try:
            transformed = shell.transform_cell(code)
        except Exception:  # noqa: BLE001 - the child reports the error the same way IPython does
            transformed = code
        sys.stdout.flush()
        sys.stderr.flush()
        self._forward_input(allow_stdin)
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: run the cell, send back what it made, never return
            status = 0
            try:
                os.close(r)
                self._child(code, transformed, silent, store_history, key, w)
            except BaseException:  # noqa: BLE001 - nothing may escape into the kernel's code paths
                status = 1
                if os.environ.get("IL_COURSE_KERNEL_DEBUG"):
                    import traceback

                    with open(os.environ["IL_COURSE_KERNEL_DEBUG"], "a") as f:
                        traceback.print_exc(file=f)
            finally:
                os._exit(status)
        os.close(w)
        interrupted = False
        try:
            raw, exit_status = self._collect(pid, r)
        except KeyboardInterrupt:
            interrupted = True
            raw, exit_status = None, None
        finally:
            os.close(r)
            self._reap(pid)
            self._restore_input()
        # From here on the kernel rebuilds what the child sent: an interrupt now (a time limit
        # that fires late) must not break off an import half-way, so it is deferred to the end.
        late: list = []
        previous = signal.signal(signal.SIGINT, lambda *_: late.append(1))
        try:
            return self._finish(code, transformed, number, key, store_history, raw, exit_status, interrupted)
        finally:
            signal.signal(signal.SIGINT, previous)

    def _finish(self, code, transformed, number, key, store_history, raw, exit_status, interrupted) -> dict:
        shell = self.shell
        if store_history:
            shell.execution_count += 1
        filename = shell.compile.cache(transformed, number, raw_code=code)
        result = None
        if raw is not None:
            try:
                result = transfer.load_plain(raw)
            except Exception:  # noqa: BLE001 - a crafted result is no result
                result = None
            if type(result) is not dict:
                result = None
        if result is None:
            if interrupted:
                return self._error(number, "KeyboardInterrupt", "the cell was interrupted", [
                    "KeyboardInterrupt: the cell was interrupted (time limit?)"])
            how = f"exit status {exit_status}" if exit_status is not None else "no result"
            return self._error(number, "CellProcessDied", f"the cell's process ended without a result ({how})", [
                f"CellProcessDied: the process running this cell ended without a result ({how}): it was "
                f"killed by a resource limit (memory, CPU time, processes) or ended itself"])
        flags = result.get("flags")
        flags = flags if type(flags) is int else 0
        self._cells[key] = (transformed, flags & transfer._FUTURE_FLAGS, filename)
        self._replay(result.get("events"), number)
        notes = []
        bindings = result.get("bindings")
        if type(bindings) is bytes:
            try:
                values, refused = transfer.decode_bindings(bindings, self._code_for, self._student_ns, self._roots)
            except Exception as exc:  # noqa: BLE001 - crafted tables are refused whole
                values, refused = {}, {"(all names)": f"unreadable ({type(exc).__name__})"}
            deleted = result.get("deleted")
            for name in deleted if type(deleted) is list else ():
                if type(name) is str and not _INTERNAL.fullmatch(name):
                    self._student_ns.pop(name, None)
                    if self._visible(name):
                        shell.user_ns.pop(name, None)
            for name, value in values.items():
                if not name.isidentifier() or _INTERNAL.fullmatch(name):
                    continue
                self._student_ns[name] = value
                if self._visible(name):
                    shell.user_ns[name] = value
            child_refused = result.get("refused")
            if type(child_refused) is dict:
                refused = {**{k: v for k, v in child_refused.items() if type(k) is str and type(v) is str},
                           **refused}
            for name, why in sorted(refused.items()):
                notes.append(f"  {name}: {why}")
        if notes:
            print("note (grader): these names stay in this cell and are not seen by the tests or later "
                  "cells:\n" + "\n".join(notes))
            sys.stdout.flush()
        error = result.get("error")
        if result.get("success") is True or type(error) is not tuple or len(error) != 3:
            if result.get("success") is True:
                return {"status": "ok", "execution_count": number, "user_expressions": {}, "payload": []}
            error = ("Error", "the cell failed", [])
        ename, evalue, stb = (str(error[0]), str(error[1]),
                              [str(x) for x in error[2]] if type(error[2]) is list else [])
        return self._error(number, ename, evalue, stb)

    def _error(self, number: int, ename: str, evalue: str, stb: list[str]) -> dict:
        self.shell._showtraceback(type(ename if ename.isidentifier() else "Error", (), {}), evalue, stb)
        return {"status": "error", "execution_count": number, "ename": ename, "evalue": evalue,
                "traceback": stb, "user_expressions": {}, "payload": []}

    def _replay(self, events, number: int) -> None:
        """Show the child's outputs as this cell's (they are only data: text and mime bundles)."""
        if type(events) is not list:
            return
        for event in events:
            if type(event) is not tuple or not event:
                continue
            kind = event[0]
            if kind == "stream" and len(event) == 3 and type(event[2]) is str:
                stream = sys.stderr if event[1] == "stderr" else sys.stdout
                stream.write(event[2])
                stream.flush()
            elif kind in ("display_data", "execute_result") and len(event) == 3 and type(event[1]) is dict:
                data = {k: v for k, v in event[1].items() if type(k) is str}
                metadata = event[2] if type(event[2]) is dict else {}
                sys.stdout.flush()
                if kind == "display_data":
                    self.shell.display_pub.publish(data=data, metadata=metadata)
                else:
                    self.session.send(self.iopub_socket, "execute_result",
                                      {"data": data, "metadata": metadata, "execution_count": number},
                                      parent=self.get_parent("shell"), ident=self._topic("execute_result"))
            elif kind == "clear" and len(event) == 2:
                self.shell.display_pub.clear_output(wait=bool(event[1]))

    def _code_for(self, where) -> types.CodeType:
        """The kernel's own code object for a key a child named: never bytecode from the child."""
        if type(where) is not list or len(where) != 3 or where[0] != "cell" or type(where[1]) is not int \
                or type(where[2]) is not int:
            raise transfer.Refused("bad code reference")
        key, index = where[1], where[2]
        if key not in self._cells:
            raise transfer.Refused("code from a cell this kernel did not run")
        if key not in self._codes:
            source, flags, filename = self._cells[key]
            codes = transfer.cell_code_objects(source, flags, filename)
            self._codes[key] = codes
            for i, c in enumerate(codes):
                self._registry[id(c)] = (("cell", key, i), c)
        codes = self._codes[key]
        if not 0 <= index < len(codes):
            raise transfer.Refused("bad code reference")
        return codes[index]

    def _collect(self, pid: int, r: int) -> tuple[bytes | None, int | None]:
        """Read the child's length-prefixed result; None if it ended without one."""
        chunks, need, header = [], None, b""
        exited, status = False, None
        while True:
            ready, _, _ = select.select([r], [], [], 0.2)
            if ready:
                data = os.read(r, 1 << 20)
                if not data:
                    break
                if need is None:
                    header += data
                    if len(header) < 8:
                        continue
                    (need,) = struct.unpack("<Q", header[:8])
                    if need > _MAX_RESULT:
                        return None, None
                    data = header[8:]
                chunks.append(data)
                if sum(map(len, chunks)) >= need:
                    return b"".join(chunks)[:need], None
            elif not exited:
                done, st = os.waitpid(pid, os.WNOHANG)
                if done:
                    exited, status = True, os.waitstatus_to_exitcode(st)
            else:
                break  # the child is gone and whoever holds the pipe sends nothing
        return None, status

    def _reap(self, pid: int) -> None:
        """Kill the child and everything it started (its process group), and wait for it."""
        for target in (lambda: os.killpg(pid, signal.SIGKILL), lambda: os.kill(pid, signal.SIGKILL)):
            try:
                target()
            except (ProcessLookupError, PermissionError):
                pass
        try:
            os.waitpid(pid, 0)
        except ChildProcessError:
            pass

    def _child(self, code: str, transformed: str, silent: bool, store_history: bool, key: int, w: int) -> None:
        """In the forked child: run the cell in the student's namespace, capture its outputs, send
        back the names it bound. Nothing here can reach the kernel any more."""
        os.setpgid(0, 0)
        devnull = os.open(os.devnull, os.O_RDWR)
        for fd in (1, 2):
            os.dup2(devnull, fd)
        os.closerange(3, w)
        os.closerange(w + 1, 1 << 16)
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if "torch" in sys.modules:  # a forked OpenMP pool hangs; one thread is all a cell needs
            sys.modules["torch"].set_num_threads(1)
        from IPython.core.displaypub import DisplayPublisher

        shell = self.shell
        events: list = []

        class _Stream:
            def __init__(self, name):
                self.name = name

            def write(self, text):
                text = str(text)
                if events and events[-1][0] == "stream" and events[-1][1] == self.name:
                    events[-1] = ("stream", self.name, events[-1][2] + text)
                else:
                    events.append(("stream", self.name, text))
                return len(text)

            def flush(self):
                pass

            def isatty(self):
                return False

            encoding = "utf-8"

        class _Publisher(DisplayPublisher):
            def publish(self, data, metadata=None, *args, **kwargs):
                events.append(("display_data", dict(data), dict(metadata or {})))

            def clear_output(self, wait=False):
                events.append(("clear", bool(wait)))

        hook = shell.displayhook

        def _finish_displayhook():
            msg, hook.msg = getattr(hook, "msg", None), None
            if msg and msg["content"].get("data"):
                events.append(("execute_result", dict(msg["content"]["data"]),
                               dict(msg["content"].get("metadata") or {})))

        def _traceback(etype, evalue, stb):
            events.append(("error", (getattr(etype, "__name__", "Error"), str(evalue), list(stb))))

        sys.stdout, sys.stderr = _Stream("stdout"), _Stream("stderr")
        shell.display_pub = _Publisher()
        hook.finish_displayhook = _finish_displayhook
        shell._showtraceback = _traceback
        ns = self._student_ns
        shell.user_module = self._student_module
        shell.user_ns = ns
        sys.modules["__main__"] = self._student_module
        shell.ns_table["user_global"] = ns
        shell.ns_table["user_local"] = ns
        before = dict(ns)
        settings = transfer.process_settings()

        result = shell.run_cell(code, store_history=store_history, silent=silent)

        for line in transfer.settings_notes(settings, transfer.process_settings()):
            print(line)
        sys.stdout, sys.stderr = sys.__stdout__, sys.__stderr__
        error = next((e[1] for e in reversed(events) if e[0] == "error"), None)
        events = [e for e in events if e[0] != "error"]
        if not result.success and error is None:
            exc = result.error_before_exec or result.error_in_exec
            error = (type(exc).__name__, str(exc), [f"{type(exc).__name__}: {exc}"])
        changed = {name: value for name, value in ns.items()
                   if type(name) is str and not _INTERNAL.fullmatch(name)
                   and (name not in before or before[name] is not value)}
        deleted = [name for name in before if name not in ns and type(name) is str]
        flags = int(getattr(shell.compile, "flags", 0))
        this_cell: list | None = None

        def locate(code_obj):
            known = self._registry.get(id(code_obj))
            if known is not None and known[1] is code_obj:
                return known[0]
            nonlocal this_cell
            if this_cell is None:
                try:
                    this_cell = transfer.cell_code_objects(transformed, flags)
                except SyntaxError:
                    this_cell = []
            for i, c in enumerate(this_cell):
                if c == code_obj:
                    return ("cell", key, i)
            return None

        payload, refused = transfer.encode_bindings(changed, locate)
        out = pickle.dumps({"events": events, "success": bool(result.success), "error": error,
                            "bindings": payload, "refused": refused, "deleted": deleted, "flags": flags},
                           protocol=4)
        data = struct.pack("<Q", len(out)) + out
        view = memoryview(data)
        while view:
            n = os.write(w, view)
            view = view[n:]


def main() -> None:
    IPKernelApp.launch_instance(kernel_class=GuardedKernel)


if __name__ == "__main__":
    main()
