"""`render --dry-run` (farm.dryrun.dry_run): the plan, the settings as they will really be and an
estimate from a calibration render, with nothing written into the output folder."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bsdl.parser import parse
from renderfarm.errors import RenderError
from renderfarm.farm.dryrun import dry_run
from renderfarm.farm.folderlock import output_lock
from renderfarm.farm.job import InProcess, LocalWorkers, RenderJob, run_job
from renderfarm.farm.jobfile import read_job
from renderfarm.io.movie import MovieSettings
from renderfarm.scene import backend
from renderfarm.scene.translate import RenderSettings

ROOT = Path(__file__).resolve().parents[2]
SWING = ROOT / "scenes" / "swing.bsdl3"
TINY = RenderSettings(spp=2, max_depth=3, resolution=(32, 32))


def _snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*")}


def test_a_dry_run_reports_the_plan_and_an_estimate_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "render" / "swing"
    job = RenderJob.for_scene(parse(SWING), TINY, frames="0:12:0.5", out=out, executor=LocalWorkers(workers=2),
                              movie=MovieSettings(fps=12.0))
    report = dry_run(job, None)
    assert not (tmp_path / "render").exists()  # not the folder, not the movie beside it
    assert (report.frames, report.current, report.to_render) == (24, 0, 24)
    assert (report.first, report.last, report.step) == (0.0, 11.5, 0.5) and report.spec == "0-11.5x0.5"
    assert report.resolution == (32, 32) and (report.spp, report.max_depth, report.denoise) == (2, 3, False)
    assert report.variant == backend.choose("auto").variant and report.workers == 2 and not report.job_file
    assert report.integrator == "path" and report.first_file == job.frame_naming().filename(0.0)
    assert report.movie == {"path": str(tmp_path / "render" / "swing.mp4"), "format": "mp4", "fps": 12.0,
                            "exposure": 0.0}
    # The first frame to render and one from the middle, by one worker.
    assert report.calibration_frames == [0.0, 6.0] and all(s > 0 for s in report.calibration_seconds)
    assert report.estimate_seconds is not None and report.estimate_seconds > 0
    assert report.startup_seconds is not None and report.startup_seconds >= 0
    text = report.text()
    for words in ("24 (0 to 11.5, step 0.5", "none current, 24 to render", "resolution: 32x32", "2 spp",
                  "workers:    2", "estimate:   about", "calibration render", "rough"):
        assert words in text, text
    data = json.loads(json.dumps(report.to_json()))
    assert data["event"] == "dry_run" and data["estimate_seconds"] > 0 and data["resolution"] == [32, 32]


def test_a_dry_run_skips_current_frames_and_leaves_the_folder_as_it_was(tmp_path: Path) -> None:
    out = tmp_path / "swing"
    scene = parse(SWING)
    run_job(RenderJob.for_scene(scene, TINY, frames="0:3", out=out, executor=LocalWorkers(workers=1), movie=None))
    before = _snapshot(out)
    record = read_job(out)
    report = dry_run(RenderJob.for_scene(scene, TINY, frames="0:6", out=out, executor=LocalWorkers(workers=4),
                                         movie=None), record)
    assert _snapshot(out) == before
    assert (report.current, report.to_render) == (3, 3) and report.calibration_frames == [3.0, 4.0]
    assert report.workers == 3  # no more workers than frames to render
    assert report.job_file and report.plan_frames == 6 and report.movie is None
    assert report.estimate_seconds is not None and report.estimate_seconds > 0
    assert "3 current (would be skipped), 3 to render" in report.text()
    nothing = dry_run(RenderJob.for_scene(scene, TINY, frames="0:3", out=out, movie=None), record)
    assert _snapshot(out) == before
    assert nothing.to_render == 0 and nothing.estimate_seconds is None and not nothing.calibration_frames
    assert "nothing to render" in nothing.text()
    forced = dry_run(RenderJob.for_scene(scene, TINY, frames="0:3", out=out, movie=None, force=True,
                                         executor=LocalWorkers(workers=1)), record)
    assert forced.to_render == 3 and forced.estimate_seconds > 0 and _snapshot(out) == before
    # QA: --force said "none current" of frames that are current, only forced.
    assert (forced.current, forced.forced) == (0, 3)
    assert "3 current, rendered again (--force), 3 to render" in forced.text() and "none current" not in forced.text()


def test_the_resolution_is_the_camera_s_times_the_preset_scale_and_in_process_calibrates_here(
        tmp_path: Path) -> None:
    backend.prefer_compatible_llvm()
    choice = backend.choose("auto")
    mi = backend.activate(choice)
    job = RenderJob.for_scene(parse(SWING), RenderSettings(spp=1, max_depth=2, resolution_scale=0.125), frames="5",
                              out=tmp_path / "swing", variant=choice.variant, executor=InProcess(mi), movie=None)
    report = dry_run(job, None)
    assert report.resolution == (64, 64)  # the swing's camera is 512x512
    assert report.workers == 1 and report.executor == "this process" and report.calibration_frames == [5.0]
    assert report.estimate_seconds is not None and report.estimate_seconds > 0
    assert "name:       " in report.text() and not (tmp_path / "swing").exists()


def test_a_job_that_cannot_run_fails_the_dry_run_as_the_render_would(tmp_path: Path) -> None:
    scene = tmp_path / "nocamera.bsdl3"
    scene.write_text("using 3D;\nsphere (1, [0,0,0]);\n")
    job = RenderJob.for_scene(parse(scene), TINY, frames="0", out=tmp_path / "out", movie=None)
    with pytest.raises(RenderError, match="camera"):
        dry_run(job, None)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("spec", "first", "last", "step", "words"), [
    ("0:1:0.1,0.05", 0.0, 0.9, None, "11 (0 to 0.9: "),
    ("5-1", 1.0, 5.0, 1.0, "5 (1 to 5, step 1: 1-5)"),
])
def test_the_range_and_the_names_follow_the_frames_values_not_the_typed_order(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, spec: str, first: float, last: float, step: float | None,
        words: str) -> None:
    """The first and last frame (and file) are the smallest and largest, whatever order the spec
    lists them in (a value appended after a range, a range counting down)."""
    import renderfarm.farm.dryrun as dryrun

    monkeypatch.setattr(dryrun, "_calibrate", lambda *args: None)  # the plan only: no render
    job = RenderJob.for_scene(parse(SWING), TINY, frames=spec, out=tmp_path / "swing",
                              executor=LocalWorkers(workers=1), movie=None)
    report = dry_run(job, None)
    naming = job.frame_naming()
    assert (report.first, report.last, report.step) == (first, last, step)
    assert (report.first_file, report.last_file) == (naming.filename(first), naming.filename(last))
    text = report.text()
    assert words in text and f"names:      {naming.filename(first)} ... {naming.filename(last)}" in text, text


def test_a_dry_run_into_a_folder_a_render_holds_says_the_run_would_be_refused(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """QA: `--dry-run` into a folder where a render is running printed a plain plan, while the real
    run is refused (`error: j7 is in use by render-anim (pid ...)`). Now a note says so."""
    import os

    import renderfarm.farm.dryrun as dryrun

    monkeypatch.setattr(dryrun, "_calibrate", lambda *args: None)  # the plan only: no render
    out = tmp_path / "j7"
    job = RenderJob.for_scene(parse(SWING), TINY, frames="0:3", out=out, executor=LocalWorkers(workers=1), movie=None)
    assert not any("render is running" in p for p in dry_run(job, None).problems)
    with output_lock(out):  # as a render holds it
        report = dry_run(job, None)
    said = [p for p in report.problems if "render is running" in p]
    assert len(said) == 1 and said[0].startswith(f"a render is running in {out} (pid {os.getpid()}, since ")
    assert "this run would be refused until it ends" in said[0]
    assert f"note: {said[0]}" in report.text() and report.to_render == 3
