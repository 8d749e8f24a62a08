"""The torch thread count chosen when train.torch_threads is not set."""

from __future__ import annotations

import pytest

from rlstudy.train import threads
from rlstudy.train.threads import auto_threads


def test_vector_observations_get_one_thread_however_idle_the_machine() -> None:
    assert auto_threads(False, load=0.0) == 1


@pytest.mark.parametrize(
    ("cores", "load", "env_threads", "expect"),
    [(2, 0.0, 0, 2), (2, 1.2, 0, 1), (2, 0.0, 2, 1), (16, 3.5, 4, 8), (16, 20.0, 0, 1), (4, 0.5, 1, 2)],
)
def test_images_get_the_free_cores(
    monkeypatch: pytest.MonkeyPatch, cores: int, load: float, env_threads: int, expect: int
) -> None:
    monkeypatch.setattr(threads, "usable_cores", lambda: cores)
    assert auto_threads(True, env_threads=env_threads, load=load) == expect
