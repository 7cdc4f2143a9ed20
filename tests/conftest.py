"""Shared fixtures: write a small BSDL scene into tmp_path and parse it."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path

# pytest (prepend import mode) put this folder on sys.path to import this file; there,
# tests/bsdl and tests/renderfarm would shadow the real packages as empty namespace packages.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if not p or Path(p).resolve() != _HERE]

import pytest  # noqa: E402

import bsdl  # noqa: E402
from renderfarm.scene.backend import prefer_compatible_llvm  # noqa: E402

# Tests import mitsuba in-process (materials, renders): drjit must not find Debian's libLLVM 15.
prefer_compatible_llvm()

# Every test parses afresh and the user's cache folder stays untouched, also in the CLI
# subprocesses the tests start (tests/bsdl/test_cache.py turns the scene cache on in folders
# of its own).
os.environ["RENDER_ANIM_NO_CACHE"] = "1"

CORPUS = Path(__file__).resolve().parents[2] / "shared" / "corpus"


@pytest.fixture
def write_scene(tmp_path: Path) -> Callable[..., Path]:
    """write_scene(text, name="scene.bsdl3") -> path; text may be str or bytes."""

    def write(text: str | bytes, name: str = "scene.bsdl3") -> Path:
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text, encoding="utf-8")
        return path

    return write


@pytest.fixture
def parse_scene(write_scene: Callable[..., Path]) -> Callable[..., bsdl.Scene]:
    """parse_scene(text, name="scene.bsdl3", **parse_options) -> Scene."""

    def parse(text: str | bytes, name: str = "scene.bsdl3", **options: object) -> bsdl.Scene:
        return bsdl.parse(write_scene(text, name), **options)

    return parse


@pytest.fixture
def parse_error(write_scene: Callable[..., Path]) -> Callable[..., bsdl.BSDLError]:
    """parse_error(text, exc=BSDLError, name=..., **parse_options) -> the raised error (asserts its class)."""

    def parse(text: str | bytes, exc: type[bsdl.BSDLError] = bsdl.BSDLError, name: str = "scene.bsdl3",
              **options: object) -> bsdl.BSDLError:
        path = write_scene(text, name)
        with pytest.raises(exc) as info:
            bsdl.parse(path, **options)
        return info.value

    return parse
