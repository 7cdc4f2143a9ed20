"""The job file: `job.json` in an output folder, the settings every frame of its sequence shares.

The first render into a folder writes it; later runs into the folder render with its settings
unless an option overrides one, and an override that would mix two settings in one sequence is
refused with the list of differences (`--force` starts the job afresh with the new settings). So
the command that re-renders a frame never has to repeat the job's options: `render-anim SCENE
--frames 12:14 --out render/x` renders exactly as the first run did.

    {"format": 1, "scene": "/abs/scenes/swing.bsdl3", "created": "...", "updated": "...",
     "frames": ["0:24"],                     # every frame spec asked for: the frame plan
     "settings": {"quality": "final", "spp": 8, ...},   # SEQUENCE_KEYS: one value per sequence
     "movie": {"fps": 24.0, "format": "mp4", "exposure": 0.0},
     "naming": "swing.####", "preprocessor": "auto",
     "made_movie": {"path": "...", "digest": "..."}}  # what the movie was last encoded from

The frame plan is the union of the specs, in the order first asked: the movie is assembled from
it, so a frame that is missing is a named gap, never a changed step. Written atomically, read
strictly (an unreadable job file is an error naming it, never silently replaced).
"""

from __future__ import annotations

import functools
import json
import math
import os
import shlex
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from renderfarm.errors import RenderError
from renderfarm.io.atomic import atomic_path

from .frames import parse_frames
from .naming import LEGACY_NAMING, FrameNaming

JOB_NAME = "job.json"
FORMAT_VERSION = 1

# The settings a sequence shares (a frame with another value would not belong to the movie),
# with the render option that sets each: the CLI compares exactly these against the job file.
SEQUENCE_KEYS: dict[str, str] = {
    "quality": "--quality", "resolution": "--resolution", "spp": "--spp", "max_depth": "--max-depth",
    "denoise": "--denoise/--no-denoise", "denoise_quality": "--denoise-quality", "time_limit": "--time-limit",
    "seed": "--seed", "motion_blur": "--motion-blur", "shutter": "--shutter", "compat": "--compat",
    "integrator": "--integrator", "variant": "--variant", "view": "--view",
}


def now_iso() -> str:
    """The time now, as job files and log events write it: ISO 8601 UTC with milliseconds."""
    return datetime.now(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


@dataclass(slots=True)
class JobRecord:
    """What job.json says. `settings` holds the SEQUENCE_KEYS (options as given, None where the
    preset or the scene decides), `movie` the fps, format and exposure, `frames` the specs of the plan."""

    scene: str
    settings: dict[str, Any]
    movie: dict[str, Any]
    frames: list[str] = field(default_factory=list)
    naming: FrameNaming = LEGACY_NAMING
    preprocessor: str = "auto"
    created: str = field(default_factory=now_iso)
    updated: str = field(default_factory=now_iso)
    made_movie: dict[str, str] | None = None

    def plan(self) -> list[float]:
        """Every frame of the job, sorted by value (the movie's order)."""
        return list(_plan(tuple(self.frames)))

    def with_frames(self, spec: str) -> JobRecord:
        """This job with `spec`'s frames in its plan (unchanged if they all are already)."""
        if spec in self.frames or set(parse_frames(spec)) <= set(self.plan()):
            return self
        return replace(self, frames=[*self.frames, spec])

    def differences(self, asked: dict[str, Any]) -> list[str]:
        """The sequence settings in `asked` (given on the command line) that would render the
        job's frames differently, one line each ("--spp: the job has 8, this run asks for 16").
        Compared by effect, so `--spp 8` on a job whose preset gives 8 is no difference."""
        out = []
        mine = _effective(self.settings)
        for key, value in asked.items():
            if key in SEQUENCE_KEYS and _effective({**self.settings, key: value}) != mine:
                out.append(f"{SEQUENCE_KEYS[key]}: the job has {self._shown_setting(key)}, "
                           f"this run asks for {_shown(value)}")
        return out

    def _shown_setting(self, key: str) -> str:
        """The job's value of `key` for a message: what it resolves to where no option set it
        ("8 (its quality preset's)")."""
        value = self.settings.get(key)
        if value is not None:
            return _shown(value)
        if key == "resolution":
            return "the scene camera's"
        resolved = render_settings(self.settings)[0]
        if key in ("spp", "max_depth", "denoise", "denoise_quality"):
            quality = self.settings.get("quality") or "final"
            return f"{_shown(getattr(resolved, key))} (from its quality preset, {quality})"
        if key == "view":
            return f"{resolved.view} (its integrator's)"
        if key == "integrator":
            return f"{resolved.integrator} (" + ("with --compat booga)" if resolved.compat else "the default)")
        return "the default"

    def to_json(self) -> dict[str, Any]:
        return {"format": FORMAT_VERSION, "scene": self.scene, "created": self.created, "updated": self.updated,
                "frames": self.frames, "settings": self.settings, "movie": self.movie,
                "naming": self.naming.to_json(), "preprocessor": self.preprocessor, "made_movie": self.made_movie}


@functools.lru_cache(maxsize=16)
def _plan(specs: tuple[str, ...]) -> tuple[float, ...]:
    """The sorted frames of frame specs: a run asks for its job's plan many times (its checks, the
    staleness, the movie), and a long job's specs take a while to expand."""
    frames: set[float] = set()
    for spec in specs:
        frames.update(parse_frames(spec))
    return tuple(sorted(frames))


def _effective(settings: dict[str, Any]) -> tuple:
    """What job file settings mean for the frames: the render settings they resolve to (presets
    applied) and the run's own (the variant they choose on this machine, seed, motion blur,
    shutter where it blurs)."""
    render, variant, seed, motion_blur, shutter = render_settings(settings)
    return render, _resolved_variant(variant), seed, motion_blur, shutter if motion_blur > 1 else None


@functools.lru_cache(maxsize=8)
def _resolved_variant(asked: str) -> str:
    """The Mitsuba variant `asked` ("auto" or a name) renders with here: `--variant llvm_ad_rgb` on
    a job of "auto" that chose llvm is no difference."""
    from renderfarm.scene.backend import choose

    try:
        return choose(asked).variant
    except RenderError:
        return asked  # not available here: compared by name


def _shown(value: Any) -> str:
    if value is None:
        return "the default"
    if isinstance(value, (list, tuple)) and len(value) == 2:
        return f"{value[0]}x{value[1]}"
    if isinstance(value, bool):
        return "on" if value else "off"
    return str(value)


def scene_path(scene: str | Path) -> str:
    """A scene file as a job records it: absolute, but symlinks kept (not Path.resolve): a frame's
    seed derives from the scene's file name (frame.render.frame_seed), so the name it was rendered
    by is the one every later run, status and the printed commands must use."""
    return os.path.abspath(scene)


def job_path(out: Path) -> Path:
    return Path(out) / JOB_NAME


def read_job(out: str | Path) -> JobRecord | None:
    """The job file of output folder `out`, or None if it has none (a new folder, or one made
    before job files existed: its frames keep the legacy names)."""
    path = job_path(Path(out))
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
        _check_job(data)
        return JobRecord(scene=data["scene"], settings=dict(data["settings"]), movie=dict(data["movie"]),
                         frames=list(data.get("frames", [])), naming=FrameNaming.from_json(data["naming"]),
                         preprocessor=data.get("preprocessor", "auto"), created=data.get("created", now_iso()),
                         updated=data.get("updated", now_iso()), made_movie=data.get("made_movie"))
    except (OSError, ValueError, KeyError, TypeError, RenderError) as exc:
        raise RenderError(f"{path}: unreadable job file: {exc}; fix it, or move it away (the frames stay)") from None


def _check_job(data: Any) -> None:
    """ValueError naming the first field of a job file (as JSON gives it) that is missing or not
    what a job file holds: a hand-edited file fails here, with the field, not in every frame."""
    from renderfarm.frame.quality import DENOISE_QUALITIES, PRESETS
    from renderfarm.io.movie import FORMATS, MAX_FPS
    from renderfarm.io.views import VIEWS
    from renderfarm.scene.backend import INTEGRATORS, VARIANTS

    def need(ok: bool, field: str, expected: str, value: Any) -> None:
        if not ok:
            raise ValueError(f"{field} must be {expected}, not {json.dumps(value)}")

    def number(v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    def integer(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    need(isinstance(data, dict), "the file", "a JSON object", data)
    need(data.get("format") == FORMAT_VERSION, "format", str(FORMAT_VERSION), data.get("format"))
    for key in ("scene", "settings", "movie", "naming"):
        if key not in data:
            raise ValueError(f"{key} is missing")
    need(isinstance(data["scene"], str) and bool(data["scene"]), "scene", "the scene file's path", data["scene"])
    frames = data.get("frames", [])
    need(isinstance(frames, list) and bool(frames) and all(isinstance(f, str) for f in frames), "frames",
         'a list of frame specs (["0-23"])', frames)
    for spec in frames:
        try:
            parse_frames(spec)
        except RenderError as err:
            raise ValueError(f"frames: {err}") from None
    s = data["settings"]
    need(isinstance(s, dict), "settings", "an object", s)
    checks: dict[str, tuple[Any, str]] = {
        "quality": (lambda v: v is None or v in PRESETS, f"one of {', '.join(PRESETS)}"),
        "resolution": (lambda v: v is None or (isinstance(v, list) and len(v) == 2
                                               and all(integer(x) and x >= 1 for x in v)), "[width, height]"),
        "spp": (lambda v: v is None or (integer(v) and v >= 1), "a whole number >= 1"),
        "max_depth": (lambda v: v is None or (integer(v) and v >= 1), "a whole number >= 1"),
        "denoise": (lambda v: v is None or isinstance(v, bool), "true or false"),
        "denoise_quality": (lambda v: v is None or v in DENOISE_QUALITIES, f"one of {', '.join(DENOISE_QUALITIES)}"),
        "time_limit": (lambda v: v is None or (number(v) and v > 0), "a number of seconds > 0"),
        "seed": (lambda v: v is None or integer(v), "a whole number"),
        "motion_blur": (lambda v: v is None or (integer(v) and v >= 1), "a whole number >= 1"),
        "shutter": (lambda v: v is None or (number(v) and v >= 0), "a number >= 0"),
        "compat": (lambda v: v in (None, "booga"), '"booga" or null'),
        "integrator": (lambda v: v is None or v in INTEGRATORS, f"one of {', '.join(INTEGRATORS)}"),
        "variant": (lambda v: v is None or v in VARIANTS, f"one of {', '.join(VARIANTS)}"),
        "view": (lambda v: v is None or v in VIEWS, f"one of {', '.join(VIEWS)}"),
        "resolution_scale": (lambda v: v is None or (number(v) and v > 0), "a number > 0"),
    }
    for key, value in s.items():
        if key not in checks:
            raise ValueError(f"settings.{key} is not a setting (known: {', '.join(checks)})")
        ok, expected = checks[key]
        need(ok(value), f"settings.{key}", expected, value)
    m = data["movie"]
    need(isinstance(m, dict), "movie", "an object", m)
    need(number(m.get("fps")) and 0 < m["fps"] <= MAX_FPS, "movie.fps", f"a number of frames per second "
         f"(0 to {MAX_FPS:g})", m.get("fps"))
    need(m.get("format") in FORMATS, "movie.format", f"one of {', '.join(FORMATS)}", m.get("format"))
    need(number(m.get("exposure")), "movie.exposure", "a number of stops", m.get("exposure"))
    need(data.get("preprocessor", "auto") in ("auto", "cpp", "pcpp"), "preprocessor", "auto, cpp or pcpp",
         data.get("preprocessor"))
    naming = data["naming"]
    pattern = naming.get("pattern") if isinstance(naming, dict) else naming
    if isinstance(pattern, str) and pattern != "legacy":
        try:  # the rules --name has (one run of #, no printf number, ...): a job file is no way around them
            if FrameNaming.parse(pattern).pattern != pattern:
                raise RenderError(f"frame name pattern {pattern!r} has no '#' for the frame number")
        except RenderError as err:
            raise ValueError(f"naming: {err}") from None
    made = data.get("made_movie")
    need(made is None or isinstance(made, dict), "made_movie", "an object or null", made)


def write_job(out: str | Path, record: JobRecord) -> None:
    """Write the job file atomically (its `updated` time set to now)."""
    record.updated = now_iso()
    path = job_path(Path(out))
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(record.to_json(), indent=1) + "\n")


def frames_spec(frames: list[float]) -> str:
    """A compact frame spec for these frames: runs of an even step become inclusive ranges
    (`12-14x0.5`), the rest single values, comma separated; parse_frames gives them back."""
    values = sorted(set(frames))
    parts: list[str] = []
    i = 0
    while i < len(values):
        j = i + 1
        if j < len(values):
            step = _decimal(values[j]) - _decimal(values[i])
            while j + 1 < len(values) and _decimal(values[j + 1]) - _decimal(values[j]) == step:
                j += 1
            if j - i >= 2:  # three or more evenly spaced frames
                parts.append(f"{_num(values[i])}-{_num(values[j])}" + ("" if step == 1 else f"x{_num(float(step))}"))
                i = j + 1
                continue
        parts.append(_num(values[i]))
        i += 1
    return ",".join(parts)


def _decimal(value: float):  # noqa: ANN202 - a Decimal
    from decimal import Decimal

    return Decimal(repr(value))


def _num(value: float) -> str:
    return f"{value:g}" if float(f"{value:g}") == value else repr(value)


def render_command(scene: str, out: str | Path, frames: list[float] | None = None, *, force: bool = False) -> str:
    """The exact command that renders `frames` of the job in `out` (all of its plan: None) with
    the job's settings (`force`: also those that are current); a shell can run it as printed."""
    parts = ["render-anim", shlex.quote(str(scene))]
    if frames:
        parts += ["--frames", shlex.quote(frames_spec(frames))]
    parts += ["--out", shlex.quote(str(out))]
    if force:
        parts.append("--force")
    return " ".join(parts)


def settings_from_options(options: dict[str, Any]) -> dict[str, Any]:
    """The SEQUENCE_KEYS of a render's options (the CLI's names: quality, resolution as (w, h),
    spp, ...), as the job file records them."""
    settings = {key: options.get(key) for key in SEQUENCE_KEYS}
    if settings["resolution"] is not None:
        settings["resolution"] = list(settings["resolution"])
    return settings


def render_settings(s: dict[str, Any]) -> tuple[Any, str, int, int, float]:
    """(RenderSettings, variant, base seed, motion blur samples, shutter) that job file settings
    resolve to: the preset (default final) with each recorded option replacing its part."""
    from renderfarm.frame.quality import resolve_quality
    from renderfarm.scene.backend import integrator_for
    from renderfarm.scene.translate import RenderSettings

    resolution = tuple(s["resolution"]) if s.get("resolution") else None
    preset = resolve_quality(s.get("quality"), spp=s.get("spp"), max_depth=s.get("max_depth"),
                             denoise=s.get("denoise"), denoise_quality=s.get("denoise_quality"),
                             resolution_given=resolution is not None)
    # A job made in code (job.record_for_job) records its scale; a preset's comes with its name.
    scale = s.get("resolution_scale") or preset.resolution_scale
    settings = RenderSettings(spp=preset.spp, max_depth=preset.max_depth, resolution=resolution,
                              compat=s.get("compat"), resolution_scale=scale, denoise=preset.denoise,
                              denoise_quality=preset.denoise_quality, time_limit=s.get("time_limit"),
                              integrator=integrator_for(s.get("compat"), s.get("integrator")), view=s.get("view"))
    return (settings, s.get("variant") or "auto", s.get("seed") or 0, s.get("motion_blur") or 1,
            0.5 if s.get("shutter") is None else s["shutter"])


def frame_file(out: str | Path, frame: float) -> Path:
    """Where frame `frame` of the job in folder `out` is (its job file's naming; a folder made
    before job files: the legacy names)."""
    record = read_job(out)
    return Path(out) / (record.naming if record else LEGACY_NAMING).filename(frame)
