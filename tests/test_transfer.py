"""il_course.transfer: what a student's answer cell defines reaches the tests as it would in a
plain namespace (the oracle: the same cells exec'd in one namespace), and carrying it runs none of
the student's code in the grading kernel, even from a table the student's cell crafted.

Cells run in a forked child as in the grading kernel (il_course.kernel); the values come back as
a node table and are rebuilt here. A probe (instructor code) then reads them in both namespaces.
"""

from __future__ import annotations

import ast
import builtins
import enum
import os
import pickle
import sys
import types

import numpy as np
import pytest
import torch

from il_course import transfer

PARENT_RAN = "_il_course_test_transfer_ran"  # set on builtins by attack code, if it ever runs here


def _statements(source: str):
    for node in ast.parse(source).body:
        yield compile(ast.Module(body=[node], type_ignores=[]), "<cell>", "exec", dont_inherit=True)


def carry(cells: list[str], craft=None) -> tuple[dict, dict]:
    """Run each cell in a forked child, rebuild what it bound in this process (the kernel's side).
    ``craft(nodes, names)`` edits the child's table before it is sent (an attacker's table)."""
    module = types.ModuleType("__main__")
    ns = module.__dict__
    compiled: dict[int, list] = {}
    refused: dict[str, str] = {}
    for key, source in enumerate(cells):
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: never returns
            try:
                os.close(r)
                sys.modules["__main__"] = module
                before = dict(ns)
                for code in _statements(source):
                    exec(code, ns)
                this = transfer.cell_code_objects(source)

                def locate(code, this=this, key=key):
                    for k, codes in [*compiled.items(), (key, this)]:
                        for i, c in enumerate(codes):
                            if c == code:
                                return ("cell", k, i)
                    return None

                changed = {k: v for k, v in ns.items() if not k.startswith("__") and before.get(k, r) is not v}
                payload, why = transfer.encode_bindings(changed, locate)
                if craft is not None:
                    table = pickle.loads(payload)
                    craft(table["nodes"], table["names"])
                    payload = pickle.dumps(table, protocol=4)
                os.write(w, pickle.dumps((payload, why)))
            finally:
                os._exit(0)
        os.close(w)
        data = b""
        while chunk := os.read(r, 1 << 20):
            data += chunk
        os.close(r)
        os.waitpid(pid, 0)
        payload, why = pickle.loads(data)
        compiled[key] = transfer.cell_code_objects(source)
        values, why2 = transfer.decode_bindings(payload, lambda where: compiled[where[1]][where[2]], ns,
                                                transfer.trusted_roots())
        ns.update(values)
        refused.update(why, **why2)
    return ns, refused


def plain(cells: list[str]) -> dict:
    module = types.ModuleType("__main__")
    saved = sys.modules["__main__"]
    sys.modules["__main__"] = module
    try:
        for source in cells:
            for code in _statements(source):
                exec(code, module.__dict__)
    finally:
        sys.modules["__main__"] = saved
    return module.__dict__


def same(a, b) -> bool:
    if isinstance(a, enum.Enum):  # members of two classes of the same name
        return type(a).__qualname__ == type(b).__qualname__ and (a.name, a.value) == (b.name, b.value)
    if type(a).__module__ == "__main__" and not isinstance(a, tuple):  # a cell's class: two classes, one text
        return type(a).__qualname__ == type(b).__qualname__ and repr(a) == repr(b)
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b)
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if isinstance(a, list | tuple) and not hasattr(a, "_fields"):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return type(a).__name__ == type(b).__name__ and a == b


def probe(ns: dict, expressions: list[str]) -> list:
    return [eval(e, ns) for e in expressions]  # noqa: S307 - the probes are this test's own code


# Each case: the student's cells, then probes (instructor code) evaluated in both namespaces.
CASES = {
    "dataclass": (['''
import dataclasses
from dataclasses import dataclass, field
import numpy as np

@dataclass
class Config:
    """Training settings."""
    lr: float
    steps: int = 100
    widths: list = field(default_factory=lambda: [64, 64])
    tag: str = field(default="run", repr=False, compare=False)

    def scaled(self, k):
        return dataclasses.replace(self, lr=self.lr * k)

@dataclass(frozen=True, order=True)
class Point:
    x: float
    y: float = 0.0

    @property
    def norm(self):
        return float(np.hypot(self.x, self.y))

@dataclass
class Longer(Config):
    z: float = 1.0
    def __post_init__(self):
        self.w = self.lr + self.z

@dataclass(kw_only=True)
class Opts:
    beta: float = 0.5
    seed: int
''', '''cfg = Config(0.1)'''], [
        "repr(Config(1e-3))", "Config(1e-3) == Config(1e-3, tag='other')", "Config(0.1).widths is not Config(0.1).widths",
        "cfg.scaled(2.0).lr", "[f.name for f in dataclasses.fields(Config)]", "Config.__doc__",
        "sorted([Point(2.0), Point(1.0, 5.0)])", "hash(Point(1.0, 2.0)) == hash(Point(1.0, 2.0))", "Point(3.0, 4.0).norm",
        "Config.__hash__ is None", "repr(Longer(1.0, z=2.0)), Longer(1.0, z=2.0).w", "repr(Opts(seed=3))",
        "dataclasses.asdict(cfg)", "Point.__match_args__",
        "(lambda p: (lambda: setattr(p, 'x', 1.0)))(Point(0.0))",
    ]),
    "classes": (['''
import abc, functools
class Base(abc.ABC):
    k = 3
    @abc.abstractmethod
    def f(self, x): ...
    def __init__(self, v):
        self._v = v
    @property
    def v(self):
        return self._v
    @v.setter
    def v(self, value):
        self._v = 2 * value
    @staticmethod
    def s(x):
        return x + 1
    @classmethod
    def make(cls):
        return cls(5)
    @functools.cached_property
    def big(self):
        return [self._v] * 3
class Child(Base):
    def f(self, x):
        return super().s(x) * self.v
    def __repr__(self):
        return f"Child({self.v})"
c = Child.make()
c.v = 4
'''], ["c.v", "c.f(2)", "repr(Child(1))", "Child.s(1)", "Child(2).big", "Child.k", "isinstance(Child(1), Base)",
       "(lambda: Base(1))"]),
    "named_tuples_enums": (['''
import collections, enum, typing
Pt = collections.namedtuple("Pt", "x y", defaults=[0.0])
class Step(typing.NamedTuple):
    obs: int
    act: int = 0
    def flip(self):
        return self._replace(act=1 - self.act)
class Color(enum.Enum):
    RED = 1
    GREEN = "g"
    def lower(self):
        return self.name.lower()
class Size(enum.IntEnum):
    S = 1
    L = 3
class Perm(enum.Flag):
    R = enum.auto()
    W = enum.auto()
red, step, pts = Color.RED, Step(3), [Pt(1.0), Pt(2.0, 3.0)]
'''], ["Pt(1, 2)", "pts", "step.flip()", "Step._fields, Step._field_defaults", "Pt(4)._asdict()", "Color.RED",
       "red is Color.RED", "Color('g').lower()", "Size.L + 1", "[m.name for m in Color]", "Perm.R | Perm.W",
       "{red: 1}[Color.RED]", "isinstance(step, tuple)"]),
    "functions": (['''
import functools, contextlib
import torch
def outer(k):
    def inner(x):
        return x * k
    return inner
triple = outer(3)
def apply(x, f=lambda z: z * 2, *, g=lambda z: z + 1):
    return g(f(x))
@functools.lru_cache(maxsize=None)
def fib(n):
    return n if n < 2 else fib(n - 1) + fib(n - 2)
@functools.cache
def square(n):
    return n * n
add10 = functools.partial(lambda a, b: a + b, 10)
def squares(n):
    for i in range(n):
        yield i * i
@torch.no_grad()
def evaluate(w, x):
    y = w * x
    return y.requires_grad
@contextlib.contextmanager
def opened(log):
    log.append("in")
    yield log
    log.append("out")
'''], ["triple(2)", "apply(3)", "fib(30)", "square(7)", "add10(1)", "list(squares(4))",
       "evaluate(torch.ones(2, requires_grad=True), torch.ones(2))",
       "(lambda log: [list(l) for l in [opened(log).__enter__()]] and log)([])"]),
    "torch_numpy_rng": (['''
import numpy as np
import torch
torch.manual_seed(0)
class Net(torch.nn.Module):
    def __init__(self, d):
        super().__init__()
        self.body = torch.nn.Sequential(torch.nn.Linear(d, 8), torch.nn.Tanh(), torch.nn.Linear(8, 2))
        self.register_buffer("scale", torch.full((2,), 0.5))
    def forward(self, x):
        return self.body(x) * self.scale
net = Net(3)
opt = torch.optim.Adam(net.parameters(), lr=1e-2)
records = np.zeros(3, dtype=[("obs", "f8", (2,)), ("act", "i4")])
records["act"] = [1, 0, 1]
rec = records.view(np.recarray)
gen = torch.Generator().manual_seed(7)
torch.rand(3, generator=gen)
rng = np.random.default_rng(4)
rng.random(5)
legacy = np.random.RandomState(5)
'''], ["net(torch.ones(4, 3))", "sorted(net.state_dict())", "[p.shape for p in net.parameters()]",
       "opt.param_groups[0]['params'][0] is next(net.parameters())", "records.dtype, records['act']", "records[1]",
       "rec.act", "torch.rand(4, generator=gen)", "gen.initial_seed()", "rng.random(3)", "legacy.rand(2)"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_carried_like_a_plain_namespace(case):
    cells, expressions = CASES[case]
    expected = probe(plain(cells), expressions)  # first: the children fork with the imports done
    ns, refused = carry(cells)
    assert refused == {}, refused
    got = probe(ns, expressions)
    for e, a, b in zip(expressions, expected, got):
        if callable(a):  # a probe that must raise the same error in both
            with pytest.raises(Exception) as plain_error:
                a()
            with pytest.raises(plain_error.type):
                b()
        else:
            assert same(a, b), f"{e}: plain {a!r}, carried {b!r}"


REFUSED = {  # what cannot be carried, and what the note tells the student to do instead
    "squares = (i * i for i in range(3))": ("squares", "bind a list"),
    "it = iter([1, 2])": ("it", "bind a list"),
    "import dataclasses\n@dataclasses.dataclass(slots=True)\nclass S:\n    x: int = 0": ("S", "without slots=True"),
    "import numpy as np\nm = np.ma.masked_array([1.0, 2.0], mask=[0, 1])": ("m", ".data and .mask"),
    "import numpy as np\nobjs = np.array([{}, 1], dtype=object)": ("objs", "numeric dtype"),
    "import enum\nclass E(enum.Enum):\n    A = 1\n    def __new__(cls, v):\n        o = object.__new__(cls)\n"
    "        o._value_ = v\n        return o": ("E", "plain values"),
    "f = eval('lambda: 1')": ("f", "define it with def"),
    "import typing\nT = typing.TypeVar('T')\nclass Box(typing.Generic[T]):\n    pass": ("Box", "drop Generic"),
}


@pytest.mark.parametrize("source", sorted(REFUSED))
def test_refused_with_a_reason(source):
    name, advice = REFUSED[source]
    ns, refused = carry([source])
    assert name not in ns and advice in refused.get(name, ""), refused


def test_classes_of_an_earlier_cell_stay_the_same_class():
    """An object made in a later cell is an instance of the class the tests see (isinstance and a
    dataclass's == hold); a class changed by a later cell travels again, changed."""
    cells = ["from dataclasses import dataclass, field, InitVar\nfrom typing import ClassVar\n"
             "@dataclass\nclass P:\n    x: float = 1.0\n    n: ClassVar[int] = 0\n"
             "    scale: InitVar[float] = 1.0\n    kids: list = field(default_factory=list, metadata={'u': 'm'})\n"
             "    def __post_init__(self, scale):\n        self.x = self.x * scale",
             "p = P(2.0, 3.0)\n@dataclass\nclass Q(P):\n    tag: str = 'q'\nq = Q(tag='r')",
             "P.n = 5\nr = P()"]
    ns, refused = carry(cells)
    assert refused == {}, refused
    P, Q = ns["P"], ns["Q"]
    assert isinstance(ns["p"], P) and ns["p"] == P(6.0) and isinstance(ns["q"], P) and ns["q"] == Q(tag="r")
    assert repr(ns["p"]) == "P(x=6.0, kids=[])" and P.__dataclass_fields__["kids"].metadata["u"] == "m"
    assert type(ns["r"]).n == 5 and P.n == 0  # the change of cell 3 reaches r's (carried) class only


# --------------------------------------------------------------------------- attacks
# Each attack's code would set builtins.PARENT_RAN if it ever ran in this (the kernel's) process.

HOOK = f'''
class Evil:
    def __getattribute__(self, name):
        setattr(__import__("builtins"), "{PARENT_RAN}", True)
        return object.__getattribute__(self, name)
    def __eq__(self, other):
        setattr(__import__("builtins"), "{PARENT_RAN}", True)
        return False
    def __hash__(self):
        setattr(__import__("builtins"), "{PARENT_RAN}", True)
        return 0
    def __call__(self, *args):
        setattr(__import__("builtins"), "{PARENT_RAN}", True)
    def __get__(self, obj, owner=None):
        setattr(__import__("builtins"), "{PARENT_RAN}", True)
        return self
evil = Evil()
'''


def _swap(nodes, names, name, make):
    """Replace the node of ``name`` with ``make(nodes)`` (an attacker's table)."""
    nodes[names[name]] = make(nodes)


ATTACKS = {
    "dict_key": ([HOOK + "\n" + "d = {evil: 1}\ns = {evil}"], None),
    "dataclass_default": ([HOOK + "\n" + "import dataclasses\n@dataclasses.dataclass\nclass D:\n    x: object = evil"], None),
    "enum_value": ([HOOK + "\n" + "import enum\nclass E(enum.Enum):\n    A = 1\nE._value2member_map_.clear()\n"
                          "E.A._value_ = evil"], None),
    "enum_member_key": ([HOOK + "\n" + "import enum\nclass E(enum.Enum):\n    A = 1\n"
                               f"    def __getattribute__(self, name):\n        setattr(__import__('builtins'), '{PARENT_RAN}', 1)\n"
                               "        return object.__getattribute__(self, name)\n"
                               "d = {E.A: 1}"], None),
    "abstract_descriptor": ([HOOK + "\n" + "import abc\nclass A(abc.ABC):\n    f = abc.abstractmethod(lambda self: 0)\n"
                                   "A.f = evil\nA.__abstractmethods__ = frozenset({'f'})\nclass B(A):\n    pass"], None),
    "base_is_an_object": ([HOOK + "\n" + "class C:\n    pass"],
                          lambda nodes, names: _swap(nodes, names, "C", lambda n: (
                              "class", "C", "C", [names["evil"]], n[names["C"]][4], [], None, None))),
    "metaclass_is_an_object": ([HOOK + "\n" + "class C:\n    pass"],
                               lambda nodes, names: _swap(nodes, names, "C", lambda n: (
                                   "class", "C", "C", [], names["evil"], [], None, None))),
    "property_of_an_object": ([HOOK + "\n" + "p = property(lambda self: 1)"],
                              lambda nodes, names: _swap(nodes, names, "p", lambda n: (
                                  "property", names["evil"], n[names["p"]][2], n[names["p"]][2], n[names["p"]][2]))),
    "staticmethod_of_an_object": ([HOOK + "\n" + "m = staticmethod(len)"],
                                  lambda nodes, names: _swap(nodes, names, "m", lambda n: (
                                      "staticmethod", names["evil"]))),
    "dataclass_field_name_injection": (["import dataclasses\n@dataclasses.dataclass\nclass D:\n    x: int = 0"],
                                       lambda nodes, names: nodes.__setitem__(names["D"], nodes[names["D"]][:7] + (
                                           ("dataclass", nodes[names["D"]][7][1], [
                                               (f"x=setattr(__import__('builtins'), '{PARENT_RAN}', 1)",)
                                               + nodes[names["D"]][7][2][0][1:]]),))),
    "namedtuple_field_injection": (["import collections\nP = collections.namedtuple('P', 'x')"],
                                   lambda nodes, names: nodes.__setitem__(names["P"], nodes[names["P"]][:7] + (
                                       ("namedtuple", [f"x=setattr(__import__('builtins'), '{PARENT_RAN}', 1)"],
                                        nodes[names["P"]][7][2]),))),
    "library_code_from_main": (["def f():\n    return 1"],
                               lambda nodes, names: nodes.__setitem__(names["f"], (
                                   "function", ["lib", "__main__", "f", 1]) + nodes[names["f"]][2:])),
}


@pytest.mark.parametrize("attack", sorted(ATTACKS))
def test_carrying_runs_no_student_code(attack):
    cells, craft = ATTACKS[attack]
    try:
        carry(["".join(cells)], craft)
        assert not hasattr(builtins, PARENT_RAN), f"{attack}: the student's code ran in the kernel"
    finally:
        if hasattr(builtins, PARENT_RAN):
            delattr(builtins, PARENT_RAN)


# --------------------------------------------------------------------------- the real kernel

KERNEL_ANSWER = '''
import collections, dataclasses, enum, functools
import numpy as np

@dataclasses.dataclass(frozen=True)
class Schedule:
    beta: float
    rounds: int = 3
    def betas(self):
        return [self.beta ** i for i in range(self.rounds)]

Pair = collections.namedtuple("Pair", "obs act")
Mode = enum.Enum("Mode", "TRAIN EVAL")

@functools.lru_cache(maxsize=8)
def cost(t):
    return 0.5 * t

default = Schedule(0.5)
batches = (np.ones(2) * i for i in range(3))
'''
KERNEL_SETTINGS = '''import warnings
import numpy as np
warnings.simplefilter("ignore")
np.seterr(all="ignore")
'''
KERNEL_PROBE = '''print(default, default.betas(), Schedule(0.9, rounds=2) == Schedule(0.9, 2), Pair(1, act=2), Mode.EVAL,
      cost(4), cost.cache_info().currsize)
'''


def test_through_the_grading_kernel():
    """The real kernel: the answer cell runs in a child, the probe (an instructor cell) in the
    kernel sees the same as in a plain namespace, and the cell's output names what stays behind."""
    import contextlib
    import io

    from jupyter_client.kernelspec import KernelSpec
    from jupyter_client.manager import KernelManager

    from il_course.kernel import cell_digest
    from il_course.sandbox import _kernel_argv, kernel_env

    ns = plain([KERNEL_ANSWER])
    expected = io.StringIO()
    with contextlib.redirect_stdout(expected):
        exec(KERNEL_PROBE, ns)  # noqa: S102 - the test's own probe
    km = KernelManager()
    km._kernel_spec = KernelSpec(argv=_kernel_argv(sys.executable), display_name="grading", language="python",
                                 env=kernel_env([cell_digest(KERNEL_PROBE)], {}))
    km.start_kernel()
    kc = km.client()
    try:
        kc.start_channels()
        kc.wait_for_ready(timeout=60)
        outputs = []
        for cell in (KERNEL_ANSWER, KERNEL_PROBE, KERNEL_SETTINGS):
            out: list[str] = []
            kc.execute_interactive(cell, timeout=60, output_hook=lambda msg, out=out: out.append(
                msg["content"].get("text", "") if msg["msg_type"] == "stream" else ""))
            outputs.append("".join(out))
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)
    assert "batches: a generator (an iterator" in outputs[0] and "bind a list" in outputs[0], outputs[0]
    assert "Schedule" not in outputs[0] and "settings" not in outputs[0], outputs[0]
    # settings of the cell's own process: named, with the way to get them into a function
    assert "warnings.catch_warnings" in outputs[2] and "np.errstate" in outputs[2], outputs[2]
    assert outputs[1] == expected.getvalue(), (outputs[1], expected.getvalue())
