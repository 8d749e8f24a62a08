"""Errors a user can fix. The CLI prints them as one line and exits with code 2."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class RLStudyError(Exception):
    """A problem with the user's input (config, env id, run directory), stated with its fix."""


class ConfigError(RLStudyError):
    """A config value or key is wrong."""


def did_you_mean(word: str, candidates: Iterable[str], n: int = 3) -> str:
    """Return ' (did you mean 'x'?)' for the closest candidates, or '' when none is close."""
    pool = list(candidates)
    close = difflib.get_close_matches(word, pool, n=n, cutoff=0.6)
    if not close:
        lowered = {c.lower(): c for c in pool}
        close = [lowered[c] for c in difflib.get_close_matches(word.lower(), list(lowered), n=n, cutoff=0.5)]
    if not close:
        return ""
    return " (did you mean " + " or ".join(repr(c) for c in close) + "?)"
