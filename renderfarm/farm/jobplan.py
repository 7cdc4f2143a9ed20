"""How a run's options meet the output folder's job file (farm.jobfile): which settings, frames
and names this run renders with, or why it must not.

    plan = plan_run(RunRequest(scene="swing.bsdl3", out=Path("render/swing"), ...), default_frames)
    job = job_for_record(plan.record, parsed, out, plan.frames, restart=plan.restart, ...)

The rules, in order:
- A new folder: the options' settings, the frames asked (else the scene's window), names for
  them (sub-frame names if one is fractional). A folder rendered before job files (a manifest,
  no job.json) keeps its frames' names (the legacy ones, or the default ones its records show)
  and its frames are its plan.
- The job's folder: its settings, with the movie options given recorded. A sequence setting
  given that would render the frames differently, a `--name` other than the job's, or a frame
  the job's names cannot hold (a fractional frame in a job of whole-frame names) would mix two
  sequences in one: refused with the list, or with `force` the job starts afresh with the new
  settings and renders every frame of its plan again (the plan stays, with the frames asked).
- Another scene's folder: refused, or afresh with `force`. A job whose scene file is gone
  follows the scene given (the file was moved): frames whose pose did not change stay current.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from renderfarm.errors import RenderError

from .frames import parse_frames
from .jobfile import JobRecord, frames_spec, read_job, scene_path
from .manifest import Manifest
from .naming import LEGACY_NAMING, FrameNaming, default_naming

DEFAULT_MOVIE = {"fps": 24.0, "format": "mp4", "exposure": 0.0}


@dataclass(frozen=True, slots=True)
class RunRequest:
    """What a run asks for: `settings` holds every SEQUENCE_KEY as the options give them (their
    defaults included), `given` the keys given explicitly; `frames_spec` None: the job's plan (or
    the scene's window); `naming` the --name pattern, if given; `movie` the movie options given."""

    scene: str
    out: Path
    settings: dict[str, Any]
    given: frozenset[str] = frozenset()
    frames_spec: str | None = None
    naming: FrameNaming | None = None
    movie: dict[str, Any] = field(default_factory=dict)
    force: bool = False
    preprocessor: str = "auto"


@dataclass(slots=True)
class RunPlan:
    """What the run renders: the job file as it leaves it (`record`), the frames to render,
    whether the job starts afresh (the manifest forgets its frames, all render), the scene path a
    moved job was made from, and notes for the user."""

    record: JobRecord
    frames: list[float]
    restart: bool = False
    moved_from: str | None = None
    notes: list[str] = field(default_factory=list)


def plan_run(request: RunRequest, default_frames: Callable[[], list[float]]) -> RunPlan:
    """The plan of a run (module docstring); RenderError where the run would mix sequences."""
    out = Path(request.out)
    scene = scene_path(request.scene)
    existing = read_job(out)
    asked = parse_frames(request.frames_spec) if request.frames_spec is not None else None
    moved_from = None
    notes: list[str] = []
    if existing is not None and existing.scene != scene:
        if not Path(existing.scene).exists():
            moved_from, existing.scene = existing.scene, scene
            notes.append(f"the job's scene {moved_from} is gone: the job follows {scene} now (its frames stay "
                         "current where the scene's file name and what it poses did not change)")
        elif not request.force:
            raise RenderError(f"{out} holds frames rendered from {existing.scene}, not {scene}; render into "
                              "another --out, or add --force to render the job's frames from this scene")
        else:
            # The job goes on with another scene (a copy, a new version): its plan and settings stay,
            # every frame renders again.
            notes.append(f"the job's scene was {existing.scene}: it renders {scene} now")
            return _restart(request, existing, scene, asked, request.naming, [], notes)
    if existing is None:
        manifest = Manifest(out)
        if manifest.frames and manifest.recorded_scene not in (None, scene) and not request.force:
            raise RenderError(f"{out} holds frames rendered from {manifest.recorded_scene}, not {scene}; render "
                              "into another --out, or add --force to start the folder afresh")
        legacy = manifest if manifest.frames and manifest.recorded_scene in (None, scene) else None
        plan = _fresh(request, scene, asked, default_frames, legacy_manifest=legacy)
        plan.restart = bool(manifest.frames) and legacy is None  # another scene's frames, forced
        return plan
    return _existing(request, existing, asked, moved_from, notes)


def _existing(request: RunRequest, job: JobRecord, asked: list[float] | None, moved_from: str | None,
              notes: list[str]) -> RunPlan:
    """A run into the job's own folder (plan_run's second rule)."""
    overrides = {key: request.settings[key] for key in request.given}
    differences = job.differences(overrides)
    if request.naming is not None and request.naming.pattern != job.naming.pattern:
        differences.append(f"--name: the job's frames are named {job.naming.pattern}, this run asks for "
                           f"{request.naming.pattern}")
    unfit = [f for f in asked or [] if not job.naming.holds(f)]
    if unfit:
        differences.append(f"--frames: frame {unfit[0]:g} needs names with decimals; the job names its frames "
                           f"{job.naming.describe()} (a sequence holds one kind of name)")
    job.movie.update(request.movie)
    if not differences:
        frames = job.plan() if asked is None else asked
        before = set(job.plan())
        record = job.with_frames(request.frames_spec or frames_spec(frames))
        added = sorted(set(record.plan()) - before)
        if added:
            notes.append(f"{frames_spec(added)} join{'s' if len(added) == 1 else ''} the job's plan, now "
                         f"{len(record.plan())} frame(s)")
        return RunPlan(record, frames, moved_from=moved_from, notes=notes)
    if not request.force:
        raise RenderError(f"{request.out} is a job with other settings; this run would mix two in one sequence:\n  "
                          + "\n  ".join(differences) + "\nleave these options out to render with the job's "
                          "settings, render into another --out, or add --force to render the whole job again "
                          "with the new ones")
    # A new --name, or the job's own naming widened to the frames it could not hold.
    plan = _restart(request, job, job.scene, asked, request.naming or (job.naming if unfit else None), differences,
                    notes)
    plan.moved_from = moved_from
    return plan


def _restart(request: RunRequest, job: JobRecord, scene: str, asked: list[float] | None,
             naming: FrameNaming | None, differences: list[str], notes: list[str]) -> RunPlan:
    """The job afresh (forced): its settings with the overrides given, its plan with the frames
    asked, every frame rendered again; `naming` (a new one, or the job's for frames it cannot
    hold) decided for the whole plan, else the job's own."""
    overrides = {key: request.settings[key] for key in request.given}
    plan = sorted(set(job.plan()) | set(asked or []))
    names = naming.for_frames(plan) if naming is not None else job.naming
    record = JobRecord(scene, {**job.settings, **overrides}, {**job.movie, **request.movie}, [frames_spec(plan)],
                       names, request.preprocessor, created=job.created)
    why = f" ({'; '.join(differences)})" if differences else ""
    notes.append(f"the job starts afresh{why}: all {len(plan)} frame(s) of its plan are rendered again")
    if names != job.naming:
        notes.append(f"the frames named {job.naming.describe()} stay in the folder, outside the job")
    return RunPlan(record, plan, restart=True, notes=notes)


def _fresh(request: RunRequest, scene: str, asked: list[float] | None, default_frames: Callable[[], list[float]],
           legacy_manifest: Manifest | None) -> RunPlan:
    """A new job (plan_run's first rule); `legacy_manifest`: the manifest of a folder rendered
    before job files, whose frames keep their names and are the plan."""
    naming = request.naming
    notes = []
    if legacy_manifest is not None:
        # Its recorded frames are its plan, with the frames asked for.
        recorded = sorted({rec.frame for rec in legacy_manifest.frames.values()})
        frames = recorded if asked is None else asked
        plan = sorted(set(recorded) | set(frames))
        if len(plan) > len(recorded):
            notes.append(f"{frames_spec(sorted(set(plan) - set(recorded)))} join the frames the folder holds, "
                         f"now {len(plan)} frame(s)")
        if naming is None:
            naming = infer_naming(legacy_manifest, Path(request.scene).stem)
        specs = [frames_spec(plan)]
    else:
        frames = default_frames() if asked is None else asked
        naming = (naming or default_naming(Path(request.scene).stem)).for_frames(frames)
        specs = [request.frames_spec or frames_spec(frames)]
    record = JobRecord(scene, dict(request.settings), {**DEFAULT_MOVIE, **request.movie}, specs, naming,
                       request.preprocessor)
    return RunPlan(record, frames, notes=notes)


def infer_naming(manifest: Manifest, scene_stem: str) -> FrameNaming:
    """The naming a folder's recorded frames have, for a folder without its job file: the legacy
    names (made before job files) or the default ones of the scene; RenderError for any other
    (a `--name` the lost job file knew)."""
    records = list(manifest.frames.values())
    frames = [rec.frame for rec in records]
    for naming in (LEGACY_NAMING, default_naming(scene_stem).for_frames(frames)):
        if all(rec.file == naming.filename(rec.frame) for rec in records):
            return naming
    example = records[0].file
    raise RenderError(f"{manifest.folder} has frames named like {example} but no job.json saying how: restore "
                      "its job.json, give the names with --name, or render into another --out")
