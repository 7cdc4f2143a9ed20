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


@pytest.fixture(autouse=True, scope="module")
def _the_active_variant():
    """The process's backend variant again: tests/materials switch mitsuba to scalar_rgb for their
    own checks (its plugins' scalar paths), which the backend's one-variant-per-process rule does not
    see; a renderfarm test must find the variant the backend chose."""
    choice = backend.active_choice()
    if choice is not None:
        import mitsuba

        if mitsuba.variant() != choice.variant:
            mitsuba.set_variant(choice.variant)
    yield
