"""Backend choice: libLLVM candidates, the subprocess probe (a bad libLLVM aborts only the probe),
the cached verdict, and `render-anim doctor`."""

from __future__ import annotations

import glob
import json
import subprocess
import sys
from pathlib import Path

import pytest

from renderfarm.errors import RenderError
from renderfarm.scene import backend


def test_version_from_library_names() -> None:
    assert backend._version_from_name("/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1") == (15,)
    assert backend._version_from_name("/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1") == (19, 1)
    assert backend._version_from_name("/x/libLLVM-14.0.6.so.1")[:1] == (14,)


def test_candidates_are_sorted_newest_first() -> None:
    versions = [c.version for c in backend.llvm_candidates() if c.version]
    assert versions == sorted(versions, reverse=True)


def test_unknown_variant_is_refused() -> None:
    with pytest.raises(RenderError, match="unknown variant"):
        backend.choose("metal_rgb")


def test_scalar_needs_no_probe() -> None:
    assert backend.choose("scalar_rgb").variant == "scalar_rgb"


@pytest.mark.skipif(not glob.glob("/usr/lib/x86_64-linux-gnu/libLLVM-15.so*"), reason="no libLLVM 15 here")
def test_libllvm_15_is_caught_by_the_probe_not_by_us(tmp_path: Path, monkeypatch) -> None:
    """LLVM 15 aborts the process on the first kernel (SIGABRT); the probe process dies, we don't."""
    monkeypatch.setenv("RENDER_ANIM_CACHE_DIR", str(tmp_path))
    path = sorted(glob.glob("/usr/lib/x86_64-linux-gnu/libLLVM-15.so*"))[0]
    ok, detail = backend.probe("llvm", path)
    assert not ok and ("signal" in detail or "not available" in detail)


def test_probe_verdicts_are_cached_per_library(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("RENDER_ANIM_CACHE_DIR", str(tmp_path))
    candidates = [c for c in backend.llvm_candidates() if c.version and c.version[0] >= backend.MIN_LLVM]
    if not candidates:
        pytest.skip("no libLLVM >= 17 here")
    first = backend.probe("llvm", candidates[0].path)
    cache = json.loads((tmp_path / "backend-probes.json").read_text())
    assert any(candidates[0].path in key or "llvm" in key for key in cache)
    assert backend.probe("llvm", candidates[0].path) == first  # answered from the cache


def test_missing_library_is_a_clean_failure(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("RENDER_ANIM_CACHE_DIR", str(tmp_path))
    ok, detail = backend.probe("llvm", str(tmp_path / "libLLVM-99.so"))
    assert not ok and "not found" in detail


@pytest.mark.integration
def test_doctor_reports_what_it_found() -> None:
    r = subprocess.run([sys.executable, "-m", "renderfarm.cli", "doctor"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "variant for --variant auto:" in r.stdout and "ffmpeg:" in r.stdout and "C preprocessor:" in r.stdout
