"""The torch thread count chosen when train.torch_threads is not set."""

from __future__ import annotations

import pytest

from rlstudy.train import threads
from rlstudy.train.threads import auto_threads


def test_vector_observations_get_one_thread_however_idle_the_machine() -> None:
    assert auto_threads(False, load=0.0) == 1


@pytest.mark.parametrize(
    ("cores", "load", "env_threads", "expect"),
    [
        (2, 0.0, 0, 1),
        (2, 1.2, 0, 1),
        (16, 0.0, 0, 8),
        (16, 3.5, 4, 4),
        (16, 20.0, 0, 1),
        (8, 1.0, 1, 3),
        (64, 0, 0, 8),
    ],
)
def test_images_get_half_the_free_cores(
    monkeypatch: pytest.MonkeyPatch, cores: int, load: float, env_threads: int, expect: int
) -> None:
    monkeypatch.setattr(threads, "usable_cores", lambda: cores)
    assert auto_threads(True, env_threads=env_threads, load=load) == expect
