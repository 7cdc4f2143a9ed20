"""The render job: a scene, its frames, an output folder, the settings and where to render, as one
value (`RenderJob`), and the one function that runs it (`run_job`), reporting what happens as
events. The CLI, the golden checks and the benchmarks all render through it.

    job = RenderJob.for_scene(parsed, RenderSettings(spp=8), frames=[0.0, 0.5])
    report = run_job(job, on_event=print_event)

What a run does, in order: check that the scene has a camera at its first frame; choose the
backend; lock the output folder (one writer per folder) and read its manifest (refusing a folder
of another scene unless `force`); start the executor (local workers boot while the frames are
fingerprinted here); translate and load the first frame here, so that what would fail every
frame fails once, before any frame is handed out; render what is missing or stale through
runner.run; then assemble the movie from every finished frame of the folder.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import bsdl
from renderfarm.errors import RenderError
from renderfarm.io.movie import MovieError, MovieReport, MovieSettings
from renderfarm.io.stills import StillsReport
from renderfarm.scene.translate import RenderSettings

from .executor import Executor
from .frames import parse_frames
from .jobfile import (
    JobRecord,
    frames_spec,
    job_path,
    read_job,
    render_command,
    scene_path,
    settings_from_options,
    write_job,
)
from .manifest import Manifest
from .policy import RecyclePolicy
from .runner import FarmReport

EventSink = Callable[[str, dict[str, Any]], None]
# The run loop's own events (runner.run): what a progress display follows.
FARM_EVENTS = frozenset({"plan", "frame", "retry", "failed", "tick"})


@dataclass(frozen=True, slots=True)
class LocalWorkers:
    """Worker processes on this machine (the default): `workers` of them (None: the cores divided
    by `threads`), each rendering with `threads` threads."""

    workers: int | None = None
    threads: int = 1
    recycle: RecyclePolicy = field(default_factory=RecyclePolicy)
    frame_timeout: float | None = None  # seconds; None: automatic (policy.FrameTimeout), 0: never


@dataclass(frozen=True, slots=True)
class DaskCluster:
    """A Dask distributed cluster: the scheduler at `address`, or a LocalCluster of
    `local_workers` processes on loopback. With `shared_output` the workers write into the output
    folder themselves (a shared filesystem); otherwise the EXR bytes come back to this process."""

    address: str | None = None
    local_workers: int | None = None
    shared_output: bool = False
    threads: int = 1
    recycle: RecyclePolicy = field(default_factory=RecyclePolicy)
    frame_timeout: float | None = None


@dataclass(frozen=True, slots=True)
class InProcess:
    """This process renders, one frame at a time (inline.InlineExecutor), with `mi`, the mitsuba
    module this process activated (renderfarm.scene.backend.activate): its variant is the job's."""

    mi: Any


ExecutorChoice = LocalWorkers | DaskCluster | InProcess


@dataclass(frozen=True, slots=True)
class RenderJob:
    """Everything a render depends on. `scene` is the parsed and checked scene (workers render
    exactly it, even if the file is edited meanwhile); `scene_path` names it in the manifest."""

    scene: bsdl.Scene
    scene_path: Path
    frames: tuple[float, ...]
    out: Path
    settings: RenderSettings = field(default_factory=RenderSettings)
    variant: str = "auto"  # backend.VARIANTS
    preprocessor: str = "auto"  # how workers that re-parse the file preprocess it
    base_seed: int = 0
    motion_blur: int = 1
    shutter: float = 0.5
    force: bool = False  # re-render current frames; start a folder of another scene afresh
    retries: int = 2  # of a frame whose worker died
    executor: ExecutorChoice = field(default_factory=LocalWorkers)
    movie: MovieSettings | None = field(default_factory=MovieSettings)  # None: no movie
    # How the frame files are named (naming.FrameNaming; None: the legacy frame_+000012.000000).
    naming: Any = None
    # The folder's job file as this run leaves it (jobfile.JobRecord: settings, frame plan, movie
    # settings); None: the one in the folder, else one describing this job (RenderJob.for_scene).
    record: Any = None
    restart: bool = False  # the job starts afresh in its folder: the manifest forgets its frames
    moved_from: str | None = None  # the scene path the folder's job was made from, a file now gone

    def frame_naming(self):  # noqa: ANN201 - a naming.FrameNaming
        """The naming the frames of this job get."""
        from .naming import LEGACY_NAMING

        return self.naming or LEGACY_NAMING

    @classmethod
    def for_scene(cls, scene: bsdl.Scene, settings: RenderSettings | None = None, *,
                  frames: list[float] | str | None = None, out: str | Path | None = None, **options: Any) -> RenderJob:
        """A job for a parsed scene with the CLI's defaults: `frames` (a list or a frame spec)
        default to default_frames(scene), `out` to render/<scene stem>."""
        path = Path(scene.path)
        if frames is None:
            frames = default_frames(scene)
        elif isinstance(frames, str):
            frames = parse_frames(frames)
        return cls(scene, path, tuple(float(f) for f in frames), Path(out) if out else default_out(path),
                   settings or RenderSettings(), **options)


def default_frames(scene: bsdl.Scene) -> list[float]:
    """The scene's animation window at step 1 (one cycle of a looping animation); frame 0 for a
    static scene."""
    from bsdl.info import animation_window

    window = animation_window(scene)
    return [0.0] if window is None else parse_frames(f"{window[0]!r}:{window[1]!r}")


def default_out(scene_path: str | Path) -> Path:
    """render/<scene stem>: the EXRs go there and the movie beside it."""
    return Path("render") / Path(scene_path).stem


@dataclass(slots=True)
class JobReport:
    """What a run did: the run loop's report (rendered, skipped, failed, stopped, ...), the
    variant it rendered with and the movie it wrote, if any."""

    farm: FarmReport
    out: Path
    variant: str
    movie: MovieReport | None = None  # the movie (or a single-frame job's still) written or up to date
    movie_error: str | None = None  # why no movie was made (frames of the plan are missing)
    scene: str = ""  # the job's scene file, absolute (what a printed command names)


def run_job(job: RenderJob, on_event: EventSink | None = None) -> JobReport:
    """Render `job` (see the module docstring), reporting events to `on_event(kind, data)`:
    "warning" {message, source: "backend" | "materials"}, "executor" {kind, where, dashboard},
    the run loop's FARM_EVENTS, "rendered" (the FarmReport, once the frames are done) and "movie"
    (the MovieReport). Raises RenderError/BSDLError/OSError for a job that cannot run; a
    KeyboardInterrupt stops the executor and propagates (finished frames are kept)."""
    from .folderlock import output_lock

    emit = on_event or (lambda kind, data: None)
    if not job.frames:
        raise RenderError("the job has no frames")
    # This process's poses (the camera check, fingerprints, warnings; frames rendered in process)
    # share one pose plan.
    pose_cache: dict = {}
    first = _first_pose(job, pose_cache)
    choice = choose_backend(job)
    if choice.warning:
        emit("warning", {"message": choice.warning, "source": "backend"})
    with output_lock(job.out):  # from before the manifest is read to the end, movie included
        manifest = _open_manifest(job)
        record = _job_record(job)
        from .runner import cleanup_partial_files

        cleanup_partial_files(job.out)
        executor = _start_executor(job, choice, manifest, pose_cache, emit)
        try:
            # Before any frame is handed out, but after the local workers have been forked: drjit
            # imported here first would make them spawn instead (measured: about 3x the cost of
            # the check itself on a small job) and they boot while this runs.
            _check_first_frame(job, choice, first)
            # Before any frame: an interrupted first run still remembers its settings.
            try:
                write_job(job.out, record)
            except OSError as err:
                raise RenderError(f"cannot write {job_path(job.out)}: {err.strerror or err}; make room (or make "
                                  "the folder writable) and run the same command") from None
            emit("start", {"scene": str(job.scene_path), "out": str(job.out), "frames": len(job.frames),
                           "variant": choice.variant, "job": record.to_json()})
            report = _render_frames(job, choice, manifest, executor, pose_cache, first, emit)
        finally:
            executor.shutdown()
            # A worker killed mid-write (an interrupt kills the ones still rendering) leaves its
            # temporary file; none is in use once the executor is down and the folder is ours.
            cleanup_partial_files(job.out)
        emit("rendered", {"report": report, "out": job.out})
        result = JobReport(report, job.out, choice.variant, scene=record.scene)
        if job.movie is not None and not report.stopped:
            try:
                stale = _stale_in_plan(job, choice.variant, manifest, record, pose_cache)
                result.movie = make_movie(job.out, record, job.movie, manifest, stale=stale)
            except MovieError as err:  # a gap in the plan (a failed frame): said, never hidden
                result.movie_error = str(err)
            else:
                emit("movie", {"report": result.movie})
        try:
            write_job(job.out, record)
        except OSError as err:  # the frames are recorded in the manifest; the job file keeps its last state
            report.stopped = report.stopped or f"cannot write {job_path(job.out)}: {err.strerror or err}"
    return result


def job_for_record(record: JobRecord, scene: bsdl.Scene, out: Path, frames: list[float] | None = None,
                   **options: Any) -> RenderJob:
    """The RenderJob that renders `frames` (default: the whole plan) of the job `record`
    describes, into `out`, with the job's settings; `options` are RenderJob's other fields
    (executor, force, retries, movie, ...)."""
    from .jobfile import render_settings

    settings, variant, seed, motion_blur, shutter = render_settings(record.settings)
    plan = record.plan() if frames is None else frames
    return RenderJob(scene, Path(record.scene), tuple(plan), Path(out), settings, variant, record.preprocessor, seed,
                     motion_blur, shutter, naming=record.naming, record=record, **options)


def _stale_in_plan(job: RenderJob, variant: str, manifest: Manifest, record: JobRecord,
                   pose_cache: dict) -> list[float]:
    """The done frames of the job's plan, outside this run, that it would render differently now
    (the scene or a setting changed since): the movie says so. This run's own are current."""
    naming = job.frame_naming()
    ran = set(job.frames)
    others = [f for f in record.plan() if f not in ran and manifest.intact(naming.filename(f))]
    if not others:
        return []
    fingerprints = job_fingerprints(job, variant, pose_cache, frames=others)
    return [f for f in others if getattr(manifest.frames.get(naming.filename(f)), "fingerprint", None)
            != fingerprints[f]]


def record_for_job(job: RenderJob) -> JobRecord:
    """The job file that describes `job` (a job built in code rather than from a job file): its
    settings as rendered, its frames as the plan, its movie settings."""
    s = job.settings
    settings = settings_from_options({
        "quality": None, "resolution": s.resolution, "spp": s.spp, "max_depth": s.max_depth, "denoise": s.denoise,
        "denoise_quality": s.denoise_quality, "time_limit": s.time_limit, "seed": job.base_seed,
        "motion_blur": job.motion_blur, "shutter": job.shutter, "compat": s.compat, "integrator": s.integrator,
        "variant": job.variant, "view": s.view})
    settings["resolution_scale"] = s.resolution_scale  # no preset names it
    movie = job.movie or MovieSettings()
    return JobRecord(scene=scene_path(job.scene_path), settings=settings,
                     movie={"fps": movie.fps, "format": movie.format, "exposure": movie.exposure},
                     frames=[frames_spec(list(job.frames))], naming=job.frame_naming(), preprocessor=job.preprocessor)


def _job_record(job: RenderJob) -> JobRecord:
    """The job file this run leaves: the job's own (the CLI's, built from the folder's), or one
    describing the job, which extends the folder's plan when both describe the same sequence."""
    if job.record is not None:
        return job.record
    record = record_for_job(job)
    existing = None if job.restart else read_job(job.out)
    if existing is not None and (existing.scene, existing.settings, existing.naming) == (
            record.scene, record.settings, record.naming):
        record.frames = existing.with_frames(record.frames[0]).frames
        record.created, record.made_movie = existing.created, existing.made_movie
    return record


def _first_pose(job: RenderJob, pose_cache: dict):  # noqa: ANN202 - a PosedScene
    """The first frame's pose (for the fallback warnings too); a scene without a camera that is
    on fails here, not in every worker for every frame."""
    from bsdl.pose import pose
    from renderfarm.scene.translate import NO_CAMERA

    first = pose(job.scene, job.frames[0], compat=job.settings.compat, cache=pose_cache)
    if first.camera is None:
        raise RenderError(f"{job.scene_path}: {NO_CAMERA}")
    return first


def _check_first_frame(job: RenderJob, choice, first) -> None:  # noqa: ANN001 - a backend.Choice, a PosedScene
    """Check the first frame here, once per job, before any worker gets a frame: what would fail
    every frame in the workers fails now, as one RenderError naming the scene file and line. The
    path tracer's frame is translated and loaded (translate.check_frame: a material Mitsuba
    refuses); the whitted integrator needs a JIT variant and its texture tables (images read)."""
    from renderfarm.frame.render import frame_settings

    settings = frame_settings(job.scene, job.frames[0], job.settings, choice.variant, job.base_seed)
    if settings.denoise:
        # Checked while the workers start up (the import loads OIDN, ~0.1 s), before any frame
        # is handed out and before the job file records a job that cannot run.
        from renderfarm.frame.denoise import check_available

        check_available()
    try:
        if settings.integrator == "whitted":
            _check_whitted_frame(choice, first)
        else:
            _check_path_frame(job, choice, first, settings)
    except RenderError as err:
        raise RenderError(f"{job.scene_path}: {err}") from None


def _check_path_frame(job: RenderJob, choice, first, settings) -> None:  # noqa: ANN001
    from renderfarm.scene import backend
    from renderfarm.scene.translate import check_frame

    if isinstance(job.executor, InProcess):
        mi = job.executor.mi
    else:
        # The process's variant if it has one (one per process; what is checked does not depend
        # on it: the job's variant decides the materials through frame_settings), else the job's.
        mi = backend.activate(backend.active_choice() or choice)
    check_frame(first, settings, mi)


def _check_whitted_frame(choice, first) -> None:  # noqa: ANN001 - a backend.Choice, a PosedScene
    from renderfarm.scene.booga import texture_table

    if choice.variant == "scalar_rgb":
        raise RenderError("the whitted integrator needs Mitsuba's llvm or cuda variant, and this run has "
                          f"scalar_rgb{' (' + choice.warning + ')' if choice.warning else ''}; "
                          "`make setup` installs a libLLVM >= 17 for llvm")
    texture_table(first)


def choose_backend(job: RenderJob):  # noqa: ANN202 - a backend.Choice
    """The backend a run of `job` renders with (the dry run asks the same)."""
    from renderfarm.scene import backend

    return backend.require_active() if isinstance(job.executor, InProcess) else backend.choose(job.variant)


def _open_manifest(job: RenderJob) -> Manifest:
    manifest = Manifest(job.out, scene_path(job.scene_path))
    if job.moved_from is not None and manifest.recorded_scene == job.moved_from:
        manifest.recorded_scene = manifest.scene  # the scene file was moved: the job follows it (jobplan)
    if manifest.recorded_scene not in (None, manifest.scene):
        # Two scenes' frames in one folder would make one movie (the default folder is named
        # after the scene's file name only, so scenes/a/x.bsdl3 and scenes/b/x.bsdl3 meet).
        if not job.force:
            raise RenderError(f"{job.out} holds frames rendered from {manifest.recorded_scene}, not {manifest.scene}; "
                              f"render into another --out, or add --force to start the folder afresh")
        manifest.forget_all()
    elif job.restart and manifest.frames:
        manifest.forget_all()  # new settings: the old frames are no longer the job's
    return manifest


def _start_executor(job: RenderJob, choice, manifest: Manifest, pose_cache: dict,  # noqa: ANN001
                    emit: EventSink) -> Executor:
    """The job's executor, started: local workers are prestarted (they boot while the frames are
    fingerprinted), as many as frames are probably to render; frames rendered in this process
    share its pose cache."""
    from .messages import WorkerSetup

    spec = job.executor
    if isinstance(spec, InProcess):
        from .inline import InlineExecutor

        return InlineExecutor(job.scene, spec.mi, choice.variant, pose_cache)
    setup = WorkerSetup(scene_path(job.scene_path), job.preprocessor, choice.variant, choice.llvm_path,
                        spec.threads, scene=job.scene)
    if isinstance(spec, DaskCluster):
        from .dask_executor import DaskExecutor

        executor = DaskExecutor(setup, address=spec.address, local_workers=spec.local_workers,
                                shared_output=spec.shared_output, recycle_after=spec.recycle.after_frames,
                                recycle_growth=spec.recycle.growth_bytes, frame_timeout=spec.frame_timeout,
                                retries=job.retries)
        emit("executor", {"kind": "dask", "where": spec.address or f"local:{spec.local_workers}",
                          "dashboard": executor.dashboard_link})
        return executor
    from .local import LocalExecutor, default_workers

    count = spec.workers or default_workers(spec.threads)
    executor = LocalExecutor(setup, min(count, len(job.frames)), recycle_after=spec.recycle.after_frames,
                             recycle_growth=spec.recycle.growth_bytes, frame_timeout=spec.frame_timeout)
    # Frames already recorded as done probably need no worker at all.
    naming = job.frame_naming()
    unrecorded = sum(1 for f in job.frames
                     if getattr(manifest.frames.get(naming.filename(f)), "status", None) != "done")
    executor.prestart(count if job.force else min(count, unrecorded))
    return executor


def _render_frames(job: RenderJob, choice, manifest: Manifest, executor: Executor, pose_cache: dict,  # noqa: ANN001
                   first, emit: EventSink) -> FarmReport:  # noqa: ANN001 - first: the first frame's PosedScene
    from renderfarm.scene.translate import fallback_warnings

    from .messages import FrameTask
    from .runner import run

    settings = job.settings
    fingerprints = job_fingerprints(job, choice.variant, pose_cache)
    for warning in fallback_warnings(first, settings.integrator):
        emit("warning", {"message": warning, "source": "materials"})
    out_abs = str(job.out.resolve())
    naming = job.frame_naming()

    def task(f: float) -> FrameTask:  # named by runner.run, from the naming passed to it
        return FrameTask(f, out_abs, settings, job.motion_blur, job.shutter, job.base_seed)

    return run(list(job.frames), fingerprints, manifest, executor, task, force=job.force, retries=job.retries,
               on_event=emit, naming=naming)


def job_fingerprints(job: RenderJob, variant: str, pose_cache: dict | None = None,
                     frames: list[float] | None = None):  # noqa: ANN201 - a runner.FrameFingerprints
    """Each frame's fingerprint (of `frames`, default the job's) as a run of `job` on `variant`
    (the resolved Mitsuba variant) records it: what decides whether a frame on disk is current.
    Computed lazily, as they are asked for (runner.FrameFingerprints)."""
    from renderfarm.versions import versions

    from .runner import frame_fingerprints

    run_fp = {"variant": variant, "motion_blur": job.motion_blur,
              "shutter": job.shutter if job.motion_blur > 1 else None, "versions": versions()}
    return frame_fingerprints(job.scene, list(job.frames if frames is None else frames), job.settings, variant,
                              job.base_seed, run_fp, pose_cache)


def _done_frames(out: Path, frames: list[float] | None = None) -> list[tuple[float, Path]]:
    """(frame, EXR) of the output folder's finished frames (those of `frames` only, if given)."""
    done = Manifest(out).done_frames()
    if frames is not None:
        wanted = set(frames)
        done = [(f, p) for f, p in done if f in wanted]
    if not done:
        raise RenderError(f"{out}: no finished frames in its manifest"
                          + ("" if frames is None else " among the frames asked for"))
    return done


def beside(out: Path, suffix: str) -> Path:
    """A file or folder named after the output folder, beside it (`render/swing` -> render/swing.mp4
    with ".mp4"); by the folder's absolute path, so `--out .` works too."""
    folder = Path(out).resolve()
    return folder.parent / f"{folder.name}{suffix}"


def movie_path(out: Path, fmt: str) -> Path:
    """Where the job's movie goes: beside its output folder, named after it."""
    return beside(out, f".{fmt}")


def assemble_movie(out: Path, settings: MovieSettings | None = None, path: str | Path | None = None, *,
                   stale: list[float] = ()) -> MovieReport:
    """(Re)assemble the movie of output folder `out` from its job's frame plan (a folder made
    before job files: every frame its manifest records as done), written beside it as
    <out>.<format> unless `path` is given; always encoded (run_job re-encodes only on change).
    `settings` None: the job's movie settings; given for the job's own movie, they become the
    job's (a later render keeps them)."""
    record = read_job(out)
    if record is None:
        from renderfarm.io.movie import assemble

        settings = settings or MovieSettings()
        movie = Path(path) if path else movie_path(out, settings.format)
        return assemble(_done_frames(out), movie, settings)
    if settings is None:
        settings = MovieSettings(**record.movie)
    elif path is None:
        record.movie = {"fps": settings.fps, "format": settings.format, "exposure": settings.exposure}
    report = make_movie(out, record, settings, Manifest(out), path, reuse=False, stale=stale)
    if path is None:
        write_job(out, record)
    return report


def make_movie(out: Path, record: JobRecord, settings: MovieSettings, manifest: Manifest,
               path: str | Path | None = None, *, reuse: bool = True, stale: list[float] = ()) -> MovieReport:
    """The job's movie from its frame plan: every frame of the plan, in frame order; a frame of
    the plan that is not done is a gap named in a MovieError (unless settings.allow_gaps: then
    noted), never a changed step. A one-frame job gets a PNG still beside its EXR (tone-mapped as
    a movie frame) instead of a one-frame movie. With `reuse`, the movie is not encoded again when
    nothing it is made from changed (its frames' files and fingerprints, the movie settings, the
    target): record.made_movie remembers what it was made from. `stale`: frames of the plan that
    the job would render differently now; the movie shows them as they are, with a note."""
    import hashlib
    import json
    from dataclasses import asdict, replace

    from renderfarm.io.movie import MovieReport, assemble
    from renderfarm.io.stills import write_still

    plan = record.plan()
    done = dict(manifest.done_frames())
    present = [(f, done[f]) for f in plan if f in done]
    missing = [f for f in plan if f not in done]
    if not present:
        raise MovieError(f"{out}: none of the job's {len(plan)} frame(s) is finished: no movie")
    if missing:
        shown = ", ".join(f"{f:g}" for f in missing[:10]) + (f", ... ({len(missing)} in all)" if len(missing) > 10
                                                              else "")
        gap = f"{len(missing)} frame(s) of the job are missing: {shown}"
        if not settings.allow_gaps:
            raise MovieError(f"no movie: {gap}; render them with `{render_command(record.scene, out, missing)}`, "
                             "or allow gaps (--allow-gaps) to make the movie without them")
    still = len(plan) == 1
    target = Path(path) if path else (present[0][1].with_suffix(".png") if still
                                       else movie_path(out, settings.format))
    stats = {p: p.stat() for _, p in present}
    sources = [(f, str(p), getattr(manifest.frames.get(p.name), "fingerprint", None), stats[p].st_size,
                stats[p].st_mtime_ns) for f, p in present]
    digest = hashlib.sha256(json.dumps([sources, asdict(settings), str(target)]).encode()).hexdigest()[:24]
    stale_note = None
    if stale:
        shown = ", ".join(f"{f:g}" for f in stale[:10]) + (f", ... ({len(stale)} in all)" if len(stale) > 10 else "")
        stale_note = (f"{len(stale)} frame(s) of the job are stale (rendered before the scene or a setting changed): "
                      f"{shown}; `{render_command(record.scene, out)}` renders them again")
    made = record.made_movie or {}
    if reuse and made.get("digest") == digest and target.exists() and "report" in made:
        report = MovieReport(**{**made["report"], "path": target})
        report.notes = [n for n in (stale_note, "nothing changed since it was made: not encoded again") if n]
        return report
    if still:
        view = write_still(present[0][1], target, view=settings.view, exposure=settings.exposure)
        report = MovieReport(target, 1, 1, settings.fps, view=view, still=True)
    else:
        _drop_old_still(out, made)
        # Gaps are the plan's to find (above): the step between present frames says nothing.
        try:
            report = assemble(present, target, replace(settings, allow_gaps=True), plan_checked=True)
        except MovieError as err:
            if err.unreadable is None:
                raise
            again = render_command(record.scene, out, [err.unreadable], force=True)
            raise MovieError(f"{err}; render it again with `{again}`", err.unreadable) from None
        uneven = _uneven(plan)
        if uneven:
            report.notes.append(uneven)
        if missing:
            report.notes.insert(0, f"{gap}; the movie goes straight from each frame to the next one present")
    if stale_note:
        report.notes.insert(0, stale_note)
    record.made_movie = {"path": str(target), "digest": digest,
                         "report": {k: v for k, v in asdict(report).items() if k not in ("path", "notes")}}
    return report


def _drop_old_still(out: Path, made: dict) -> None:
    """The still a one-frame job wrote beside its EXR, once the job has grown into a movie: it
    was this job's picture, made here, and would now stand for one frame of many."""
    old = Path(made.get("path", ""))
    if made.get("report", {}).get("still") and old.suffix == ".png" and old.parent.resolve() == out.resolve():
        old.unlink(missing_ok=True)


def _uneven(plan: list[float]) -> str | None:
    """A note when the job's plan is not one evenly spaced run (its movie goes straight from each
    frame to the next one of the plan, whatever lies between)."""
    if len(plan) < 3:
        return None
    steps = {round(b - a, 9) for a, b in zip(plan, plan[1:])}
    if len(steps) == 1:
        return None
    return f"the job's frames are not evenly spaced ({frames_spec(plan)}): the movie shows them one after another"


def export_stills(out: Path, dest: str | Path | None = None, *, frames: list[float] | None = None,
                  view: str | None = None, exposure: float = 0.0, max_size: int | None = None) -> StillsReport:
    """PNG stills of the finished frames of the output folder `out` (all, or those of `frames`),
    one <EXR name>.png each in `dest` (default: <out>-stills beside `out`, <out>-thumbnails
    with `max_size`), through `view` (None: each frame's recorded view); with `max_size` they
    are thumbnails of at most that many pixels on the longer side."""
    from renderfarm.io.stills import write_stills

    done = _done_frames(out, frames)
    folder = Path(dest) if dest else beside(out, "-stills" if max_size is None else "-thumbnails")
    folder.mkdir(parents=True, exist_ok=True)
    return write_stills([(exr, folder / f"{exr.stem}.png") for _, exr in done], view=view, exposure=exposure,
                        max_size=max_size)

