"""Helpers of the tests of strict files (study and tune files), importable as ``stand_ins`` is."""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import pytest

from rlstudy.errors import ConfigError


def changed(base: dict[str, Any], **changes: Any) -> dict[str, Any]:
    """A deep copy of ``base`` with keys replaced (``a__b`` for nested ones)."""
    data = copy.deepcopy(base)
    for key, value in changes.items():
        node = data
        *parents, last = key.split("__")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return data


def refused_one_line(load: Callable[[], object], *words: str) -> str:
    """The ConfigError that ``load()`` raises: one line, holding every one of ``words``."""
    with pytest.raises(ConfigError) as info:
        load()
    text = str(info.value)
    assert len(text.splitlines()) == 1, text
    for w in words:
        assert w in text, text
    return text
