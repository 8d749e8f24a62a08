"""The attributes of a pure-Python env (MiniGrid, MinAtar) as plain data, and back, without pickle.

``to_plain`` walks an env's attribute graph and writes it with numbers, strings, lists, tuples, dicts
and numpy arrays only; objects become ``{"__obj__": i, "cls": "module:QualName", "attrs": [...]}``
and a second sight of the same object (MiniGrid's rooms list their neighbours, MinAtar's game shares
its RandomState) becomes ``{"__ref__": i}``, so shared and cyclic references come back shared.
``from_plain`` builds objects only of classes defined in the allowed packages (``cls.__new__`` and
the saved attributes, no constructor runs), numpy's RandomState/Generator from their saved state,
and containers; any other class name is refused. Anything else met on the way out (a function, a
file, an object of a foreign package) raises ``Unsupported``, and the caller treats the env's state
as not capturable.
"""

from __future__ import annotations

import enum
import importlib
from typing import Any

import numpy as np

_ATOMS = (bool, int, float, str, bytes, type(None))
_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")


class Unsupported(Exception):
    """An attribute graph holds a value this codec does not write."""


def _cls_name(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _allowed(module: str, packages: tuple[str, ...]) -> bool:
    return module.split(".")[0] in packages


def to_plain(x: Any, packages: tuple[str, ...]) -> Any:
    """Plain data for ``x``; objects only of classes from ``packages`` (top-level module names)."""
    memo: dict[int, int] = {}
    keep: list[Any] = []  # holds every memoised object, so no id is reused while walking

    def ref(o: Any) -> int | None:
        return memo.get(id(o))

    def new(o: Any) -> int:
        memo[id(o)] = len(memo)
        keep.append(o)
        return memo[id(o)]

    def go(o: Any) -> Any:
        if isinstance(o, enum.Enum):
            if not _allowed(type(o).__module__, packages):
                raise Unsupported(_cls_name(type(o)))
            return {"__enum__": _cls_name(type(o)), "value": go(o.value)}
        if isinstance(o, _ATOMS):
            return o
        if isinstance(o, np.generic):
            return {"__scalar__": np.asarray(o)}
        if isinstance(o, np.ndarray):
            if o.dtype == object:
                raise Unsupported("numpy object array")
            return o.copy()
        if isinstance(o, tuple):
            return tuple(go(v) for v in o)
        if isinstance(o, set | frozenset):
            return {"__set__": [go(v) for v in o], "frozen": isinstance(o, frozenset)}
        if isinstance(o, type):
            if not _allowed(o.__module__, packages):
                raise Unsupported(_cls_name(o))
            return {"__type__": _cls_name(o)}
        i = ref(o)
        if i is not None:
            return {"__ref__": i}
        if isinstance(o, list):
            i = new(o)
            return {"__list__": i, "items": [go(v) for v in o]}
        if isinstance(o, dict):
            i = new(o)
            return {"__map__": i, "items": [(go(k), go(v)) for k, v in o.items()]}
        if isinstance(o, np.random.RandomState):
            return {"__randomstate__": new(o), "state": go(o.get_state())}
        if isinstance(o, np.random.Generator):
            bg = o.bit_generator
            return {"__generator__": new(o), "bit_generator": type(bg).__name__, "state": go(bg.state)}
        cls = type(o)
        if not _allowed(cls.__module__, packages) or not hasattr(o, "__dict__") or hasattr(cls, "__slots__"):
            raise Unsupported(_cls_name(cls))
        i = new(o)
        return {"__obj__": i, "cls": _cls_name(cls), "attrs": [(k, go(v)) for k, v in vars(o).items()]}

    return go(x)


def _lookup(name: str, packages: tuple[str, ...]) -> Any:
    module, _, qual = name.partition(":")
    if not _allowed(module, packages):
        raise ValueError(f"env state names {name}, outside the packages {packages}")
    obj: Any = importlib.import_module(module)
    for part in qual.split("."):
        obj = getattr(obj, part)
    if not isinstance(obj, type):
        raise ValueError(f"env state names {name}, which is not a class")
    return obj


def from_plain(x: Any, packages: tuple[str, ...]) -> Any:
    """The inverse of ``to_plain``: builds objects only of classes from ``packages``."""
    memo: dict[int, Any] = {}

    def go(o: Any) -> Any:
        if isinstance(o, tuple):
            return tuple(go(v) for v in o)
        if not isinstance(o, dict):
            return o.copy() if isinstance(o, np.ndarray) else o
        if "__ref__" in o:
            return memo[o["__ref__"]]
        if "__scalar__" in o:
            return o["__scalar__"][()]
        if "__enum__" in o:
            return _lookup(o["__enum__"], packages)(go(o["value"]))
        if "__type__" in o:
            return _lookup(o["__type__"], packages)
        if "__set__" in o:
            items = [go(v) for v in o["__set__"]]
            return frozenset(items) if o["frozen"] else set(items)
        if "__list__" in o:
            out: list[Any] = []
            memo[o["__list__"]] = out
            out.extend(go(v) for v in o["items"])
            return out
        if "__map__" in o:
            d: dict[Any, Any] = {}
            memo[o["__map__"]] = d
            for k, v in o["items"]:
                d[go(k)] = go(v)
            return d
        if "__randomstate__" in o:
            rs = np.random.RandomState()
            memo[o["__randomstate__"]] = rs
            rs.set_state(go(o["state"]))
            return rs
        if "__generator__" in o:
            if o["bit_generator"] not in _BIT_GENERATORS:
                raise ValueError(f"env state names bit generator {o['bit_generator']!r}")
            bg = getattr(np.random, o["bit_generator"])()
            bg.state = go(o["state"])
            memo[o["__generator__"]] = gen = np.random.Generator(bg)
            return gen
        if "__obj__" in o:
            cls = _lookup(o["cls"], packages)
            obj = cls.__new__(cls)
            memo[o["__obj__"]] = obj
            for k, v in o["attrs"]:
                obj.__dict__[k] = go(v)
            return obj
        raise ValueError(f"env state holds an unknown record {sorted(o)[:3]}")

    return go(x)
