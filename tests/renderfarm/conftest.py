"""Fixtures of the renderfarm tests."""

from __future__ import annotations

import pytest

from renderfarm.scene import backend


@pytest.fixture(scope="module")
def jit_mi():
    """mitsuba in the best JIT variant (the whitted integrator's backends); skips on scalar only."""
    choice = backend.choose("auto")
    if choice.variant == "scalar_rgb":
        pytest.skip("the whitted integrator needs llvm or cuda")
    return backend.activate(choice)
