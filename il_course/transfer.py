"""Carry the names a student's cell defined from a throw-away process into the grading kernel,
without running any of the student's code on the way.

The grading kernel (:mod:`il_course.kernel`) runs every cell a student could have written in a
forked child process; only the names the cell bound come back, as a plain table of nodes built
by :func:`encode` in the child and rebuilt by :class:`Decoder` in the kernel. The child is
untrusted, so the decoder assumes the table was crafted by an attacker:

- it is read with a pickle loader that can build nothing but built-in containers and scalars
  (every class and function lookup is refused), so reading it runs no code;
- a function is never rebuilt from bytecode the child sent: the child names a code object by
  (cell, position) and the kernel takes that code object from its own compile of the cell's
  source (it saw every cell's source before forking); a function made by ``exec`` or loaded
  from a file the student wrote is refused;
- classes are created empty and filled attribute by attribute, so no metaclass, no
  ``__init_subclass__`` and no ``__set_name__`` of the student's runs; objects are made with
  ``object.__new__`` and get their ``__dict__`` filled directly (no ``__init__``,
  ``__setstate__``, ``__setattr__``); classes defining ``__del__`` are refused;
- modules and everything else named by reference are looked up (never called) in modules the
  kernel imports from the installed environment, never from the student's folder.

Supported values: None, bool, int, float, complex, str, bytes, list, tuple, dict, set, frozenset,
OrderedDict, defaultdict, slice, range; numpy arrays (no object dtype), scalars, dtypes and
random Generators; torch tensors, Parameters, dtypes, devices, Sizes and Generators; functions
and lambdas (with defaults, closures and attributes), classes (plain or ``torch.nn.Module``
subclasses), their instances, bound methods, ``functools.partial``, ``staticmethod``,
``classmethod``, ``property``; modules and importable objects by reference. Anything else is
refused with a reason, and stays in the cell that made it.
"""

from __future__ import annotations

import ast
import builtins
import collections
import functools
import importlib
import importlib.util
import io
import keyword
import os
import pickle
import random
import re
import sys
import types
from collections.abc import Callable, Iterable

# Code-object keys: ("cell", cell key, index in the cell's compiled code objects).
CodeKey = tuple


class Refused(Exception):
    """A value that cannot be carried into the grading kernel; the message says why."""


# ---------------------------------------------------------------------------------------------
# compiling a cell the same way on both sides


def cell_code_objects(source: str, flags: int = 0, filename: str = "<cell>") -> list[types.CodeType]:
    """Every code object nested in ``source`` (a transformed IPython cell), in a fixed order.

    Each top-level statement is compiled on its own, as IPython does, and the nested code
    objects (functions, lambdas, classes, comprehensions) are listed depth-first. Compiling is
    deterministic, so the same source and flags give the same list in the child and the kernel.
    """
    tree = ast.parse(source, mode="exec")
    out: list[types.CodeType] = []

    def walk(code: types.CodeType) -> None:
        for const in code.co_consts:
            if isinstance(const, types.CodeType):
                out.append(const)
                walk(const)

    future = flags & _FUTURE_FLAGS
    for node in tree.body:
        module = ast.Module(body=[node], type_ignores=[])
        walk(compile(module, filename, "exec", flags=future | ast.PyCF_ALLOW_TOP_LEVEL_AWAIT,
                     dont_inherit=True))
    return out


def _future_flags() -> int:
    import __future__

    flags = 0
    for name in __future__.all_feature_names:
        flags |= getattr(__future__, name).compiler_flag
    return flags


_FUTURE_FLAGS = _future_flags()


# ---------------------------------------------------------------------------------------------
# which modules count as part of the installed environment


def trusted_roots() -> tuple[str, ...]:
    """Folders whose Python files the kernel may import: the interpreter's and the environment's
    library folders and the il_course package (an editable install points at the checkout)."""
    roots = {sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix,
             os.path.dirname(os.path.dirname(os.path.abspath(__file__)))}
    out = []
    for r in roots:
        r = os.path.realpath(r)
        if r == os.path.dirname(os.path.dirname(os.path.abspath(__file__))):
            out.append(os.path.join(r, "il_course") + os.sep)  # only the package, not the checkout
        else:
            out.append(r + os.sep)
    return tuple(sorted(set(out)))


def module_is_trusted(name: str, roots: tuple[str, ...]) -> bool:
    """Whether ``name`` is (or can be) imported from the installed environment."""
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*", name):
        return False
    if name == "__main__":
        return False
    mod = sys.modules.get(name)
    origin = getattr(mod, "__file__", None) if mod is not None else None
    if mod is None:
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            return False
        if spec is None:
            return False
        origin = spec.origin
        if origin in (None, "built-in", "frozen") and spec.submodule_search_locations is None:
            return origin in ("built-in", "frozen")
        if origin is None:  # namespace package
            locations = list(spec.submodule_search_locations or [])
            return bool(locations) and all(os.path.realpath(p).startswith(roots) for p in locations)
    if origin is None:
        return name in sys.builtin_module_names or mod is not None and not hasattr(mod, "__path__") \
            and getattr(mod, "__spec__", None) is not None and mod.__spec__.origin in ("built-in", "frozen")
    return os.path.realpath(origin).startswith(roots)


# ---------------------------------------------------------------------------------------------
# child side: values -> node table

_SCALARS = (type(None), bool, int, float, str, bytes)
_LOCK_TYPES = (type(__import__("_thread").allocate_lock()), type(__import__("_thread").RLock()))
_WRAPPER_ATTRS = frozenset({"__wrapped__", "__module__", "__name__", "__qualname__", "__doc__"})
_ITERATOR_TYPES = (types.GeneratorType, types.CoroutineType, types.AsyncGeneratorType)
# what @dataclass and namedtuple write into a class (rebuilt by the kernel from the fields)
_DATACLASS_MADE = ("__init__", "__repr__", "__eq__", "__lt__", "__le__", "__gt__", "__ge__", "__hash__",
                   "__setattr__", "__delattr__", "__getstate__", "__setstate__")
_NAMEDTUPLE_MADE = ("_make", "_replace", "__repr__", "_asdict", "__getnewargs__")
_BAD_CLASS_NAMES = frozenset({"__del__", "__init_subclass__", "__set_name__", "__class__", "__dict__",
                              "__weakref__", "__bases__", "__mro__", "__base__", "__module__",
                              "__qualname__", "__slots__", "__classcell__"})


def _lookup(module: str, qualname: str):
    obj = sys.modules[module]
    for part in qualname.split(".") if qualname else ():
        obj = getattr(obj, part)
    return obj


class Encoder:
    """Turns values into a node table (child side). ``locate(code)`` names a code object by its
    key, or returns None when the code did not come from a student cell."""

    def __init__(self, locate: Callable[[types.CodeType], CodeKey | None]):
        self.locate = locate
        self.nodes: list = []
        self._memo: dict[int, int] = {}
        self._keep: list = []  # keeps encoded objects alive so their ids stay unique

    def encode(self, obj) -> int:
        key = id(obj)
        if key in self._memo:
            return self._memo[key]
        index = len(self.nodes)
        self.nodes.append(None)
        self._memo[key] = index
        self._keep.append(obj)
        self.nodes[index] = self._node(obj)
        return index

    def _ref(self, obj) -> tuple | None:
        """("ref", module, qualname) when ``obj`` is reachable by name from a module other than
        __main__, as itself."""
        if isinstance(obj, types.ModuleType):
            return ("ref", obj.__name__, "")
        module = getattr(obj, "__module__", None)
        qualname = getattr(obj, "__qualname__", None) or getattr(obj, "__name__", None)
        if isinstance(module, str) and isinstance(qualname, str) and module != "__main__" \
                and module in sys.modules and "<" not in qualname:
            try:
                if _lookup(module, qualname) is obj:
                    return ("ref", module, qualname)
            except Exception:  # noqa: BLE001 - not reachable by name
                pass
        return None

    def _node(self, obj):  # noqa: C901 - one branch per supported kind
        t = type(obj)
        if t in _SCALARS:
            return ("v", obj)
        if t is complex:
            return ("complex", obj.real, obj.imag)
        if obj is Ellipsis or obj is NotImplemented:
            return ("ref", "builtins", "Ellipsis" if obj is Ellipsis else "NotImplemented")
        if t is list:
            return ("list", [self.encode(x) for x in obj])
        if t is tuple:
            return ("tuple", [self.encode(x) for x in obj])
        if t in (set, frozenset):
            return (t.__name__, [self.encode(x) for x in obj])
        if t is dict or t is collections.OrderedDict:
            return ("dict" if t is dict else "odict", [(self.encode(k), self.encode(v)) for k, v in obj.items()])
        if t is collections.defaultdict:
            return ("ddict", self.encode(obj.default_factory),
                    [(self.encode(k), self.encode(v)) for k, v in obj.items()])
        if t is slice:
            return ("slice", self.encode(obj.start), self.encode(obj.stop), self.encode(obj.step))
        if t is range:
            return ("range", obj.start, obj.stop, obj.step)
        np = sys.modules.get("numpy")
        torch = sys.modules.get("torch")
        if np is not None:
            if t is np.ndarray or t is np.recarray:
                if obj.dtype.hasobject:
                    raise Refused("a numpy array of Python objects (dtype=object): use a numeric dtype, or a list")
                return ("ndarray", _dtype_spec(obj.dtype), list(obj.shape), np.ascontiguousarray(obj).tobytes(),
                        t is np.recarray)
            if isinstance(obj, np.ndarray):
                raise Refused(f"a {t.__module__}.{t.__qualname__} (a numpy array subclass): bind plain arrays "
                              f"(np.asarray(x); for a masked array its .data and .mask)")
            if isinstance(obj, np.generic) and t.__module__ == "numpy":
                if obj.dtype.hasobject:
                    raise Refused("a numpy scalar holding Python objects")
                return ("npscalar", _dtype_spec(obj.dtype), obj.tobytes(), t is np.record)
            if isinstance(obj, np.dtype):
                if obj.hasobject:
                    raise Refused("a numpy dtype of Python objects")
                return ("npdtype", _dtype_spec(obj))
            if t is np.random.Generator:
                bg = obj.bit_generator
                return ("npgen", type(bg).__name__, self.encode(bg.state))
            if t is np.random.RandomState:
                return ("nprs", self.encode(obj.get_state(legacy=True)))
        if torch is not None:
            if t is torch.Tensor or t is torch.nn.Parameter:
                if obj.layout is not torch.strided or obj.device.type != "cpu" or obj.is_quantized:
                    raise Refused("a tensor that is not a dense CPU tensor")
                data = obj.detach().contiguous()
                raw = data.view(torch.uint8).numpy().tobytes() if data.numel() else b""
                return ("tensor", str(data.dtype).removeprefix("torch."), list(data.shape), raw,
                        bool(obj.requires_grad), t is torch.nn.Parameter)
            if t is torch.dtype:
                return ("ref", "torch", str(obj).removeprefix("torch."))
            if t is torch.device:
                return ("tdevice", str(obj))
            if t is torch.Size:
                return ("tsize", [int(x) for x in obj])
            if t is torch.Generator:
                if obj.device.type != "cpu":
                    raise Refused("a torch.Generator that is not on the CPU")
                return ("tgen", obj.get_state().numpy().tobytes(), int(obj.initial_seed()))
        if t is random.Random:
            return ("pyrandom", self.encode(obj.getstate()))
        if t is _LOCK_TYPES[0] or t is _LOCK_TYPES[1]:
            return ("lock", t is _LOCK_TYPES[1])  # a fresh one (e.g. functools.cached_property's)
        if t is functools._lru_cache_wrapper:
            params = obj.cache_parameters()
            extra = {k: v for k, v in obj.__dict__.items() if k not in _WRAPPER_ATTRS}
            return ("lru", self.encode(obj.__wrapped__), params["maxsize"], bool(params["typed"]), self.encode(extra))
        if isinstance(obj, _ITERATOR_TYPES) or (hasattr(t, "__next__") and t.__module__ in ("builtins", "itertools")):
            raise Refused(f"a {t.__name__} (an iterator: how far it has run cannot be carried); bind a list "
                          f"(xs = list(...)), or define a function that makes the iterator and call it where "
                          f"it is needed")
        if t is functools.partial:
            return ("partial", self.encode(obj.func), self.encode(obj.args), self.encode(obj.keywords))
        if t is staticmethod or t is classmethod:
            return (t.__name__, self.encode(obj.__func__))
        if t is property:
            return ("property", self.encode(obj.fget), self.encode(obj.fset), self.encode(obj.fdel),
                    self.encode(obj.__doc__))
        if t is types.MethodType:
            return ("method", self.encode(obj.__func__), self.encode(obj.__self__))
        ref = self._ref(obj)
        if ref is not None:
            return ref
        if t is types.FunctionType:
            return self._function(obj)
        np_enum = sys.modules.get("enum")
        if np_enum is not None and isinstance(obj, np_enum.Enum) and type(t) is np_enum.EnumMeta:
            return ("enummember", self.encode(t), obj._name_)
        if t is types.BuiltinFunctionType and not isinstance(obj.__self__, types.ModuleType | type(None)):
            return ("bmethod", self.encode(obj.__self__), obj.__name__)
        if isinstance(obj, type):
            return self._class(obj)
        if isinstance(obj, types.ModuleType | types.BuiltinFunctionType):
            raise Refused(f"{obj!r} cannot be found by its name")
        return self._instance(obj)

    def _function(self, f: types.FunctionType):
        where = self.locate(f.__code__)
        if where is None:
            # a function of an installed library (e.g. the wrapper @torch.no_grad() or
            # @contextlib.contextmanager makes): the kernel takes the code from its own import
            module = f.__globals__.get("__name__")
            lib = sys.modules.get(module) if isinstance(module, str) and module != "__main__" else None
            if lib is None or getattr(lib, "__dict__", None) is not f.__globals__:
                raise Refused(f"function {f.__qualname__} was not defined in a notebook cell (made by exec, "
                              f"eval or a file); define it with def in a cell")
            where = ("lib", module, f.__code__.co_qualname, f.__code__.co_firstlineno)
        closure = [] if f.__closure__ is None else [
            self.encode(_cell_contents(c)) if _cell_filled(c) else -1 for c in f.__closure__]
        return ("function", list(where), f.__name__, f.__qualname__,
                self.encode(f.__defaults__), self.encode(f.__kwdefaults__), closure,
                self.encode(dict(f.__dict__)), self.encode(f.__doc__))

    def _generated(self, value) -> bool:
        """Whether a class attribute was made by dataclass / namedtuple / Enum rather than written
        in a cell (functions whose code no cell compiled, and wrappers of them)."""
        if type(value) in (staticmethod, classmethod):
            value = value.__func__
        if type(value) is types.FunctionType:
            return self.locate(value.__code__) is None
        return type(value) is not property

    def _try(self, value, fallback):
        """encode(value), or encode(fallback) when value cannot be carried (rolled back)."""
        mark = (len(self.nodes), dict(self._memo), len(self._keep))
        try:
            return self.encode(value)
        except (Refused, RecursionError):
            del self.nodes[mark[0]:]
            self._memo = mark[1]
            del self._keep[mark[2]:]
            return self.encode(fallback)

    def _annotations(self, annotations) -> int:
        """Annotations travel as values where they can, else as their text: they only document."""
        index = len(self.nodes)
        self.nodes.append(None)
        items = annotations.items() if type(annotations) is dict else ()
        self.nodes[index] = ("dict", [(self.encode(k), self._try(v, _annotation_text(v)))
                                      for k, v in items if type(k) is str])
        return index

    def _class(self, cls: type):
        bad = _BAD_CLASS_NAMES.intersection(cls.__dict__) - {"__module__", "__qualname__", "__dict__",
                                                             "__weakref__", "__slots__"}
        if bad:
            raise Refused(f"class {cls.__qualname__} defines {', '.join(sorted(bad))}")
        skip: set[str] = set()
        kind = None  # how the kernel makes the class: None (empty, then filled) or a recipe
        enum = sys.modules.get("enum")
        if "__dataclass_fields__" in cls.__dict__:
            kind, skip = self._dataclass(cls)
        elif enum is not None and type(cls) is enum.EnumMeta:
            kind, skip = self._enum(cls)
        elif cls.__bases__ == (tuple,) and type(cls.__dict__.get("_fields")) is tuple and "_make" in cls.__dict__:
            kind, skip = self._namedtuple(cls)
        elif type(cls) is not type and type(cls).__module__ == "abc":
            skip = {"_abc_impl"}  # ABCMeta makes its own
        attrs = []
        for name, value in cls.__dict__.items():
            if name in _BAD_CLASS_NAMES or name in skip:
                continue
            attrs.append((name, self._annotations(value) if name == "__annotations__" else self.encode(value)))
        slots = cls.__dict__.get("__slots__")
        slots = [slots] if isinstance(slots, str) else list(slots) if slots is not None else None
        return ("class", cls.__name__, cls.__qualname__, [self.encode(b) for b in cls.__bases__],
                self.encode(type(cls)), attrs, slots, kind)

    def _dataclass(self, cls: type):
        import dataclasses

        if "__slots__" in cls.__dict__:
            raise Refused(f"dataclass {cls.__qualname__} has slots=True; write @dataclass without slots=True")
        params = cls.__dict__["__dataclass_params__"]
        fields = []
        for f in cls.__dict__["__dataclass_fields__"].values():
            kind = {dataclasses._FIELD: "field", dataclasses._FIELD_CLASSVAR: "classvar",
                    dataclasses._FIELD_INITVAR: "initvar"}[f._field_type]
            ftype = f.type.type if kind == "initvar" and isinstance(f.type, dataclasses.InitVar) else f.type
            fields.append((f.name, kind, self._try(ftype, _annotation_text(ftype)),
                           -1 if f.default is dataclasses.MISSING else self.encode(f.default),
                           -1 if f.default_factory is dataclasses.MISSING else self.encode(f.default_factory),
                           bool(f.init), bool(f.repr), self.encode(f.hash), bool(f.compare),
                           self.encode(dict(f.metadata)), None if f.kw_only is dataclasses.MISSING else bool(f.kw_only)))
        flags = {k: bool(getattr(params, k)) for k in ("init", "repr", "eq", "order", "unsafe_hash", "frozen")}
        flags["match_args"] = "__match_args__" in cls.__dict__
        skip = {"__dataclass_fields__", "__dataclass_params__", "__match_args__"}
        skip |= {name for name in _DATACLASS_MADE if name in cls.__dict__ and cls.__dict__[name] is not None
                 and self._generated(cls.__dict__[name])}
        return ("dataclass", flags, fields), skip

    def _enum(self, cls: type):
        enum = sys.modules["enum"]
        for b in cls.__bases__:
            if self._ref(b) is None:
                raise Refused(f"enum {cls.__qualname__} derives from {b.__qualname__}, defined in a cell: derive "
                              f"it from enum.Enum, IntEnum, StrEnum, Flag or IntFlag (and at most one data type)")
        for special in ("__new__", "__new_member__", "__init__"):
            if special in cls.__dict__ and not self._generated(cls.__dict__[special]):
                raise Refused(f"enum {cls.__qualname__} defines {special}: give its members plain values "
                              f"(a tuple if need be) and compute the rest in methods or properties")
        members = [(name, self.encode(member._value_)) for name, member in cls._member_map_.items()]
        skip = set(cls._member_map_) | {"_generate_next_value_", "__new__"}
        for name, value in cls.__dict__.items():  # enum's own bookkeeping: the kernel's EnumMeta remakes it
            if name.startswith("_") and name not in ("__doc__", "__annotations__") and self._generated(value):
                skip.add(name)
            elif isinstance(value, (enum.property, types.DynamicClassAttribute)) or name == "_new_member_":
                skip.add(name)
        return ("enum", members), skip

    def _namedtuple(self, cls: type):
        fields = list(cls.__dict__["_fields"])
        defaults = cls.__dict__.get("_field_defaults", {})
        skip = set(fields) | {"_fields", "_field_defaults", "__match_args__", "__slots__", "__new__"}
        skip |= {name for name in _NAMEDTUPLE_MADE if name in cls.__dict__ and self._generated(cls.__dict__[name])}
        return ("namedtuple", fields, self.encode(tuple(defaults[f] for f in fields if f in defaults))), skip

    def _instance(self, obj):
        cls = type(obj)
        if isinstance(obj, tuple) and type(cls.__dict__.get("_fields")) is tuple or \
                isinstance(obj, tuple) and any(type(k.__dict__.get("_fields")) is tuple for k in cls.__mro__):
            state = obj.__dict__ if hasattr(obj, "__dict__") else {}
            return ("tupleobj", self.encode(cls), [self.encode(x) for x in obj], self.encode(dict(state)))
        try:
            state = object.__getattribute__(obj, "__dict__")
        except AttributeError:
            raise Refused(f"a {cls.__module__}.{cls.__qualname__} object (no __dict__)") from None
        if type(state) is not dict:
            raise Refused(f"a {cls.__qualname__} object with an unusual __dict__")
        slots = {}
        for klass in cls.__mro__:
            for name in (klass.__dict__.get("__slots__") or ()):
                if isinstance(name, str) and name not in ("__dict__", "__weakref__"):
                    try:
                        slots[name] = object.__getattribute__(obj, name)
                    except AttributeError:
                        pass
        return ("object", self.encode(cls), self.encode(dict(state)), self.encode(slots))


def _annotation_text(value) -> str:
    """The text of an annotation the kernel cannot rebuild (only for reading)."""
    if isinstance(value, str):
        return value
    try:
        return value.__qualname__ if isinstance(value, type) else repr(value)
    except Exception:  # noqa: BLE001 - a student's object may fail in any way
        return "?"


def _dtype_spec(dtype):
    """A numpy dtype as plain data: its string, or for a structured or sub-array dtype a tuple."""
    if dtype.fields is not None:
        if any(len(v) > 2 for v in dtype.fields.values()):
            raise Refused("a structured numpy dtype with field titles")
        return ("struct", [(name, _dtype_spec(dtype.fields[name][0]), int(dtype.fields[name][1]))
                           for name in dtype.names], int(dtype.itemsize), bool(dtype.isalignedstruct))
    if dtype.subdtype is not None:
        return ("sub", _dtype_spec(dtype.subdtype[0]), [int(n) for n in dtype.subdtype[1]])
    return dtype.str


def _cell_filled(cell) -> bool:
    try:
        cell.cell_contents  # noqa: B018
    except ValueError:
        return False
    return True


def _cell_contents(cell):
    return cell.cell_contents


def encode_bindings(values: dict, locate) -> tuple[bytes, dict[int, str] | dict, dict[str, str]]:
    """Encode {name: value}; returns (payload, refused {name: reason}). A name whose value cannot
    be encoded is refused on its own: the others still travel."""
    encoder = Encoder(locate)
    names: dict[str, int] = {}
    refused: dict[str, str] = {}
    for name, value in values.items():
        mark = (len(encoder.nodes), dict(encoder._memo), len(encoder._keep))
        try:
            names[name] = encoder.encode(value)
        except (Refused, RecursionError) as exc:
            # roll back what this name added, so the table holds no half-encoded value
            del encoder.nodes[mark[0]:]
            encoder._memo = mark[1]
            del encoder._keep[mark[2]:]
            refused[name] = str(exc) if isinstance(exc, Refused) else "nested too deeply"
        except Exception as exc:  # noqa: BLE001 - a student's object may fail in any way
            del encoder.nodes[mark[0]:]
            encoder._memo = mark[1]
            del encoder._keep[mark[2]:]
            refused[name] = f"could not be read ({type(exc).__name__}: {exc})"
    payload = pickle.dumps({"nodes": encoder.nodes, "names": names}, protocol=4)
    return payload, refused


# ---------------------------------------------------------------------------------------------
# kernel side: node table -> values


class _NoGlobals(pickle.Unpickler):
    def find_class(self, module, name):  # noqa: ARG002 - every lookup is refused
        raise pickle.UnpicklingError("the table may hold only built-in scalars and containers")

    def persistent_load(self, pid):  # noqa: ARG002
        raise pickle.UnpicklingError("no persistent ids")


def load_plain(payload: bytes):
    """Unpickle ``payload`` allowing nothing but built-in containers and scalars (no code runs)."""
    return _NoGlobals(io.BytesIO(payload)).load()


def load_table(payload: bytes) -> dict:
    """Read a node table: only built-in containers and scalars can come out of it."""
    table = load_plain(payload)
    if type(table) is not dict or type(table.get("nodes")) is not list or type(table.get("names")) is not dict:
        raise Refused("malformed table")
    return table


_HASHABLE = (type(None), bool, int, float, complex, str, bytes, type, types.FunctionType, types.ModuleType,
             types.BuiltinFunctionType)

_TORCH_DTYPES = ("float16", "bfloat16", "float32", "float64", "complex64", "complex128", "uint8", "int8",
                 "int16", "int32", "int64", "bool")
_NP_DTYPE = re.compile(r"[<>|=]?([biufcSUV]\d+|[mM]8(\[[0-9]*[a-zA-Z]+\])?|\?|b1)")
_BITGENS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")


def _build_dtype(spec, depth: int = 0):
    """The numpy dtype a spec from :func:`_dtype_spec` names; only plain data is read."""
    import numpy as np

    if depth > 32:
        raise Refused("dtype nested too deeply")
    if type(spec) is str:
        if not _NP_DTYPE.fullmatch(spec):
            raise Refused("bad dtype")
        return np.dtype(spec)
    if type(spec) is tuple and len(spec) == 3 and spec[0] == "sub":
        return np.dtype((_build_dtype(spec[1], depth + 1), tuple(_ints(spec[2]))))
    if type(spec) is tuple and len(spec) == 4 and spec[0] == "struct" and type(spec[1]) is list \
            and type(spec[2]) is int and type(spec[3]) is bool:
        fields = spec[1]
        if not all(type(f) is tuple and len(f) == 3 and type(f[0]) is str and type(f[2]) is int for f in fields):
            raise Refused("bad structured dtype")
        return np.dtype({"names": [f[0] for f in fields], "formats": [_build_dtype(f[1], depth + 1) for f in fields],
                         "offsets": [f[2] for f in fields], "itemsize": spec[2]}, align=spec[3])
    raise Refused("bad dtype")


def _plain(value, what: str, depth: int = 0):
    """``value`` if it is built only of built-in scalars, containers and numeric numpy arrays (so
    that library code reading it runs none of the student's); else Refused."""
    if depth > 64:
        raise Refused(f"bad {what}")
    t = type(value)
    if t in _SCALARS or t is complex:
        return value
    if t in (list, tuple, set, frozenset):
        for x in value:
            _plain(x, what, depth + 1)
        return value
    if t is dict:
        for k, v in value.items():
            _plain(k, what, depth + 1)
            _plain(v, what, depth + 1)
        return value
    np = sys.modules.get("numpy")
    if np is not None and (t is np.ndarray or t.__module__ == "numpy" and issubclass(t, np.generic)):
        return value
    raise Refused(f"bad {what}")


class _Marker:
    """Stands for a student's default, factory or class-variable value while dataclasses
    generates a class's methods (a marker is hashable, immutable and callable, as a factory is)."""

    __slots__ = ("__weakref__",)

    def __call__(self):
        raise RuntimeError("a dataclass field's default factory was not restored")


def _post_init_stand_in(self, *args):
    """Makes dataclasses' generated __init__ call the class's __post_init__ (looked up on the object)."""


def _student_made(value) -> bool:
    """Whether ``value``'s class (or a base of it) was written in a notebook cell: then looking up
    its attributes, comparing or hashing it could run the student's code. Reads only the classes'
    own dictionaries."""
    return any(k.__dict__.get("__module__") == "__main__" for k in type(value).__mro__)


def _is_class(value) -> bool:
    """isinstance(value, type) without looking anything up on ``value`` (isinstance reads
    ``value.__class__``, which a student's __getattribute__ answers)."""
    return issubclass(type(value), type)


class Decoder:
    """Rebuilds values from an untrusted node table (kernel side).

    ``code_for(key)`` returns the kernel's own code object for a key the child named (or raises
    Refused); ``globals_`` is the namespace the student's functions will see; ``roots`` the
    folders trusted modules come from.
    """

    def __init__(self, table: dict, code_for: Callable[[list], types.CodeType], globals_: dict,
                 roots: tuple[str, ...]):
        self.nodes = table["nodes"]
        self.code_for = code_for
        self.globals = globals_
        self.roots = roots
        self.built: dict[int, object] = {}
        self._building: set[int] = set()

    def get(self, index):
        if type(index) is not int or not 0 <= index < len(self.nodes):
            raise Refused("bad node reference")
        if index in self.built:
            return self.built[index]
        if index in self._building:
            raise Refused("a value that contains itself through an immutable container")
        node = self.nodes[index]
        if type(node) is not tuple or not node or type(node[0]) is not str:
            raise Refused("bad node")
        self._building.add(index)
        try:
            method = getattr(self, "_n_" + node[0], None)
            if method is None:
                raise Refused(f"unknown node kind {node[0]!r}")
            return method(index, *node[1:])
        except TypeError as exc:
            raise Refused(f"malformed {node[0]} node ({exc})") from None
        finally:
            self._building.discard(index)

    def _done(self, index, value):
        self.built[index] = value
        return value

    # scalars and containers
    def _n_v(self, i, value):
        if type(value) not in _SCALARS:
            raise Refused("bad scalar")
        return self._done(i, value)

    def _n_complex(self, i, real, imag):
        return self._done(i, complex(float(real), float(imag)))

    def _n_list(self, i, items):
        out = self._done(i, [])
        out.extend(self.get(x) for x in _ints(items))
        return out

    def _n_tuple(self, i, items):
        return self._done(i, tuple(self.get(x) for x in _ints(items)))

    def _key(self, index):
        value = self.get(index)
        if not _hashable(value):
            raise Refused(f"a dict key or set element of type {type(value).__name__}")
        return value

    def _n_set(self, i, items):
        out = self._done(i, set())
        out.update(self._key(x) for x in _ints(items))
        return out

    def _n_frozenset(self, i, items):
        return self._done(i, frozenset(self._key(x) for x in _ints(items)))

    def _fill(self, d, pairs):
        for pair in pairs:
            if type(pair) is not tuple or len(pair) != 2:
                raise Refused("bad dict item")
            d[self._key(pair[0])] = self.get(pair[1])
        return d

    def _n_dict(self, i, pairs):
        return self._fill(self._done(i, {}), pairs)

    def _n_odict(self, i, pairs):
        return self._fill(self._done(i, collections.OrderedDict()), pairs)

    def _n_ddict(self, i, factory, pairs):
        out = self._done(i, collections.defaultdict())
        f = self.get(factory)
        if f is not None and not callable(f):
            raise Refused("defaultdict factory is not callable")
        out.default_factory = f
        return self._fill(out, pairs)

    def _n_slice(self, i, start, stop, step):
        return self._done(i, slice(self.get(start), self.get(stop), self.get(step)))

    def _n_range(self, i, start, stop, step):
        return self._done(i, range(int(start), int(stop), int(step)))

    # references to the installed environment
    def _n_ref(self, i, module, qualname):
        if type(module) is not str or type(qualname) is not str:
            raise Refused("bad reference")
        if not module_is_trusted(module, self.roots):
            raise Refused(f"module {module!r} is not part of the installed environment")
        obj = importlib.import_module(module)
        for part in qualname.split(".") if qualname else ():
            if not part.isidentifier():
                raise Refused("bad reference")
            obj = getattr(obj, part)
        return self._done(i, obj)

    # numpy and torch
    def _n_ndarray(self, i, dtype, shape, data, record=False):
        import numpy as np

        if type(data) is not bytes:
            raise Refused("bad array")
        shape = tuple(_ints(shape))
        arr = np.frombuffer(data, dtype=_build_dtype(dtype)).reshape(shape).copy()
        return self._done(i, arr.view(np.recarray) if record is True else arr)

    def _n_npscalar(self, i, dtype, data, record=False):
        import numpy as np

        if type(data) is not bytes:
            raise Refused("bad numpy scalar")
        arr = np.frombuffer(data, dtype=_build_dtype(dtype))
        return self._done(i, (arr.view(np.recarray) if record is True else arr)[0])

    def _n_npdtype(self, i, dtype):
        return self._done(i, _build_dtype(dtype))

    def _n_npgen(self, i, name, state):
        import numpy as np

        if name not in _BITGENS:
            raise Refused("unknown bit generator")
        bg = getattr(np.random, name)()
        bg.state = _plain(self.get(state), "generator state")
        return self._done(i, np.random.Generator(bg))

    def _n_nprs(self, i, state):
        import numpy as np

        rs = np.random.RandomState()
        rs.set_state(_plain(self.get(state), "RandomState state"))
        return self._done(i, rs)

    def _n_tensor(self, i, dtype, shape, data, requires_grad, parameter):
        import torch

        if dtype not in _TORCH_DTYPES or type(data) is not bytes:
            raise Refused("bad tensor")
        shape = tuple(_ints(shape))
        dt = getattr(torch, dtype)
        if data:
            flat = torch.frombuffer(bytearray(data), dtype=torch.uint8).view(dt)
        else:
            flat = torch.empty(0, dtype=dt)
        t = flat.reshape(shape).clone()
        if parameter:
            t = torch.nn.Parameter(t, requires_grad=bool(requires_grad))
        elif requires_grad:
            t.requires_grad_(True)
        return self._done(i, t)

    def _n_tdevice(self, i, name):
        import torch

        if name != "cpu":
            raise Refused("only CPU devices")
        return self._done(i, torch.device(name))

    def _n_tsize(self, i, items):
        import torch

        return self._done(i, torch.Size(_ints(items)))

    def _n_tgen(self, i, state, seed):
        import torch

        if type(state) is not bytes or type(seed) is not int:
            raise Refused("bad generator state")
        g = torch.Generator()
        g.manual_seed(seed)  # initial_seed() as in the cell; set_state below sets where it is now
        g.set_state(torch.frombuffer(bytearray(state), dtype=torch.uint8).clone())
        return self._done(i, g)

    def _n_pyrandom(self, i, state):
        r = random.Random()
        r.setstate(_plain(self.get(state), "random.Random state"))
        return self._done(i, r)

    def _n_lock(self, i, reentrant):
        import threading

        return self._done(i, threading.RLock() if reentrant is True else threading.Lock())

    def _n_lru(self, i, func, maxsize, typed, extra):
        f = self.get(func)
        if type(f) is not types.FunctionType or (maxsize is not None and type(maxsize) is not int) \
                or type(typed) is not bool:
            raise Refused("bad lru_cache")
        wrapper = functools.lru_cache(maxsize=maxsize, typed=typed)(f)  # an empty cache: same results
        attrs = self.get(extra)
        if type(attrs) is not dict or not all(type(k) is str for k in attrs):
            raise Refused("bad lru_cache attributes")
        wrapper.__dict__.update(attrs)
        return self._done(i, wrapper)

    def _n_enummember(self, i, cls_ref, name):
        cls = self.get(cls_ref)
        import enum

        if type(cls) is not enum.EnumMeta or type(name) is not str:
            raise Refused("bad enum member")
        members = cls.__dict__.get("_member_map_")
        if type(members) is not dict or name not in members:
            raise Refused(f"enum {cls.__qualname__} has no member {name!r}")
        return self._done(i, members[name])

    # functions, classes, objects
    def _n_function(self, i, where, name, qualname, defaults, kwdefaults, closure, fdict, doc):
        if type(where) is list and len(where) == 4 and where[0] == "lib":
            code, globals_ = self._library_code(*where[1:])
        else:
            code, globals_ = self.code_for(where), self.globals
        if type(name) is not str or type(qualname) is not str or type(closure) is not list:
            raise Refused("bad function")
        if len(closure) != len(code.co_freevars):
            raise Refused("closure does not match the code")
        cells = tuple(types.CellType() for _ in closure)
        f = self._done(i, types.FunctionType(code, globals_, name, None, cells or None))
        for c, ref in zip(cells, closure):
            if ref != -1:
                c.cell_contents = self.get(ref)
        d = self.get(defaults)
        if d is not None and type(d) is not tuple:
            raise Refused("bad defaults")
        f.__defaults__ = d
        kw = self.get(kwdefaults)
        if kw is not None and (type(kw) is not dict or not all(type(k) is str for k in kw)):
            raise Refused("bad keyword defaults")
        f.__kwdefaults__ = kw
        attrs = self.get(fdict)
        if type(attrs) is not dict or not all(type(k) is str for k in attrs):
            raise Refused("bad function attributes")
        f.__dict__.update(attrs)
        f.__qualname__ = qualname
        f.__module__ = "__main__"
        doc = self.get(doc)
        f.__doc__ = doc if type(doc) is str else None
        return f

    def _library_code(self, module, qualname, firstline):
        """The code object of a function nested in a trusted module (as the kernel imported it),
        and that module's globals: a wrapper such as @torch.no_grad() makes runs library code."""
        if type(module) is not str or type(qualname) is not str or type(firstline) is not int:
            raise Refused("bad library function")
        if not module_is_trusted(module, self.roots):
            raise Refused(f"module {module!r} is not part of the installed environment")
        mod = importlib.import_module(module)
        for code in _module_codes(mod):
            if code.co_qualname == qualname and code.co_firstlineno == firstline:
                return code, mod.__dict__
        raise Refused(f"function {qualname} is not in {module} as installed here")

    def _n_class(self, i, name, qualname, bases, meta, attrs, slots, kind=None):
        import abc
        import enum

        if type(name) is not str or not name.isidentifier() or type(qualname) is not str:
            raise Refused("bad class")
        base_objs = tuple(self.get(b) for b in _ints(bases))
        if not all(_is_class(b) for b in base_objs):
            raise Refused("a base that is not a class")
        for b in base_objs:
            for klass in b.__mro__:
                if klass.__dict__.get("__module__") == "__main__" and \
                        ("__init_subclass__" in klass.__dict__ or "__del__" in klass.__dict__):
                    raise Refused(f"base class {klass.__qualname__} defines __init_subclass__ or __del__")
                if "__del__" in klass.__dict__:
                    raise Refused(f"class {qualname} would inherit __del__")
        metaclass = self.get(meta)
        if type(attrs) is not list:
            raise Refused("bad class attributes")
        recipe = kind[0] if type(kind) is tuple and kind and kind[0] in ("dataclass", "enum", "namedtuple") else None
        if kind is not None and recipe is None:
            raise Refused("bad class recipe")
        if recipe == "namedtuple":
            cls = self._make_namedtuple(name, qualname, base_objs, metaclass, *kind[1:])
        elif recipe == "enum":
            cls = self._make_enum(name, qualname, base_objs, metaclass, *kind[1:])
        else:
            if not (metaclass is type or metaclass is abc.ABCMeta):
                raise Refused(f"class {qualname} has a metaclass other than type or ABCMeta")
            if metaclass is abc.ABCMeta:
                self._check_abstract(base_objs, qualname)
            namespace = {"__module__": "__main__", "__qualname__": qualname}
            if slots is not None:
                if type(slots) is not list or not all(type(s) is str and s.isidentifier() for s in slots):
                    raise Refused("bad __slots__")
                namespace["__slots__"] = tuple(slots)
            cls = metaclass(name, base_objs or (object,), namespace)
            if not (type(cls) is type or type(cls) is abc.ABCMeta):
                raise Refused("unexpected metaclass")
        self._done(i, cls)
        members = cls.__dict__.get("_member_map_") if type(cls) is enum.EnumMeta else {}
        for item in attrs:
            if type(item) is not tuple or len(item) != 2 or type(item[0]) is not str:
                raise Refused("bad class attribute")
            attr, ref = item
            if attr in _BAD_CLASS_NAMES or (slots is not None and attr in slots) or attr in members:
                raise Refused(f"class {qualname} sets {attr}")
            value = self.get(ref)
            if attr == "__abstractmethods__" and (type(value) is not frozenset or
                                                  not all(type(x) is str for x in value)):
                raise Refused("bad __abstractmethods__")
            type.__setattr__(cls, attr, value)
        if recipe == "dataclass":
            self._dataclass_methods(cls, *kind[1:])
        return cls

    def _check_abstract(self, bases, qualname):
        """ABCMeta looks up each abstract name of the bases on the new class, and whether the value
        is abstract: refuse when that would reach an object of the student's classes."""
        for b in bases:
            names = b.__dict__.get("__abstractmethods__", frozenset())
            if type(names) is not frozenset:
                continue
            for name in names:
                for klass in b.__mro__:
                    if type(name) is str and name in klass.__dict__:
                        if _student_made(klass.__dict__[name]):
                            raise Refused(f"class {qualname}: abstract {name} is an object of a class of a cell")
                        break

    def _make_namedtuple(self, name, qualname, bases, metaclass, fields, defaults):
        if bases != (tuple,) or metaclass is not type or type(fields) is not list or not all(
                type(f) is str and f.isidentifier() and not keyword.iskeyword(f) and not f.startswith("_")
                for f in fields) or keyword.iskeyword(name):
            raise Refused(f"bad namedtuple {qualname}")
        d = self.get(defaults)
        if type(d) is not tuple or len(d) > len(fields):
            raise Refused("bad namedtuple defaults")
        cls = collections.namedtuple(name, fields, defaults=d, module="__main__")
        cls.__qualname__ = qualname
        return cls

    def _make_enum(self, name, qualname, bases, metaclass, members):
        import enum

        if metaclass is not enum.EnumMeta or not bases or type(members) is not list:
            raise Refused(f"bad enum {qualname}")
        for b in bases:
            if any(k.__dict__.get("__module__") == "__main__" for k in b.__mro__):
                raise Refused(f"enum {qualname} derives from a class of a cell")
        enum_bases = [b for b in bases if type(b) is enum.EnumMeta]
        mixins = [b for b in bases if type(b) is not enum.EnumMeta]
        if len(enum_bases) != 1 or bases[-1] is not enum_bases[0] or len(mixins) > 1:
            raise Refused(f"enum {qualname}: derive it from one enum class (and at most one data type) only")
        names = []
        for item in members:
            if type(item) is not tuple or len(item) != 2 or type(item[0]) is not str or \
                    not item[0].isidentifier() or item[0].startswith("_"):
                raise Refused(f"bad member of enum {qualname}")
            names.append((item[0], _plain(self.get(item[1]), f"value of {qualname}.{item[0]}")))
        cls = enum_bases[0](name, names, module="__main__", qualname=qualname,
                            type=mixins[0] if mixins else None)
        if type(cls) is not enum.EnumMeta:
            raise Refused("unexpected enum")
        return cls

    def _dataclass_methods(self, cls, flags, fields):
        """Add what @dataclass generates to ``cls``: generated by dataclasses itself on a stand-in
        class that holds none of the student's values (only markers), then moved over with the
        markers replaced by the real defaults, factories and types. No student code runs."""
        import dataclasses
        import typing

        names = ("init", "repr", "eq", "order", "unsafe_hash", "frozen", "match_args")
        if type(flags) is not dict or set(flags) != set(names) or not all(type(v) is bool for v in flags.values()):
            raise Refused("bad dataclass parameters")
        if type(fields) is not list:
            raise Refused("bad dataclass fields")
        markers: dict[int, object] = {}  # id(marker) -> the real value
        annotations, real_types, namespace, metadata = {}, {}, {}, {}
        for item in fields:
            if type(item) is not tuple or len(item) != 11:
                raise Refused("bad dataclass field")
            fname, fkind, ftype, default, factory, init, rep, hash_, compare, meta, kw_only = item
            if type(fname) is not str or not fname.isidentifier() or keyword.iskeyword(fname) or \
                    fkind not in ("field", "classvar", "initvar") or not all(type(x) is bool for x in (init, rep, compare)) \
                    or kw_only not in (None, True, False) or fname in namespace:
                raise Refused(f"bad field of dataclass {cls.__qualname__}")
            real_types[fname] = self.get(ftype)
            h, m = self.get(hash_), self.get(meta)
            if not (h is None or h is True or h is False) or type(m) is not dict:
                raise Refused(f"bad field of dataclass {cls.__qualname__}")
            metadata[fname] = m
            if fkind == "classvar":
                annotations[fname] = typing.ClassVar
                if default != -1:
                    namespace[fname] = _Marker()
                continue
            annotations[fname] = dataclasses.InitVar[object] if fkind == "initvar" else object
            options = {}
            if default != -1:
                options["default"] = marker = _Marker()
                markers[id(marker)] = self.get(default)
            if factory != -1:
                options["default_factory"] = marker = _Marker()
                markers[id(marker)] = self.get(factory)
            namespace[fname] = dataclasses.field(init=init, repr=rep, hash=h, compare=compare,
                                                 kw_only=dataclasses.MISSING if kw_only is None else kw_only,
                                                 **options)
        namespace.update({"__module__": "il_course.transfer:stand-in", "__qualname__": cls.__qualname__,
                          "__annotations__": annotations})
        if any("__post_init__" in k.__dict__ for k in cls.__mro__):
            namespace["__post_init__"] = _post_init_stand_in
        try:
            stand_in = dataclasses.dataclass(type(cls.__name__, (), namespace), **flags)
        except (TypeError, ValueError) as exc:
            raise Refused(f"dataclass {cls.__qualname__}: {exc}") from None

        def real(value):
            return markers.get(id(value), value) if type(value) is _Marker else cls if value is stand_in else value

        def patch(f, depth=0):
            if type(f) is not types.FunctionType or depth > 2:
                return f
            for cell in f.__closure__ or ():
                if _cell_filled(cell):
                    contents = cell.cell_contents
                    cell.cell_contents = real(contents) if type(contents) is _Marker or contents is stand_in \
                        else patch(contents, depth + 1)
            if f.__defaults__:
                f.__defaults__ = tuple(real(d) for d in f.__defaults__)
            if f.__kwdefaults__:
                f.__kwdefaults__ = {k: real(v) for k, v in f.__kwdefaults__.items()}
            f.__module__ = "__main__"
            return f

        for f in stand_in.__dict__["__dataclass_fields__"].values():
            f.type = dataclasses.InitVar(real_types[f.name]) if f._field_type is dataclasses._FIELD_INITVAR \
                else real_types[f.name]
            f.default, f.default_factory = real(f.default), real(f.default_factory)
            f.metadata = types.MappingProxyType(metadata[f.name])
        init = stand_in.__dict__.get("__init__")
        if type(init) is types.FunctionType:
            init.__annotations__ = {k: real_types[k] for k in init.__annotations__ if k in real_types} | {"return": None}
        for attr in _DATACLASS_MADE + ("__match_args__", "__dataclass_fields__", "__dataclass_params__"):
            if attr in stand_in.__dict__ and attr not in cls.__dict__:
                type.__setattr__(cls, attr, patch(stand_in.__dict__[attr]))

    def _n_object(self, i, cls_ref, state_ref, slots_ref):
        cls = self.get(cls_ref)
        if not _is_class(cls):
            raise Refused("an object whose class is not a class")
        if any("__del__" in klass.__dict__ for klass in cls.__mro__):
            raise Refused(f"{cls.__qualname__} objects define __del__")
        try:
            obj = object.__new__(cls)
        except TypeError:
            raise Refused(f"a {cls.__module__}.{cls.__qualname__} object cannot be rebuilt here") from None
        self._done(i, obj)
        state = self.get(state_ref)
        if type(state) is not dict or not all(type(k) is str for k in state):
            raise Refused("bad object state")
        if state:
            try:
                d = object.__getattribute__(obj, "__dict__")
            except AttributeError:
                raise Refused(f"{cls.__qualname__} objects have no __dict__") from None
            d.update(state)
        slots = self.get(slots_ref)
        if type(slots) is not dict:
            raise Refused("bad slots")
        for name, value in slots.items():
            descr = None
            for klass in cls.__mro__:
                if name in klass.__dict__:
                    descr = klass.__dict__[name]
                    break
            if type(descr) is not types.MemberDescriptorType:
                raise Refused(f"slot {name!r} is not a slot")
            descr.__set__(obj, value)
        return obj

    def _n_method(self, i, func, self_ref):
        f = self.get(func)
        if not callable(f):
            raise Refused("a method of something not callable")
        return self._done(i, types.MethodType(f, self.get(self_ref)))

    def _n_bmethod(self, i, self_ref, name):
        owner = self.get(self_ref)
        if type(name) is not str or not name.isidentifier() or name.startswith("_"):
            raise Refused("bad method name")
        if _student_made(owner):
            raise Refused("a built-in method of a student object")
        return self._done(i, getattr(owner, name))

    def _n_partial(self, i, func, args, kwargs):
        f, a, kw = self.get(func), self.get(args), self.get(kwargs)
        if not callable(f) or type(a) is not tuple or type(kw) is not dict or not all(type(k) is str for k in kw):
            raise Refused("bad partial")
        return self._done(i, functools.partial(f, *a, **kw))

    def _n_staticmethod(self, i, func):
        return self._done(i, staticmethod(self._wrappable(func)))

    def _n_classmethod(self, i, func):
        return self._done(i, classmethod(self._wrappable(func)))

    def _wrappable(self, ref):
        """A callable that staticmethod, classmethod and property may read attributes of (its
        __doc__, __isabstractmethod__, ...): not an object of the student's classes."""
        f = self.get(ref)
        if f is not None and (_student_made(f) or not callable(f)):
            raise Refused("a method that is an object of a class of a cell: define it with def")
        return f

    def _n_tupleobj(self, i, cls_ref, items, state_ref):
        cls = self.get(cls_ref)
        if not _is_class(cls) or not issubclass(cls, tuple) or not any(
                type(k.__dict__.get("_fields")) is tuple for k in cls.__mro__):
            raise Refused("bad named tuple")
        obj = self._done(i, tuple.__new__(cls, [self.get(x) for x in _ints(items)]))
        state = self.get(state_ref)
        if type(state) is not dict or not all(type(k) is str for k in state):
            raise Refused("bad object state")
        if state:
            try:
                object.__getattribute__(obj, "__dict__").update(state)
            except AttributeError:
                raise Refused(f"{cls.__qualname__} objects have no __dict__") from None
        return obj

    def _n_property(self, i, fget, fset, fdel, doc):
        parts = [self._wrappable(x) for x in (fget, fset, fdel)]
        d = self.get(doc)
        return self._done(i, property(*parts, d if type(d) is str else None))


_CODES: dict[str, list[types.CodeType]] = {}


def _module_codes(mod: types.ModuleType) -> list[types.CodeType]:
    """Every code object defined in ``mod``'s own file: its functions', its classes' methods' and
    whatever they nest (reads the module's and classes' dictionaries only)."""
    name = mod.__name__
    if name in _CODES:
        return _CODES[name]
    filename = getattr(mod, "__file__", None)
    out: list[types.CodeType] = []
    seen: set[int] = set()

    def walk_code(code):
        if id(code) in seen or code.co_filename != filename:
            return
        seen.add(id(code))
        out.append(code)
        for const in code.co_consts:
            if type(const) is types.CodeType:
                walk_code(const)

    def walk(namespace, depth):
        for value in list(namespace.values()):
            if type(value) in (staticmethod, classmethod):
                value = value.__func__
            if type(value) is property:
                for part in (value.fget, value.fset, value.fdel):
                    if type(part) is types.FunctionType:
                        walk_code(part.__code__)
            elif type(value) is types.FunctionType:
                walk_code(value.__code__)
            elif issubclass(type(value), type) and depth < 4 and value.__dict__.get("__module__") == name:
                walk(value.__dict__, depth + 1)

    walk(mod.__dict__, 0)
    _CODES[name] = out
    return out


def _ints(items) -> Iterable[int]:
    if type(items) is not list or not all(type(x) is int for x in items):
        raise Refused("bad list of references")
    return items


def _hashable(value) -> bool:
    """True when hashing ``value`` runs no student code: built-in scalars, tuples and frozensets
    of such, classes, functions, modules, numpy scalars, torch dtypes and enum members. Looks
    nothing up on ``value`` itself (isinstance would read its __class__)."""
    t = type(value)
    if t in (tuple, frozenset):
        return all(_hashable(v) for v in value)
    if issubclass(t, type):
        return t is type or t.__module__ in ("abc", "enum")
    if t in _HASHABLE:
        return True
    np = sys.modules.get("numpy")
    if np is not None and issubclass(t, np.generic) and t.__module__ == "numpy":
        return True
    enum = sys.modules.get("enum")
    if enum is not None and type(t) is enum.EnumMeta and not any(
            "__hash__" in k.__dict__ for k in t.__mro__ if k.__dict__.get("__module__") == "__main__"):
        return True  # Enum.__hash__: the member's name
    torch = sys.modules.get("torch")
    return torch is not None and t is torch.dtype


def decode_bindings(payload: bytes, code_for, globals_: dict, roots: tuple[str, ...]
                    ) -> tuple[dict, dict[str, str]]:
    """{name: value} from ``payload``, and {name: reason} for the names that could not be rebuilt."""
    table = load_table(payload)
    decoder = Decoder(table, code_for, globals_, roots)
    out, refused = {}, {}
    for name, index in table["names"].items():
        if type(name) is not str:
            continue
        try:
            out[name] = decoder.get(index)
        except Refused as exc:
            refused[name] = str(exc)
        except RecursionError:
            refused[name] = "nested too deeply"
        except Exception as exc:  # noqa: BLE001 - a crafted table may fail in any way; refuse it
            refused[name] = f"could not be rebuilt ({type(exc).__name__}: {exc})"
    return out, refused


BUILTIN_NAMES = frozenset(dir(builtins))
