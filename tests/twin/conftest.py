"""Fixtures shared by the twin's tests."""

from __future__ import annotations

import pytest

from twin.render import RenderUnavailable, check_gl


@pytest.fixture(scope="session")
def gl():
    """Skips the test, with the reason, where no off-screen GL context can be made."""
    try:
        check_gl()
    except RenderUnavailable as exc:
        pytest.skip(f"no off-screen GL: {exc}")
