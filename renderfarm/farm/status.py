"""The state of a render job, from its output folder alone: which frames of the plan are done and
current, stale, failed, missing or never rendered, the time spent and left, and the command that
finishes the job (`render-anim status OUT_DIR`, the viewer).

A frame is *current* when its manifest record is done, its file exists and its recorded
fingerprint is the one a run of the job would record now (job.job_fingerprints: the scene file
as it is now, parsed, and the job file's settings); a done frame with another fingerprint is
*stale* (the scene or a setting changed since). Checking that parses the scene and poses every
done frame (~0.3 ms a frame with the pose plan); `check_current=False` reports the manifest
alone. A folder made before job files has no settings to compare with: it is reported by its
manifest alone, its plan is the frames the manifest records, and the status says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from renderfarm.errors import RenderError

from .jobfile import JobRecord, frames_spec, job_path, read_job, render_command
from .manifest import JOURNAL_NAME, MANIFEST_NAME, FrameRecord, Manifest

STATES = ("done", "stale", "failed", "missing", "never")
# Words for the states in the text summary.
_STATE_WORDS = {"done": "done", "stale": "stale", "failed": "failed", "missing": "missing", "never": "never rendered"}
MAX_LISTED_FAILURES = 12  # failed frames listed one a line in the text; the rest are counted
MAX_ERROR_CHARS = 160  # of a failure's reason on its line (the JSON has all of it)


@dataclass
class FrameState:
    """One frame of the job: its value, file name (in the output folder) and state (STATES), with
    what the manifest recorded about its last render, if any."""

    frame: float
    file: str
    state: str  # "done" (current), "stale", "failed", "missing" (recorded done, file gone), "never"
    seconds: float | None = None
    spp: int | None = None
    seed: int | None = None
    error: str | None = None
    fingerprint: str | None = None  # the recorded one

    def to_json(self) -> dict[str, Any]:
        """The frame as a JSON object (every field)."""
        return {"frame": self.frame, "file": self.file, "state": self.state, "seconds": self.seconds,
                "spp": self.spp, "seed": self.seed, "error": self.error, "fingerprint": self.fingerprint}


@dataclass
class JobStatus:
    """Where a job stands (see the module docstring). `counts` has every state of STATES;
    `seconds_left` is the frames still to render at the measured mean frame time over `workers`
    (None when no frame time was measured); `finish_command` renders every frame not done (None
    when the job is complete); `problems` says what could not be checked, and why."""

    out: Path
    scene: str | None
    record: JobRecord | None
    variant: str | None  # the resolved Mitsuba variant the fingerprints were computed for
    frames: list[FrameState]
    counts: dict[str, int]
    seconds_spent: float
    seconds_left: float | None
    finish_command: str | None
    problems: list[str]
    workers: int = 1  # what seconds_left assumes
    seconds_per_frame: float | None = None  # the measured mean it assumes

    @property
    def complete(self) -> bool:
        """Every frame of the plan is done and current (as far as could be checked: see problems)."""
        return all(self.counts.get(state, 0) == 0 for state in STATES if state != "done")

    def to_json(self) -> dict[str, Any]:
        """The status as a JSON object: the summary, then every frame."""
        return {"out": str(self.out), "scene": self.scene, "variant": self.variant, "complete": self.complete,
                "total": len(self.frames), "counts": dict(self.counts), "seconds_spent": self.seconds_spent,
                "seconds_left": self.seconds_left, "seconds_per_frame": self.seconds_per_frame,
                "workers": self.workers, "finish_command": self.finish_command, "problems": list(self.problems),
                "job": self.record.to_json() if self.record is not None else None,
                "frames": [f.to_json() for f in self.frames]}

    def text(self) -> str:
        """A readable summary: the counts, each failed frame with its reason, which frames are
        stale, missing or never rendered, the time spent and left, the command that finishes."""
        lines = [f"{self.out}: {len(self.frames)} frame(s) in the plan"
                 + (f", scene {self.scene}" if self.scene else "")
                 + (f", variant {self.variant}" if self.variant else "")]
        lines.append("  " + ", ".join(f"{self.counts.get(s, 0)} {_STATE_WORDS[s]}" for s in STATES))
        failed = [f for f in self.frames if f.state == "failed"]
        if failed:
            lines.append("failed:")
            for f in failed[:MAX_LISTED_FAILURES]:
                lines.append(f"  frame {f.frame:g} ({f.file}): {_one_line(f.error or 'no reason recorded')}")
            if len(failed) > MAX_LISTED_FAILURES:
                lines.append(f"  ... and {len(failed) - MAX_LISTED_FAILURES} more (--json lists them all)")
        for state, why in (("stale", "scene or settings changed since they were rendered"),
                           ("missing", "recorded as done, but the file is gone"), ("never", "")):
            frames = [f.frame for f in self.frames if f.state == state]
            if frames:
                lines.append(f"{_STATE_WORDS[state]}{' (' + why + ')' if why else ''}: {_spec(frames)}")
        lines.append(f"time spent: {format_duration(self.seconds_spent)} of frame rendering")
        todo = len(self.frames) - self.counts.get("done", 0)
        if todo == 0:
            lines.append("complete: every frame is done and current")
        elif self.seconds_left is None:
            lines.append(f"time left: unknown for {todo} frame(s) (no frame time measured yet)")
        else:
            lines.append(f"time left: about {format_duration(self.seconds_left)} for {todo} frame(s) "
                         f"(at the measured {self.seconds_per_frame:.2f} s a frame, {self.workers} worker(s))")
        if self.finish_command:
            lines.append(f"finish the job with: {self.finish_command}")
        lines.extend(f"note: {p}" for p in self.problems)
        return "\n".join(lines)


def _one_line(text: str, limit: int = MAX_ERROR_CHARS) -> str:
    """A reason on one line: whitespace runs (newlines too) become one space, cut at `limit`."""
    flat = " ".join(text.split())
    return flat if len(flat) <= limit else flat[:limit - 3].rstrip() + "..."


def _spec(frames: list[float], limit: int = 200) -> str:
    """The frames as a compact spec (cut short, with the count, when it is long)."""
    spec = frames_spec(frames)
    return spec if len(spec) <= limit else f"{spec[:limit].rsplit(',', 1)[0]},... ({len(frames)} frames)"


def format_duration(seconds: float) -> str:
    """A duration for people: 12.3 s, 4 min 05 s, 2 h 07 min."""
    if seconds < 60:
        return f"{seconds:.1f} s"
    minutes, secs = divmod(round(seconds), 60)
    if minutes < 60:
        return f"{minutes} min {secs:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


def is_render_folder(out: Path) -> bool:
    """True if `out` holds a job file or a manifest (a folder some render wrote into)."""
    out = Path(out)
    return out.is_dir() and any((out / name).exists() for name in (job_path(out).name, MANIFEST_NAME, JOURNAL_NAME))


def job_status(out: Path, *, check_current: bool = True, workers: int | None = None) -> JobStatus:
    """The status of the job in output folder `out` (see the module docstring). `check_current`
    compares done frames' fingerprints with what the job renders now (parsing the scene);
    `workers` is what the time left assumes (default: a local render's default, one a core).
    Raises RenderError if `out` is not a render folder or its job file or manifest is unreadable."""
    out = Path(out)
    if not is_render_folder(out):
        raise RenderError(f"{out}: not a render folder (no {job_path(out).name} or {MANIFEST_NAME} in it)")
    record = read_job(out)
    manifest = Manifest(out)
    problems: list[str] = []
    scene = record.scene if record is not None else manifest.recorded_scene
    if record is not None:
        naming = record.naming
        plan = record.plan()
    else:
        plan = sorted({rec.frame for rec in manifest.frames.values()})
        problems.append(f"{out} has no {job_path(out).name} (rendered before job files): its plan is the frames "
                        "its manifest records, its settings are unknown, so stale frames cannot be told from "
                        "current ones and the command below renders with the default settings")
        naming = None
    records = _records_by_frame(manifest, plan, naming)
    variant = None
    current: dict[float, str] | None = None
    if check_current and record is not None:
        candidates = [f for f, (_, rec) in records.items() if rec is not None and rec.status == "done"]
        variant, current = _current_fingerprints(record, out, candidates, problems)
    frames = [_frame_state(out, f, name, rec, current) for f, (name, rec) in records.items()]
    return _summarize(out, scene, record, variant, frames, problems, workers)


def _records_by_frame(manifest: Manifest, plan: list[float], naming: Any) -> dict[float, tuple[str, FrameRecord | None]]:
    """(file name, manifest record or None) of each frame of the plan, then of any frame the
    manifest records outside it (its files are in the folder too), in frame order."""
    by_name = manifest.frames
    by_frame = {rec.frame: (name, rec) for name, rec in by_name.items()}
    out: dict[float, tuple[str, FrameRecord | None]] = {}
    for f in plan:
        if naming is not None:
            name = naming.filename(f)
            out[f] = (name, by_name.get(name))
        else:
            out[f] = by_frame[f]
    for f, (name, rec) in by_frame.items():
        out.setdefault(f, (name, rec))
    return dict(sorted(out.items()))


def _current_fingerprints(record: JobRecord, out: Path, frames: list[float],
                          problems: list[str]) -> tuple[str | None, dict[float, str] | None]:
    """(the resolved variant, each of `frames`' fingerprint as a run of the job would record it
    now), or (variant or None, None) with the reason in `problems` when the scene cannot be read."""
    import bsdl
    from renderfarm.scene import backend

    from .job import job_fingerprints, job_for_record

    try:
        variant = backend.choose(record.settings.get("variant") or "auto").variant
    except RenderError as err:
        problems.append(f"the job's variant cannot be used here ({err}): stale frames cannot be told from current "
                        "ones; done frames are reported by the manifest alone")
        return None, None
    if not frames:
        return variant, {}
    unknown = "whether done frames are current is unknown (they are reported by the manifest alone)"
    path = Path(record.scene)
    if not path.is_file():
        problems.append(f"the scene {path} is gone: {unknown}")
        return variant, None
    try:
        scene = bsdl.parse(path, preprocessor=record.preprocessor)
        job = job_for_record(record, scene, out, frames=frames, movie=None)
        fingerprints = job_fingerprints(job, variant, {}, frames)
        return variant, {f: fingerprints[f] for f in frames}
    except bsdl.BSDLError as err:
        problems.append(f"the scene {path} no longer parses ({_one_line(err.format(), 300)}): {unknown}")
    except RecursionError:
        problems.append(f"the scene {path} is too deeply nested to process: {unknown}")
    except (RenderError, OSError, ValueError) as err:
        problems.append(f"the frames of {path} cannot be fingerprinted ({_one_line(str(err), 300)}): {unknown}")
    return variant, None


def _frame_state(out: Path, frame: float, name: str, rec: FrameRecord | None,
                 current: dict[float, str] | None) -> FrameState:
    if rec is None:
        return FrameState(frame, name, "never")
    if rec.status != "done":
        state = "failed"  # "failed", or a status this version does not know: not done either way
    elif not (out / name).exists():
        state = "missing"
    elif current is not None and frame in current and current[frame] != rec.fingerprint:
        state = "stale"
    else:
        state = "done"
    error = rec.error if state == "failed" else None
    if state == "failed" and error is None and rec.status != "failed":
        error = f"recorded with status {rec.status!r}"
    return FrameState(frame, name, state, rec.seconds, rec.spp, rec.seed, error, rec.fingerprint)


def _summarize(out: Path, scene: str | None, record: JobRecord | None, variant: str | None,
               frames: list[FrameState], problems: list[str], workers: int | None) -> JobStatus:
    counts = dict.fromkeys(STATES, 0)
    for f in frames:
        counts[f.state] += 1
    spent = sum(f.seconds or 0.0 for f in frames)
    # The rate of the current frames; else of any rendered ones (other settings: rougher).
    measured = [f.seconds for f in frames if f.state == "done" and f.seconds] or \
               [f.seconds for f in frames if f.state in ("stale", "missing") and f.seconds]
    per_frame = sum(measured) / len(measured) if measured else None
    todo = [f.frame for f in frames if f.state != "done"]
    if workers is None:
        from .local import default_workers

        workers = default_workers()
    workers = max(1, min(workers, len(todo) or 1))
    if not todo:
        left: float | None = 0.0
    elif per_frame is None:
        left = None
    else:
        left = math.ceil(len(todo) / workers) * per_frame  # whole rounds: a frame is one worker's
    command = None
    if todo and scene:
        everything = record is not None and set(todo) == set(record.plan())
        command = render_command(scene, out, None if everything else todo)
    return JobStatus(out, scene, record, variant, frames, counts, spent, left, command, problems, workers, per_frame)
