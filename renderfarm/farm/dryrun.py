"""`render --dry-run`: what a render would do, and about how long it would take, before anything
is written into its output folder.

The plan (how many frames, which are current and would be skipped, how many to render), the
settings as they will really be (the resolution the scene's camera and the preset give, the
resolved Mitsuba variant, the workers), the output folder, the frame names and the movie; then an
estimate of the total time from a calibration render: the first frame to render and one from the
middle of the rest, rendered with the job's settings by one local worker into a temporary folder
outside the output folder (which is only read: its job file and manifest).

The estimate is rough: the calibration frames stand for every frame (frames of an animation can
differ a lot in cost), the workers are assumed to run in parallel as fast as the one calibration
worker ran alone (one core each), and the movie's encoding is not counted.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from dataclasses import dataclass, field, fields, replace
from decimal import Decimal
from pathlib import Path
from typing import Any

from renderfarm.errors import RenderError

from .folderlock import lock_holder
from .jobfile import JobRecord, frames_spec, job_path, scene_path
from .manifest import JOURNAL_NAME, MANIFEST_NAME, Manifest
from .status import _running_text, format_duration

# A first calibration frame that takes longer than this is the only one: a second would cost
# the user as much again for a slightly better estimate.
SECOND_FRAME_BUDGET = 10.0  # seconds


class _Enough(Exception):
    """Raised from the calibration's event sink to end it after its first frame."""


@dataclass
class DryRunReport:
    """What `dry_run` found (see the module docstring); `estimate_seconds` is None where no
    calibration frame rendered (nothing to render, or the calibration frame failed: `problems`)."""

    scene: str
    out: str
    out_exists: bool
    job_file: bool  # the output folder has a job file (its settings are this run's unless overridden)
    plan_frames: int | None  # frames in the job file's plan with this run's (None: no job file)
    frames: int
    first: float  # the smallest frame (the frames in order of value, not as the spec lists them)
    last: float  # the largest
    step: float | None  # the even step between the sorted frames; None: uneven (see spec)
    spec: str
    current: int  # would be skipped (0 with --force: see forced)
    to_render: int
    resolution: tuple[int, int]
    spp: int
    max_depth: int
    denoise: bool
    denoise_quality: str | None
    integrator: str
    time_limit: float | None
    motion_blur: int
    variant: str
    variant_reason: str
    workers: int
    executor: str
    first_file: str  # the file names of `first` and `last`
    last_file: str
    movie: dict[str, Any] | None
    calibration_frames: list[float] = field(default_factory=list)
    calibration_seconds: list[float] = field(default_factory=list)  # each frame's render time, in order
    startup_seconds: float | None = None  # from the start of the calibration to its first frame's start
    estimate_seconds: float | None = None
    method: str = ""
    problems: list[str] = field(default_factory=list)
    forced: int = 0  # current frames rendered again all the same (--force, or a folder started afresh)
    forced_why: str = ""  # why, in a word or two ("--force")

    def to_json(self) -> dict[str, Any]:
        """The report as a JSON object."""
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        data["resolution"] = list(self.resolution)
        return {"event": "dry_run", **data}

    def text(self) -> str:
        """The report as the user reads it."""
        step = f", step {self.step:g}" if self.step is not None else ""
        if self.forced:
            skipped = f"{self.forced} current, rendered again ({self.forced_why or '--force'})"
        else:
            skipped = f"{self.current} current (would be skipped)" if self.current else "none current"
        lines = [f"dry run: nothing is rendered into {self.out}" + ("" if self.out_exists else " (it does not exist yet)"),
                 f"scene:      {self.scene}",
                 f"frames:     {self.frames} ({_num(self.first)} to {_num(self.last)}{step}: {_short(self.spec)}); "
                 f"{skipped}, {self.to_render} to render",
                 ]
        if self.job_file:
            lines.append(f"job file:   {job_path(Path(self.out))} (its settings; its plan "
                         f"{'' if self.plan_frames is None else f'{self.plan_frames} frames '}with this run's)")
        else:
            lines.append("job file:   none yet (the render writes one with these settings)")
        denoise = f"denoised ({self.denoise_quality})" if self.denoise else "not denoised"
        limit = f", {self.time_limit:g} s a frame" if self.time_limit else ""
        blur = f", motion blur x{self.motion_blur}" if self.motion_blur > 1 else ""
        lines += [f"resolution: {self.resolution[0]}x{self.resolution[1]}",
                  f"sampling:   {self.spp} spp{limit}, max depth {self.max_depth}, {denoise}, "
                  f"{self.integrator} integrator{blur}",
                  f"variant:    {self.variant} ({self.variant_reason})",
                  f"workers:    {self.workers} ({self.executor})",
                  f"names:      {self.first_file} ... {self.last_file}" if self.frames > 1 else
                  f"name:       {self.first_file}"]
        if self.movie is None:
            lines.append("movie:      none")
        else:
            m = self.movie
            lines.append(f"movie:      {m['path']} ({m['format']}, {m['fps']:g} fps, exposure {m['exposure']:g})")
        if self.estimate_seconds is not None:
            lines.append(f"estimate:   about {format_duration(self.estimate_seconds)} for {self.to_render} frame(s)")
        elif self.to_render == 0:
            lines.append("estimate:   nothing to render (every frame is current)")
        else:
            lines.append("estimate:   none (no calibration frame rendered)")
        if self.method:
            lines.append(f"            {self.method}")
        lines.extend(f"note: {p}" for p in self.problems)
        return "\n".join(lines)


def _num(value: float) -> str:
    return f"{value:g}" if float(f"{value:g}") == value else repr(value)


def _short(spec: str, limit: int = 120) -> str:
    return spec if len(spec) <= limit else spec[:limit].rsplit(",", 1)[0] + ",..."


def _even_step(frames: list[float]) -> float | None:
    """The step between the sorted frames if it is the same everywhere (exactly, in decimal)."""
    values = sorted(Decimal(repr(f)) for f in frames)
    steps = {b - a for a, b in zip(values, values[1:], strict=False)}
    return float(steps.pop()) if len(steps) == 1 else None


def dry_run(job: Any, record: JobRecord | None = None) -> DryRunReport:  # job: a farm.job.RenderJob
    """What running `job` would do (the folder's job file `record`, if it has one, as the CLI
    read it), with an estimate from a calibration render in a temporary folder (see the module
    docstring). Nothing is written into job.out. Raises RenderError for a job that cannot run
    (as the render itself would: no camera, an unusable variant, a first frame Mitsuba refuses)."""
    from bsdl.pose import pose
    from renderfarm.scene.translate import resolution_of

    from .job import DaskCluster, InProcess, LocalWorkers, choose_backend, job_fingerprints, movie_path

    if not job.frames:
        raise RenderError("the job has no frames")
    frames = list(job.frames)
    choice = choose_backend(job)
    problems: list[str] = []
    if choice.warning:
        problems.append(choice.warning)
    pose_cache: dict = {}
    first_pose = pose(job.scene, frames[0], compat=job.settings.compat, cache=pose_cache)
    if first_pose.camera is None:
        from renderfarm.scene.translate import NO_CAMERA

        raise RenderError(f"{job.scene_path}: {NO_CAMERA}")
    naming = job.frame_naming()
    holder = lock_holder(job.out)
    if holder is not None:
        # The real run stops at once (folderlock.output_lock): the plan below is for after it ends.
        running = _running_text(holder).replace("in this folder", f"in {job.out}", 1)
        problems.append(f"{running}: this run would be refused until it ends (the plan below is the folder's as it "
                        "is now; that render may change it)")
    todo, forced = _frames_to_render(job, choice.variant, naming, pose_cache, problems, job_fingerprints)
    spec = job.executor
    if isinstance(spec, InProcess):
        workers, executor = 1, "this process"
    elif isinstance(spec, DaskCluster):
        workers = spec.local_workers or 1
        executor = f"Dask cluster {spec.address}" if spec.address else f"Dask LocalCluster of {workers}"
        if spec.address:
            problems.append("the workers of a remote Dask cluster are not counted here: the estimate assumes one")
    else:
        from .local import default_workers

        workers = spec.workers or default_workers(spec.threads)
        executor = f"local processes, {spec.threads} thread(s) each"
    workers = max(1, min(workers, len(todo) or 1))  # a run starts no more workers than frames to render
    s = job.settings
    # The range by value, whatever order the spec was typed in (`5-1`, `0:1:0.1,0.05`): the
    # report says where the frames start and end and how the first and last files are named.
    ordered = sorted(frames)
    movie = None
    if job.movie is not None:
        movie = {"path": str(movie_path(job.out, job.movie.format)), "format": job.movie.format,
                 "fps": job.movie.fps, "exposure": job.movie.exposure}
    report = DryRunReport(
        scene=str(job.scene_path), out=str(job.out), out_exists=job.out.exists(),
        job_file=job_path(job.out).exists(), plan_frames=len(set(record.plan()) | set(frames)) if record else None,
        frames=len(frames), first=ordered[0], last=ordered[-1], step=_even_step(frames), spec=frames_spec(frames),
        current=len(frames) - len(todo), to_render=len(todo), resolution=tuple(resolution_of(first_pose, s)),
        spp=s.spp, max_depth=s.max_depth, denoise=s.denoise, denoise_quality=s.denoise_quality if s.denoise else None,
        integrator=s.integrator, time_limit=s.time_limit, motion_blur=job.motion_blur, variant=choice.variant,
        variant_reason=choice.reason, workers=workers, executor=executor, first_file=naming.filename(ordered[0]),
        last_file=naming.filename(ordered[-1]), movie=movie, problems=problems, forced=forced,
        forced_why="--force" if job.force else "the folder starts afresh")
    if todo:
        _calibrate(job, todo, report, InProcess, LocalWorkers)
    return report


def _frames_to_render(job: Any, variant: str, naming: Any, pose_cache: dict, problems: list[str],
                      job_fingerprints: Any) -> tuple[list[float], int]:
    """(the frames a run would render, in the job's order, how many of them are current but
    rendered all the same): all with --force or a restart, else those not current in the
    folder's manifest (which is only read)."""
    frames = list(job.frames)
    every = job.force or getattr(job, "restart", False)
    if not any((job.out / name).exists() for name in (MANIFEST_NAME, JOURNAL_NAME)):
        return frames, 0
    manifest = Manifest(job.out)
    scene = scene_path(job.scene_path)  # as the render compares it (symlinks kept; a moved scene followed)
    if manifest.recorded_scene not in (None, scene, job.moved_from):
        if not every:
            problems.append(f"{job.out} holds frames rendered from {manifest.recorded_scene}, not {scene}: the "
                            "render would refuse it unless --force starts the folder afresh")
        return frames, 0
    recorded = [f for f in frames if getattr(manifest.frames.get(naming.filename(f)), "status", None) == "done"]
    fingerprints = job_fingerprints(job, variant, pose_cache, recorded)
    current = {f for f in recorded if manifest.is_current(naming.filename(f), fingerprints[f])}
    if every:
        return frames, len(current)
    return [f for f in frames if f not in current], 0


def _process_age() -> float:
    """Seconds since this process started (Linux: /proc), 0 where that cannot be read."""
    try:
        start_ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return 0.0


def _movie_cost(job: Any, folder: Path, report: DryRunReport) -> float:
    """The movie's encoding time for the job's frames, measured on the calibration frames in
    `folder`: encoded once as one frame and once as two, the difference is a frame's cost, the
    rest ffmpeg's start; 0 without a movie (or a one-frame job's still: about nothing)."""
    from renderfarm.io.movie import MovieError, assemble

    from .manifest import Manifest

    done = Manifest(folder).done_frames() if folder.exists() else []
    total = report.to_render + report.current
    if job.movie is None or total < 2 or not done:
        return 0.0
    times = []
    for count in (1, 2):
        frames = (done * 2)[:count]  # the same frame twice where only one was rendered
        frames = [(float(k), path) for k, (_, path) in enumerate(frames)]
        started = time.perf_counter()
        try:
            assemble(frames, folder.parent / f"calibration{count}.{job.movie.format}", job.movie)
        except MovieError as err:
            report.problems.append(f"the movie could not be made: {err}")
            return 0.0
        times.append(time.perf_counter() - started)
    per_frame = max(0.0, times[1] - times[0])
    return max(0.0, times[0] - per_frame) + per_frame * total


def _calibrate(job: Any, todo: list[float], report: DryRunReport, in_process: type, local_workers: type) -> None:
    """Render the first frame to render and one from the middle of the rest with the job's
    settings into a temporary folder, and extrapolate (fills the report's calibration fields)."""
    from .job import run_job

    picks = [todo[0]] + ([todo[len(todo) // 2]] if len(todo) > 1 else [])
    spec = job.executor
    if isinstance(spec, in_process):
        executor = spec
    else:
        # One local worker whatever the job's executor: its start-up is measured too.
        threads = getattr(spec, "threads", 1)
        executor = local_workers(workers=1, threads=threads)
    seconds: list[float] = []
    reported: list[float] = []  # when each calibration frame was reported done
    started = time.perf_counter()
    first_started: list[float] = []

    def on_event(kind: str, data: dict[str, Any]) -> None:
        if kind == "frame":
            seconds.append(float(data["seconds"]))
            reported.append(time.perf_counter())
            if not first_started:
                # The first frame started this long after the calibration did: the run's start-up.
                first_started.append(time.perf_counter() - started - seconds[0])
            if len(seconds) < len(picks) and seconds[0] > SECOND_FRAME_BUDGET:
                raise _Enough
        elif kind == "failed":
            report.problems.append(f"calibration frame {data['frame']:g} failed: {data['error']}")

    with tempfile.TemporaryDirectory(prefix="render-anim-dry-run-") as tmp:
        changes: dict[str, Any] = {"frames": tuple(picks), "out": Path(tmp) / job.out.name, "force": True,
                                   "movie": None, "executor": executor, "retries": 0}
        names = {f.name for f in fields(job)}
        changes.update({k: v for k, v in (("record", None), ("restart", True)) if k in names})
        try:
            run_job(replace(job, **changes), on_event)
        except _Enough:
            pass
        except RenderError as err:
            raise RenderError(f"dry run: the render would fail: {err}") from None
        movie = _movie_cost(job, Path(tmp) / job.out.name, report)
    report.calibration_frames = picks[:len(seconds)]
    report.calibration_seconds = seconds
    if not seconds:
        report.method = "no calibration frame rendered, so no estimate"
        return
    startup = first_started[0] if first_started else 0.0
    report.startup_seconds = startup
    cold = seconds[0]
    # A warm frame costs what the farm spends on it, not only its render: between two frames'
    # reports the EXR is written, recorded and the next task handed out (small frames are mostly that).
    warm = max(seconds[1], reported[1] - reported[0]) if len(seconds) > 1 else cold
    rounds = math.ceil(report.to_render / report.workers)
    command = _process_age()  # the interpreter, the imports and the parse, which the render repeats
    # Each worker pays the start-up and one cold frame (kernels compiled, the scene translated
    # for the first time), then renders its share of the rest at the warm rate; then the movie.
    report.estimate_seconds = command + startup + cold + (rounds - 1) * warm + movie
    measured = ", ".join(f"frame {_num(f)} {t:.2f} s" for f, t in zip(report.calibration_frames, seconds, strict=True))
    report.method = (f"from a calibration render ({measured}; the command's start {command:.1f} s, the workers' "
                     f"{startup:.1f} s): the starts + the first frame + {rounds - 1} more frame(s) a worker at "
                     f"{warm:.2f} s each, {report.workers} worker(s) in parallel"
                     + (f", the movie {movie:.1f} s" if movie else "") + "; rough: frames differ in cost")
