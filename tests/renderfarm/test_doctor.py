"""`render-anim doctor [--json]` (renderfarm.checks.doctor): each tool is run, not just found; a line
per check with ok/FAILED and a fix; exit status 1 when the main job cannot run."""

from __future__ import annotations

import json
import signal
import stat
from pathlib import Path

import pytest
from click.testing import CliRunner

from renderfarm.checks import doctor
from renderfarm.checks.doctor import Check, Diagnosis, check_ffmpeg, format_diagnosis
from renderfarm.cli import main


def _doctor(*args: str, env: dict[str, str] | None = None):  # noqa: ANN202 - click's Result
    return CliRunner().invoke(main, ["doctor", *args], env=env, catch_exceptions=False)


@pytest.mark.integration
def test_a_missing_ffmpeg_fails_the_check_and_exits_1() -> None:
    r = _doctor(env={"IMAGEIO_FFMPEG_EXE": "/nonexistent"})
    assert r.exit_code == 1, r.output
    line = next(x for x in r.output.splitlines() if "ffmpeg:" in x)
    assert line.startswith("FAILED") and "/nonexistent" in line
    assert "fix: unset IMAGEIO_FFMPEG_EXE" in r.output
    assert "the main job cannot run: ffmpeg failed" in r.output


@pytest.mark.integration
def test_the_normal_environment_exits_0_with_a_line_per_check() -> None:
    r = _doctor()
    assert r.exit_code == 0, r.output
    checks = [x for x in r.output.splitlines() if x.startswith(("ok ", "FAILED "))]
    names = " ".join(checks)
    for name in ("ffmpeg", "scalar_rgb", "llvm_ad_rgb", "cuda_ad_rgb", "denoiser", "C preprocessor", "demo scene"):
        assert name in names, f"no {name} check in:\n{r.output}"
    assert next(x for x in checks if "ffmpeg:" in x).startswith("ok") and "encoded 2 frames" in r.output
    assert next(x for x in checks if "scalar_rgb:" in x).startswith("ok")
    assert "the main job can run" in r.output


@pytest.mark.integration
def test_json_lists_every_check() -> None:
    r = _doctor("--json")
    assert r.exit_code == 0, r.output
    report = json.loads(r.output)
    assert report["ok"] is True and report["auto_variant"] in ("scalar_rgb", "llvm_ad_rgb", "cuda_ad_rgb")
    names = [c["name"] for c in report["checks"]]
    assert {"ffmpeg", "scalar_rgb", "cuda_ad_rgb", "denoiser", "C preprocessor", "demo scene"} <= set(names)
    assert any(n.startswith("llvm_ad_rgb") for n in names)
    for c in report["checks"]:
        assert set(c) >= {"name", "ok", "detail", "fix", "required"}
    required = {c["name"] for c in report["checks"] if c["required"]}
    assert {"ffmpeg", "demo scene"} <= required and "cuda_ad_rgb" not in required and "denoiser" not in required
    assert "mitsuba" in report["versions"]


def _script(path: Path, text: str) -> str:
    path.write_text("#!/bin/sh\n" + text)
    path.chmod(path.stat().st_mode | stat.S_IEXEC)
    return str(path)


def test_an_ffmpeg_that_runs_but_cannot_encode_fails(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake = _script(tmp_path / "ffmpeg", 'if [ "$1" = -version ]; then echo "ffmpeg version fake"; exit 0; fi\n'
                                        'echo "Unknown encoder libx264" >&2; exit 1\n')
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", fake)
    c = check_ffmpeg()
    assert not c.ok and c.required and "cannot encode" in c.detail and "Unknown encoder" in c.detail


def test_an_ffmpeg_whose_version_fails_fails(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", _script(tmp_path / "ffmpeg", "exit 3\n"))
    c = check_ffmpeg()
    assert not c.ok and "-version failed (exit status 3)" in c.detail and c.fix


def test_a_subprocess_that_aborts_is_reported_not_fatal_to_doctor() -> None:
    ok, detail = doctor._run_python("import os, signal; os.kill(os.getpid(), signal.SIGABRT)")
    assert not ok and f"signal {int(signal.SIGABRT)}" in detail
    assert doctor._run_python("print('OK 1.5')") == (True, "1.5")


def test_a_missing_cuda_or_denoiser_is_not_fatal_and_says_so() -> None:
    checks = [Check("ffmpeg", True, "runs", required=True),
              Check("scalar_rgb", True, "rendered a pixel", required=True),
              Check("cuda_ad_rgb", False, "not available", "a GPU", note="not fatal: renders use the CPU"),
              Check("denoiser", False, "no pyoidn", "pip install pyoidn", note="not fatal: --no-denoise")]
    d = Diagnosis(checks, "scalar_rgb", "no GPU", can_run=True)
    lines = format_diagnosis(d)
    assert lines[0].startswith("ok      ffmpeg")
    assert any(x.startswith("FAILED  cuda_ad_rgb") and "not fatal" in x for x in lines)
    assert "        fix: pip install pyoidn" in lines
    assert lines[-1] == "the main job can run (2 optional check(s) failed: not fatal)"
    assert format_diagnosis(Diagnosis(checks[:1], None, "none", can_run=False))[-1].startswith(
        "the main job cannot run")
