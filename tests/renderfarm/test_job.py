"""The render job (farm.job): one value and one function behind the CLI, the golden checks and the
benchmarks; and output folders rendered before the restructuring into layers stay current."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from bsdl.parser import parse
from renderfarm.cli import main
from renderfarm.errors import RenderError
from renderfarm.farm.frames import frame_filename
from renderfarm.farm.job import InProcess, LocalWorkers, RenderJob, default_frames, default_out, run_job
from renderfarm.io.exr import read_exr
from renderfarm.scene import backend
from renderfarm.scene.translate import RenderSettings

ROOT = Path(__file__).resolve().parents[2]
SWING = ROOT / "scenes" / "swing.bsdl3"
BEFORE = Path(__file__).parent / "data" / "folder_before_restructure"


@pytest.mark.parametrize("mode", ["default", "booga"])
def test_a_folder_rendered_before_the_restructuring_is_still_current(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                      mode: str) -> None:
    """BEFORE holds what commit 19f46ea (the flat renderfarm, before the layers) rendered with
    `render-anim scenes/swing.bsdl3 --frames 0,1.5,7.25 --resolution 16x16 --spp 1 --no-denoise
    --no-movie --variant scalar_rgb [--compat booga]`; its manifest's fingerprints must still
    match, so that a re-run renders nothing. The versions are those it was rendered with (a
    Mitsuba upgrade rightly makes frames stale) and the scene path is this checkout's. `--compat
    booga` now also means the whitted integrator; that folder's command is `--compat booga
    --integrator path` today."""
    out = tmp_path / "swing"
    shutil.copytree(BEFORE / f"swing-{mode}", out)
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["scene"] = str(SWING.resolve())
    (out / "manifest.json").write_text(json.dumps(manifest))
    recorded = json.loads((BEFORE / "versions.json").read_text())
    monkeypatch.setattr("renderfarm.versions.versions", lambda: dict(recorded))
    stamps = {p.name: p.stat().st_mtime_ns for p in out.glob("*.exr")}
    args = [str(SWING), "--frames", "0,1.5,7.25", "--resolution", "16x16", "--spp", "1", "--no-denoise",
            "--no-movie", "--variant", "scalar_rgb", "--out", str(out)] + (["--compat", "booga", "--integrator", "path"] if mode == "booga" else [])
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert "0 rendered, 3 skipped (current), 0 failed" in result.output
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.exr")} == stamps


def test_for_scene_takes_the_cli_defaults() -> None:
    scene = parse(SWING)
    job = RenderJob.for_scene(scene)
    assert job.frames == tuple(default_frames(scene)) and len(job.frames) == 24  # the swing's one cycle
    assert job.out == default_out(SWING) == Path("render") / "swing"
    assert isinstance(job.executor, LocalWorkers) and job.movie is not None
    assert RenderJob.for_scene(scene, frames="0:2:0.5").frames == (0.0, 0.5, 1.0, 1.5)


def test_run_job_in_process_renders_and_reports_events(tmp_path: Path) -> None:
    """The golden checks' way: an InProcess executor with this process's backend; the events come
    in order, and a second run finds every frame current."""
    backend.prefer_compatible_llvm()
    choice = backend.choose("auto")
    mi = backend.activate(choice)
    scene = parse(SWING)
    events: list[str] = []
    job = RenderJob.for_scene(scene, RenderSettings(spp=1, resolution=(16, 16)), frames=[0.0, 3.0],
                              out=tmp_path / "out", variant=choice.variant, executor=InProcess(mi), movie=None)
    report = run_job(job, lambda kind, data: events.append(kind))
    assert report.farm.rendered == [0.0, 3.0] and report.variant == choice.variant and report.movie is None
    assert events[-1] == "rendered" and events.count("frame") == 2 and "plan" in events
    image, header = read_exr(tmp_path / "out" / frame_filename(3.0))
    assert image.shape == (16, 16, 4) and float(header["frame"]) == 3.0
    again = run_job(job)
    assert again.farm.rendered == [] and again.farm.skipped == [0.0, 3.0]


def test_run_job_refuses_a_scene_without_a_camera(tmp_path: Path) -> None:
    path = tmp_path / "nocam.bsdl3"
    path.write_text("using 3D;\npointLight (1, [1,1,1]) { position [5,-10,10]; }\nsphere (1, [0,0,0]);\n")
    job = RenderJob.for_scene(parse(path), out=tmp_path / "out")
    with pytest.raises(RenderError, match="no camera"):
        run_job(job)
    assert not (tmp_path / "out").exists()  # refused before anything is written


def test_every_command_turns_user_errors_into_a_message_and_status_2(tmp_path: Path) -> None:
    """One decorator (cli._user_errors) for RenderError, BSDLError and OSError: e.g. `movie`
    writing where a file stands in the way of a folder (an OSError that was a traceback before)."""
    from renderfarm.farm.manifest import FrameRecord, Manifest
    from renderfarm.io.exr import write_exr

    out = tmp_path / "frames"
    out.mkdir()
    rgba = np.zeros((8, 8, 4), np.float32)
    write_exr(out / frame_filename(0.0), rgba, {"frame": 0.0})
    manifest = Manifest(out, str(SWING))
    manifest.record(FrameRecord(0.0, frame_filename(0.0), "fp", 1, 0.1, "done"))
    manifest.close()
    (tmp_path / "file").write_text("not a folder")
    runner = CliRunner()
    result = runner.invoke(main, ["movie", str(out), "--output", str(tmp_path / "file" / "x.mp4")])
    assert result.exit_code == 2 and isinstance(result.exception, SystemExit), result.output
    assert result.output.startswith("error: ") and "Traceback" not in result.output
    empty = tmp_path / "empty"
    empty.mkdir()
    result = runner.invoke(main, ["movie", str(empty)])
    assert result.exit_code == 2 and "no finished frames in its manifest" in result.output
    bad = tmp_path / "bad.bsdl3"
    bad.write_text("using 3D;\nsphere (1, [0,0,0]\n")
    for command in (["info", str(bad)], ["pose", str(bad), "--frame", "0"], [str(bad), "--frames", "0"]):
        result = runner.invoke(main, command)
        assert result.exit_code == 2, (command, result.output)
        assert "bad.bsdl3:" in result.output and "^" in result.output and "Traceback" not in result.output
