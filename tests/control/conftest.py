"""Shared fixtures of the control tests."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture(scope="module")
def one_torch_thread():
    """Tiny networks run fastest on one thread; several oversubscribe the cores (e.g. beside a slow run)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


from study_helpers import reduced_study  # noqa: E402


@pytest.fixture
def small_study():
    """A reduced study: the quick preset with its held-out tables and paired comparison on few
    episodes and a coarse constant search (the runs themselves are as asked)."""
    with reduced_study():
        yield
