"""The state of a render job, from its output folder alone: which frames of the plan are done and
current, stale, failed, missing or never rendered, the time spent and left, and the command that
finishes the job (`render-anim status OUT_DIR`, the viewer).

A frame is *current* when its manifest record is done, its file is intact (Manifest.intact: there,
an EXR, the size it was written with; an emptied or overwritten file is *missing*, said to be
damaged) and its recorded fingerprint is the one a run of the job would record now
(job.job_fingerprints: the scene file as it is now, parsed, and the job file's settings); a done frame with another fingerprint is
*stale* (the scene or a setting changed since). Checking that parses the scene and poses every
done frame (~0.3 ms a frame with the pose plan); `check_current=False` reports the manifest
alone. A folder without a job file (made before job files, or its job file was removed: the
frames' names tell which) has no settings to compare with: it is reported by its manifest alone,
its plan is the frames the manifest records, and the status says so.

A render (or denoise) that holds the folder's lock (farm.folderlock) is reported as running: its
frames in progress are not told from the ones not started (nothing records them until they are
done), the job is not complete while it runs, and the finishing command is offered for after it
ends (run now, it would be refused: the folder is in use).
"""

from __future__ import annotations

import math
import re
import shlex
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from renderfarm.errors import RenderError

from .folderlock import LockHolder, lock_holder
from .jobfile import JobRecord, frames_spec, job_path, read_job, render_command
from .manifest import EXR_MAGIC, JOURNAL_NAME, MANIFEST_NAME, FrameRecord, Manifest

STATES = ("done", "stale", "failed", "missing", "never")
# Words for the states in the text summary.
_STATE_WORDS = {"done": "done", "stale": "stale", "failed": "failed", "missing": "missing", "never": "never rendered"}
MAX_LISTED_FAILURES = 12  # failed frames listed one a line in the text; the rest are counted
MAX_ERROR_CHARS = 160  # of a failure's reason on its line (the JSON has all of it)
DAMAGED = "the file is damaged"  # how a missing frame's error starts when its file is there but not intact
_LEGACY_NAME = re.compile(r"frame_[+-]\d+\.\d+\.exr")  # frames.frame_stem's names: folders before job files
_HOLDER_COMMAND = re.compile(r"\(pid \d+: (.*)\)\s*$", re.S)  # the command in output_lock's holder text


@dataclass
class FrameState:
    """One frame of the job: its value, file name (in the output folder) and state (STATES), with
    what the manifest recorded about its last render, if any."""

    frame: float
    file: str
    state: str  # "done" (current), "stale", "failed", "missing" (recorded done, file gone or damaged), "never"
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
    when the job is complete); `problems` says what could not be checked, and why; `running` is the
    render holding the folder now, if any; `unchecked` says in a few words why done frames could not
    be compared with what the job renders now (None when they were)."""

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
    running: LockHolder | None = None
    unchecked: str | None = None
    scene_gone: bool = False  # the job's scene file is not where the job says: not complete, no command

    @property
    def complete(self) -> bool:
        """Every frame of the plan is done and current (as far as could be checked: see problems),
        and no render is running in the folder (it may still rewrite frames, or the movie)."""
        return (self.running is None and not self.scene_gone
                and all(self.counts.get(state, 0) == 0 for state in STATES if state != "done"))

    def to_json(self) -> dict[str, Any]:
        """The status as a JSON object: the summary, then every frame."""
        return {"out": str(self.out), "scene": self.scene, "variant": self.variant, "complete": self.complete,
                "total": len(self.frames), "counts": dict(self.counts), "seconds_spent": self.seconds_spent,
                "seconds_left": self.seconds_left, "seconds_per_frame": self.seconds_per_frame,
                "workers": self.workers, "finish_command": self.finish_command, "problems": list(self.problems),
                "running": _running_json(self.running), "current_unknown": self.unchecked,
                "job": self.record.to_json() if self.record is not None else None,
                "frames": [f.to_json() for f in self.frames]}

    def text(self) -> str:
        """A readable summary: the counts, each failed frame with its reason, which frames are
        stale, missing or never rendered, the time spent and left, the command that finishes."""
        lines = [f"{self.out}: {len(self.frames)} frame(s) in the plan"
                 + (f", scene {self.scene}" if self.scene else "")
                 + (f", variant {self.variant}" if self.variant else "")]
        # While a render runs, a frame without a record may be the one it is rendering now (only a
        # finished frame is recorded): "never rendered" would say more than is known.
        words = {**_STATE_WORDS, "never": "not rendered yet"} if self.running is not None else _STATE_WORDS
        lines.append("  " + ", ".join(f"{self.counts.get(s, 0)} {words[s]}" for s in STATES))
        if self.running is not None:
            lines.append(f"{_running_text(self.running)}: frames not done yet may be rendering now")
        failed = [f for f in self.frames if f.state == "failed"]
        if failed:
            lines.append("failed:")
            for f in failed[:MAX_LISTED_FAILURES]:
                lines.append(f"  frame {f.frame:g} ({f.file}): {_one_line(f.error or 'no reason recorded')}")
            if len(failed) > MAX_LISTED_FAILURES:
                lines.append(f"  ... and {len(failed) - MAX_LISTED_FAILURES} more (--json lists them all)")
        damaged = {f.frame for f in self.frames if f.state == "missing" and (f.error or "").startswith(DAMAGED)}
        for state, why, frames in (
                ("stale", "scene or settings changed since they were rendered", None),
                ("missing", "recorded as done, but the file is gone",
                 [f.frame for f in self.frames if f.state == "missing" and f.frame not in damaged]),
                ("missing", "recorded as done, but the file is damaged: empty, truncated or not an EXR",
                 sorted(damaged)),
                ("never", "in progress or waiting, in the running render" if self.running is not None else "",
                 None)):
            frames = [f.frame for f in self.frames if f.state == state] if frames is None else frames
            if frames:
                lines.append(f"{words[state]}{' (' + why + ')' if why else ''}: {_spec(frames)}")
        lines.append(f"time spent: {format_duration(self.seconds_spent)} of frame rendering")
        todo = len(self.frames) - self.counts.get("done", 0)
        if todo == 0 and self.running is not None:
            lines.append("every frame is done, but the render still running may rewrite frames or the movie")
        elif todo == 0 and self.unchecked:
            lines.append(f"every frame is done; whether they are current is unknown: {self.unchecked}")
        elif todo == 0:
            lines.append("complete: every frame is done and current")
        elif self.seconds_left is None:
            lines.append(f"time left: unknown for {todo} frame(s) (no frame time measured yet)")
        else:
            lines.append(f"time left: about {format_duration(self.seconds_left)} for {todo} frame(s) "
                         f"(at the measured {self.seconds_per_frame:.2f} s a frame, {self.workers} worker(s))")
        if self.finish_command and self.running is not None:
            # Not a command to run now: it would be refused while the folder is in use.
            lines.append("wait for that render to end (it may finish the job itself); if frames are still left "
                         f"then, finish the job with: {self.finish_command}")
        elif self.finish_command:
            lines.append(f"finish the job with: {self.finish_command}")
        lines.extend(f"note: {p}" for p in self.problems)
        return "\n".join(lines)


def _running_json(holder: LockHolder | None) -> dict[str, Any] | None:
    """The render holding the folder as JSON: pid, since (ISO 8601 UTC) and the holder's text."""
    if holder is None:
        return None
    since = None if holder.since is None else time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(holder.since))
    return {"pid": holder.pid, "since": since, "holder": holder.text}


def _running_text(holder: LockHolder) -> str:
    """"a render is running (pid N, since TIME, D ago: COMMAND)", as much of it as is known."""
    facts = [f"pid {holder.pid}"] if holder.pid is not None else []
    if holder.since is not None:
        ago = format_duration(max(0.0, time.time() - holder.since))
        facts.append(f"since {time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(holder.since))}, {ago} ago")
    match = _HOLDER_COMMAND.search(holder.text)
    facts.append(match.group(1) if match else holder.text)
    return f"a render is running in this folder ({', '.join(facts)})"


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
    if not out.exists():
        raise RenderError(f"{out} does not exist")
    if not out.is_dir():
        raise RenderError(f"{out} is not a folder (a render folder holds {job_path(out).name} and {MANIFEST_NAME})")
    if not is_render_folder(out):
        raise RenderError(f"{out}: not a render folder (no {job_path(out).name} or {MANIFEST_NAME} in it)")
    running = lock_holder(out)  # before the manifest is read: a render that ends in between is not missed
    record = read_job(out)
    manifest = Manifest(out)
    problems: list[str] = []
    scene = record.scene if record is not None else manifest.recorded_scene
    no_job_file = None
    if record is not None:
        naming = record.naming
        plan = record.plan()
    else:
        plan = sorted({rec.frame for rec in manifest.frames.values()})
        no_job_file = len(problems)
        problems.append(f"{out} has no {job_path(out).name} ({_why_no_job_file(manifest)}): its plan is the "
                        "frames its manifest records, its settings are unknown, so stale frames cannot be told "
                        "from current ones")
        naming = None
    records = _records_by_frame(manifest, plan, naming)
    variant = None
    current: dict[float, str] | None = None
    if record is None:
        unchecked: str | None = f"the folder has no {job_path(out).name} to compare with"
    elif not check_current:
        unchecked = "not checked"
    else:
        candidates = [f for f, (_, rec) in records.items() if rec is not None and rec.status == "done"]
        variant, current, unchecked = _current_fingerprints(record, out, candidates, problems)
    frames = [_frame_state(manifest, f, name, rec, current) for f, (name, rec) in records.items()]
    status = _summarize(out, scene, record, variant, frames, problems, workers)
    status.running, status.unchecked = running, unchecked
    if record is not None and not Path(record.scene).exists():
        # A command naming the lost file would fail; the job follows the scene at its new path.
        status.finish_command = None
        status.scene_gone = True
        problems.append(f"to go on, give the scene's new path: `render-anim NEW/PATH/{Path(record.scene).name} "
                        f"--out {shlex.quote(str(out.resolve()))}` (the job follows a moved scene)")
    if no_job_file is not None and status.finish_command:
        problems[no_job_file] += ", and the command below renders with the default settings"
    return status


def _why_no_job_file(manifest: Manifest) -> str:
    """Why a render folder has no job file, as its frames' names tell: the legacy names
    (frame_+000012.500000.exr) are those of folders made before job files; a job file's naming
    (swing.0012.exr) came with job files, so such a folder's job file was removed."""
    names = list(manifest.frames)
    if names and all(_LEGACY_NAME.fullmatch(name) for name in names):
        return "made before job files"
    if names:
        return f"it was removed: frame names such as {min(names)} are those of a job with a job file"
    return "made before job files, or it was removed"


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
                          problems: list[str]) -> tuple[str | None, dict[float, str] | None, str | None]:
    """(the resolved variant, each of `frames`' fingerprint as a run of the job would record it
    now, None), or (variant or None, None, why in a few words) with the whole reason in `problems`
    when the scene cannot be read."""
    import bsdl
    from renderfarm.scene import backend

    from .job import job_fingerprints, job_for_record

    try:
        variant = backend.choose(record.settings.get("variant") or "auto").variant
    except RenderError as err:
        problems.append(f"the job's variant cannot be used here ({err}): stale frames cannot be told from current "
                        "ones; done frames are reported by the manifest alone")
        return None, None, "the job's variant cannot be used here"
    if not frames:
        return variant, {}, None
    unknown = "whether done frames are current is unknown (they are reported by the manifest alone)"
    path = Path(record.scene)
    if not path.is_file():
        problems.append(f"the scene {path} is gone: {unknown}")
        return variant, None, f"the scene {path} is gone"
    try:
        scene = bsdl.parse(path, preprocessor=record.preprocessor)
        job = job_for_record(record, scene, out, frames=frames, movie=None)
        fingerprints = job_fingerprints(job, variant, {}, frames)
        return variant, {f: fingerprints[f] for f in frames}, None
    except bsdl.BSDLError as err:
        problems.append(f"the scene {path} no longer parses ({_one_line(err.format(), 300)}): {unknown}")
        why = f"the scene {path} no longer parses"
    except RecursionError:
        problems.append(f"the scene {path} is too deeply nested to process: {unknown}")
        why = f"the scene {path} is too deeply nested to process"
    except (RenderError, OSError, ValueError) as err:
        problems.append(f"the frames of {path} cannot be fingerprinted ({_one_line(str(err), 300)}): {unknown}")
        why = f"the frames of {path} cannot be fingerprinted"
    return variant, None, why


def _frame_state(manifest: Manifest, frame: float, name: str, rec: FrameRecord | None,
                 current: dict[float, str] | None) -> FrameState:
    if rec is None:
        return FrameState(frame, name, "never")
    error = None
    if rec.status != "done":
        state = "failed"  # "failed", or a status this version does not know: not done either way
        error = rec.error if rec.error is not None or rec.status == "failed" else f"recorded with status {rec.status!r}"
    elif not (manifest.folder / name).exists():
        state = "missing"
    elif not manifest.intact(name):
        # Emptied or overwritten since it was written: the movie cannot use it, a run renders it again.
        state, error = "missing", f"{DAMAGED}: {_damage(manifest.folder / name, rec)}"
    elif current is not None and frame in current and current[frame] != rec.fingerprint:
        state = "stale"
    else:
        state = "done"
    return FrameState(frame, name, state, rec.seconds, rec.spp, rec.seed, error, rec.fingerprint)


def _damage(path: Path, rec: FrameRecord) -> str:
    """What is wrong with a frame file Manifest.intact refused, in a few words."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            magic = fh.read(len(EXR_MAGIC))
    except OSError as err:
        return f"it cannot be read ({err.strerror or err})"
    if size == 0:
        return "it is empty"
    if magic != EXR_MAGIC:
        return "it is not an EXR"
    if rec.bytes is not None and rec.bytes != size:
        return f"it is {size} bytes, {rec.bytes} when it was written (truncated or overwritten)"
    return "it is not as it was written"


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
        # The folder as an absolute path: the command runs from any directory (`status .` or
        # `status j7` gave `--out .`, `--out j7`, which render elsewhere when run from another one).
        command = render_command(scene, out.resolve(), None if everything else todo)
    return JobStatus(out, scene, record, variant, frames, counts, spent, left, command, problems, workers, per_frame)
