"""Fixtures of the materials tests."""

from __future__ import annotations

import pytest

import materials as M


@pytest.fixture(scope="module")
def mi():
    """mitsuba in scalar_rgb with the project's plugins registered."""
    mitsuba = pytest.importorskip("mitsuba")
    mitsuba.set_variant("scalar_rgb")
    M.register_plugins()
    return mitsuba
