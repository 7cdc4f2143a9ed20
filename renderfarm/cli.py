"""The `render-anim` command line: parses options, builds a RenderJob (farm.job), prints its events
and maps its report to an exit status. No rendering logic here: each command calls one function."""

# ruff: noqa: E402 - the interrupt handling below is installed before the slow imports after it.
from __future__ import annotations

import os
import signal
import sys


def _interrupted_while_starting(signum: int, frame: object) -> None:  # noqa: ARG001 - the signal module's
    """Ctrl-C or SIGTERM before the command has even started (its imports take a few tenths of a
    second): nothing was done, so say so and end, instead of Python's traceback from inside an
    import. The render installs its own handling (_Interrupts) once it runs."""
    name = "SIGTERM" if signum == signal.SIGTERM else "SIGINT"
    sys.stderr.write(f"interrupted ({name}) while starting: nothing changed\n")
    sys.stderr.flush()
    os._exit(128 + signum)


if __name__ == "__main__" or os.path.basename(sys.argv[0]) == "render-anim":  # the command, not an import
    signal.signal(signal.SIGINT, _interrupted_while_starting)
    signal.signal(signal.SIGTERM, _interrupted_while_starting)

import difflib
import functools
import json
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import click
from click.core import ParameterSource

import bsdl
from bsdl.info import summarize
from renderfarm.errors import RenderError
from renderfarm.frame.quality import DEFAULT_PRESET, DENOISE_QUALITIES, PRESETS
from renderfarm.io.movie import MAX_FPS
from renderfarm.io.views import VIEWS
from renderfarm.scene.backend import INTEGRATORS, VARIANTS, integrator_for
from renderfarm.versions import __version__, versions


def _fail(err: bsdl.BSDLError) -> None:
    for w in err.warnings:
        click.echo(w.format(), err=True)
    click.echo(err.format(), err=True)
    sys.exit(2)


def _os_error(err: OSError) -> str:
    return f"{err.filename}: {err.strerror}" if err.filename and err.strerror else str(err)


def _user_errors(command: Callable[..., None]) -> Callable[..., None]:
    """What a user's input or machine can cause (a bad scene, bad options, an unwritable folder)
    becomes one message and exit status 2, never a traceback."""

    @functools.wraps(command)
    def guarded(*args: Any, **kwargs: Any) -> None:
        try:
            command(*args, **kwargs)
        except bsdl.BSDLError as err:
            _fail(err)
        except RenderError as err:
            click.echo(f"error: {err}", err=True)
            sys.exit(2)
        except OSError as err:  # the output folder cannot be made or written
            click.echo(f"error: {_os_error(err)}", err=True)
            sys.exit(2)

    return guarded


def _options(options: list[Callable]) -> Callable:
    """Apply a list of click options (kept as data, in the order --help shows them)."""

    def apply(fn: Callable) -> Callable:
        for option in reversed(options):
            fn = option(fn)
        return fn

    return apply


def _print_warnings(scene: bsdl.Scene) -> None:
    for w in scene.warnings:
        click.echo(w.format(), err=True)


def _parse(path: str, strict: bool, preprocessor: str) -> bsdl.Scene:
    """The parsed scene (a BSDLError is the caller's _user_errors' to report)."""
    try:
        return bsdl.parse(path, strict=strict, preprocessor=preprocessor)
    except RecursionError:
        click.echo(f"{path}: error: scene too deeply nested to process", err=True)
        sys.exit(2)


class _DefaultRender(click.Group):
    """`render-anim SCENE ...` means `render-anim render SCENE ...` (the everyday command)."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except click.UsageError as err:
            # A farm manager reading --log-json learns why the run never started, too.
            if "--log-json" in sys.argv[1:]:
                from renderfarm.farm.progress import json_event

                json_event("error", {"message": err.format_message(), "usage": True})
            raise

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        if args and args[0] not in self.commands and not args[0].startswith("-"):
            if not _looks_like_scene(args[0]):
                # `render-anim inof x.bsdl3` is a mistyped command, not a scene called "inof".
                close = difflib.get_close_matches(args[0], list(self.commands), n=1)
                hint = f" Did you mean {close[0]!r}?" if close else ""
                ctx.fail(f"No such command {args[0]!r}.{hint} (A scene file to render must exist; "
                         f"commands: {', '.join(sorted(self.commands))}.)")
            args = ["render", *args]
        return super().parse_args(ctx, args)


def _looks_like_scene(arg: str) -> bool:
    """A first argument that is a scene for the implicit `render`: an existing path, or a name
    with a file suffix or a folder in it (a missing scene then gets render's own error)."""
    return Path(arg).exists() or "/" in arg or Path(arg).suffix != ""


@click.group(cls=_DefaultRender, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="render-anim")
def main() -> None:
    """render-anim: render BSDL 3D animations (BOOGA, 1996) with Mitsuba 3.

    \b
      render-anim SCENE --frames 0:48:0.5     render frames into EXRs (the job's folder remembers its settings)
      render-anim SCENE -f 12-14 -o DIR       re-render frames of the job in DIR with its settings
      render-anim status DIR                  done / failed / stale / missing, time left, the finishing command
      render-anim view DIR                    the job in a browser: contact sheet, player, provenance
      render-anim sheet DIR                   the contact sheet as one PNG
      render-anim info SCENE                  what the scene contains
      render-anim pose SCENE --frame 12.5     what the renderer will see
      render-anim doctor                      checks ffmpeg, the backends, the denoiser, cpp
    """
    # The start is over: each command handles interrupts its own way (render: _Interrupts; view
    # ends its server on Ctrl-C), so Python's own handling is back.
    if signal.getsignal(signal.SIGINT) is _interrupted_while_starting:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


_scene_options = _options([
    click.option("--preprocessor", type=click.Choice(["auto", "cpp", "pcpp"]), default="auto",
                 show_default=True, help="C preprocessor: GNU cpp (as the original) or pcpp."),
    click.option("--strict", is_flag=True, help="Treat warnings as errors."),
])


@main.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@_scene_options
@_user_errors
def info(scene: str, as_json: bool, strict: bool, preprocessor: str) -> None:
    """Summarise SCENE: camera, lights, object and material counts, animations, warnings."""
    started = time.perf_counter()
    parsed = _parse(scene, strict, preprocessor)
    summary = summarize(parsed)
    summary["parse_seconds"] = round(time.perf_counter() - started, 4)
    _describe_programs(summary)
    if as_json:
        click.echo(json.dumps(summary, indent=2))
        return
    _print_warnings(parsed)
    click.echo(format_summary(summary))


def _describe_programs(summary: dict) -> None:
    """Each shader texture's program: its parameters with the values they get (the scene's
    arguments by position, else the program's defaults), or why it cannot be loaded."""
    from materials import bsl

    for entry in summary["shaders"]:
        if not entry["path"]:
            entry["error"] = "program file not found: the texture is skipped"
            continue
        try:
            program = bsl.load_program(entry["path"], tuple(entry["arguments"]))
        except (bsl.BSLError, OSError) as err:
            entry["error"] = str(err).splitlines()[0]
            continue
        entry["name"] = program.name
        entry["parameters"] = [{"name": k, "value": list(v) if isinstance(v, tuple) else v}
                               for k, v in program.params.items()]
        entry["lit"], entry["traces"] = program.lit, program.traces


def format_summary(s: dict) -> str:
    """Readable text for `render-anim info`."""
    out = [f"scene       {s['file']}  ({s['bytes']} bytes after {s['preprocessor']}, parsed in {s['parse_seconds']} s)"]
    cam = s["camera"]
    if cam is None:
        out.append("camera      none that is on: not renderable alone (a fragment for #include or a file proxy?)")
    else:
        out.append(f"camera      {cam['type']} eye {cam['eye']} lookat {cam['lookat']} up {cam['up']}")
        out.append(f"            fov {cam['fov_deg'][0]:.4g} x {cam['fov_deg'][1]:.4g} deg, "
                   f"{cam['resolution'][0]}x{cam['resolution'][1]}, background {cam['background']}  ({cam['at']})")
    if not s["lights"]:
        out.append("lights      none (the original refuses to render: 'light source declarations missing')")
    for i, light in enumerate(s["lights"]):
        label = "lights" if i == 0 else ""
        pos = f" at {light['position']}" if "position" in light else ""
        state = "" if light["on"] else " (off)"
        out.append(f"{label:<12}{light['type']} {light['luminance']:g} x {light['color']}{pos}{state}")
    prims = ", ".join(f"{k} {v}" for k, v in s["primitives"].items()) or "none"
    mats = ", ".join(f"{k} {v}" for k, v in s["materials"].items()) or "none"
    out.append(f"primitives  {prims}")
    if s["buildings"]["count"]:
        parts = ", ".join(f"{k} {v}" for k, v in s["buildings"]["expanded_into"].items()) or "nothing"
        out.append(f"buildings   {s['buildings']['count']}, expanded into {parts}")
    out.append(f"materials   {mats}")
    if s["animations"]:
        out.append(f"animations  {len(s['animations'])}")
        for a in s["animations"]:
            state = "" if a["on"] else " (off)"
            out.append(f"  {a['type']}{state} at {a['at']}")
            for act in a["actions"]:
                w = act["window"]
                out.append(f"    action frames {act['frames'][0]:g}..{act['frames'][1]:g} times {act['times']:g} "
                           f"wait {act['wait']:g}: {', '.join(act['kinds']) or 'no modelling attribute'} "
                           f"({act['function']}), changes in [{w[0]:g}, {w[1]:g})"
                           + (" and repeats forever" if act["repeats_forever"] else ""))
    window = s["frame_window"]
    if window is None:
        out.append("frames      static scene (renders frame 0)")
    else:
        loop = ", one cycle of a looping animation" if s["loops"] else ""
        out.append(f"frames      animation spans [{window[0]:g}, {window[1]:g}){loop}")
    for i, sh in enumerate(s.get("shaders", [])):
        label = "shaders" if i == 0 else ""
        if "error" in sh:
            out.append(f"{label:<12}{sh['program']} at {sh['at']}: {sh['error']}")
            continue
        params = ", ".join(f"{p['name']} = {_shown(p['value'])}" for p in sh["parameters"])
        traits = ", ".join(t for t, on in (("lit", sh["lit"]), ("traces rays", sh["traces"])) if on) or "unlit"
        out.append(f"{label:<12}{sh['program']}: {sh['name']}({params}), {traits}  ({sh['at']})")
    for what, count in s["unsupported"].items():
        out.append(f"note        {count} x {what}")
    if s["warnings"]:
        out.append(f"warnings    {len(s['warnings'])} (printed above)")
    return "\n".join(out)


def _shown(value: object) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list):
        return "[" + ",".join(f"{x:g}" for x in value) + "]"
    return f"{value:g}" if isinstance(value, float) else str(value)


@main.command(name="pose")
@click.argument("scene", type=click.Path(dir_okay=False))
@click.option("--frame", "frame", type=float, help="One frame (a real number).")
@click.option("--frames", "frames_spec", help="Frames: values and half-open ranges, e.g. 0:24:0.5,30.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON Lines, one object per frame.")
@click.option("--compat", type=click.Choice(["booga"]), default=None,
              help="Reproduce the original's numbers exactly, quirks included.")
@_scene_options
@_user_errors
def pose_command(scene: str, frame: float | None, frames_spec: str | None, as_json: bool, compat: str | None,
                 strict: bool, preprocessor: str) -> None:
    """Print what the renderer will see at each frame: camera, lights, shapes with world matrices."""
    from bsdl.pose import pose, to_json
    from renderfarm.farm.frames import parse_frames

    if (frame is None) == (frames_spec is None):
        raise click.UsageError("give exactly one of --frame F or --frames SPEC")
    try:
        frames = [frame] if frame is not None else parse_frames(frames_spec or "")
    except RenderError as err:
        raise click.BadParameter(str(err), param_hint="--frames") from None
    parsed = _parse(scene, strict, preprocessor)
    _print_warnings(parsed)
    cache: dict = {}
    reported: set[str] = set()
    for f in frames:
        posed = pose(parsed, f, compat=compat, cache=cache)
        for w in posed.warnings:
            if w not in reported:
                reported.add(w)
                click.echo(f"warning: {w}", err=True)
        if as_json:
            data = to_json(posed)
            data["hash"] = posed.hash
            click.echo(json.dumps(data, separators=(",", ":")))
        else:
            click.echo(format_pose(posed))


def format_pose(posed) -> str:  # noqa: ANN001 - a PosedScene
    """A readable table of one posed frame."""
    lines = [f"frame {posed.frame:g}  hash {posed.hash}"]
    cam = posed.camera
    if cam is None:
        lines.append("  camera  none")
    else:
        lines.append(f"  camera  {cam.type} eye {_fmt(cam.eye)} lookat {_fmt(cam.lookat)} up {_fmt(cam.up)} "
                     f"fov {cam.fov_deg[0]:.4g}x{cam.fov_deg[1]:.4g} {cam.resolution[0]}x{cam.resolution[1]}")
    for light in posed.lights:
        where = f" at {_fmt(light.position)}" if light.position is not None else ""
        lines.append(f"  light   {light.type} {light.luminance:g}{where}")
    lines.append(f"  {'shape':<12} {'path':<48} {'bbox min':<28} bbox max")
    for s in posed.shapes:
        lines.append(f"  {s.type:<12} {s.path[-48:]:<48} {_fmt(s.bbox_min):<28} {_fmt(s.bbox_max)}")
    return "\n".join(lines)


def _fmt(v) -> str:  # noqa: ANN001
    return "[" + ", ".join(f"{float(x):.4g}" for x in v) + "]"


RENDER_OPTIONS = [
    click.option("-f", "--frames", "frames_spec", default=None,
                 help="Frames: values, inclusive ranges 1-10[xSTEP] and half-open ranges 0:24[:0.5] (default: the "
                 "job's frames in an existing --out; else the animation window at step 1; a static scene: 0)."),
    click.option("-o", "--out", "out_dir", type=click.Path(file_okay=False), default=None,
                 help="Output folder for the EXRs (default render/<scene stem>/); the movie goes beside it. "
                 "Its job.json keeps the job's settings: later runs into it render with them."),
    click.option("--quality", type=click.Choice(list(PRESETS)), default=DEFAULT_PRESET, show_default=True,
                 help="Preset for resolution scale, spp, max depth and denoising (explicit options override): "
                 + "; ".join(f"{p.name} x{p.resolution_scale:g} size, {p.spp} spp, depth {p.max_depth}, "
                             + (f"denoised ({p.denoise_quality})" if p.denoise else "not denoised")
                             for p in PRESETS.values()) + "."),
    click.option("--spp", type=click.IntRange(1), default=None, help="Samples per pixel (per pass with --time-limit)."),
    click.option("--resolution", default=None, help="WxH, overriding the scene's camera resolution."),
    click.option("--variant", type=click.Choice(list(VARIANTS)), default="auto",
                 show_default=True, help="Mitsuba variant."),
    click.option("--max-depth", type=click.IntRange(1), default=None, help="Path length limit."),
    click.option("--denoise/--no-denoise", default=None,
                 help="Open Image Denoise with albedo and normal AOVs; raw and AOVs kept in the EXR."),
    click.option("--denoise-quality", type=click.Choice(list(DENOISE_QUALITIES)), default=None,
                 help="OIDN's model (the presets use fast; high costs ~0.25 s more per 512x512 frame)."),
    click.option("--time-limit", type=click.FloatRange(0.0, min_open=True), default=None, metavar="SECONDS",
                 help="Per frame: render passes of --spp samples until the time is spent (at least one)."),
    click.option("--seed", type=int, default=0, show_default=True, help="Base seed (per-frame seeds derive from it)."),
    click.option("--motion-blur", type=click.IntRange(1), default=1, show_default=True,
                 help="Time samples per frame across the shutter."),
    click.option("--shutter", type=click.FloatRange(0.0), default=0.5, show_default=True,
                 help="Shutter interval in frames (with --motion-blur)."),
    click.option("--compat", type=click.Choice(["booga"]), default=None,
                 help="The original's animation numbers and pictures (implies --integrator whitted)."),
    click.option("--integrator", type=click.Choice(INTEGRATORS), default=None,
                 help="path: Mitsuba's path tracer (the default); whitted: the original raytracer's shading "
                      "(point lights without falloff, its shadows and mirrors; no noise, no denoising)."),
    click.option("-j", "--workers", type=click.IntRange(1), default=None,
                 help="Worker processes (default: cores / --threads)."),
    click.option("--threads", type=click.IntRange(1), default=1, show_default=True, help="Render threads per worker."),
    click.option("--force", is_flag=True, help="Re-render frames even if they are current; with settings that "
                 "differ from the job's, start the job afresh with them."),
    click.option("--retries", type=click.IntRange(0), default=2, show_default=True,
                 help="Retries of a frame whose worker died."),
    click.option("--recycle-after", type=click.IntRange(1), default=200, show_default=True,
                 help="Frames a worker renders before it is replaced."),
    click.option("--frame-timeout", type=click.FloatRange(0.0), default=None, metavar="SECONDS",
                 help="Kill and retry a frame that runs longer (default: 20x the median frame, at least 600 s, "
                      "once 3 frames are done; 0: never)."),
    click.option("--recycle-growth", type=click.IntRange(0), default=1024, show_default=True, metavar="MIB",
                 help="RSS growth in MiB since a worker started up after which it is replaced (0: never)."),
    click.option("--view", type=click.Choice(VIEWS), default=None,
                 help="How the frames are meant to be seen, recorded in each EXR for the movie and stills: "
                      "srgb (the sRGB curve) or booga (the original's bytes: clip, x 255, no curve). "
                      "Default: booga with --integrator whitted, srgb for the path tracer."),
    click.option("--name", "name_pattern", default=None, metavar="PATTERN",
                 help="Frame file names: # for each digit of the frame number, as in Blender (shot_####); "
                 "default <scene stem>.#### (a new folder; an existing one keeps its names)."),
    click.option("--fps", type=click.FloatRange(0.01, MAX_FPS), default=None, help="Movie frames per second (default 24; "
                 "recorded in the job)."),
    click.option("--format", "movie_format", type=click.Choice(["mp4", "mpg"]), default=None,
                 help="Movie format: H.264 .mp4 (default) or MPEG-1 .mpg (recorded in the job)."),
    click.option("--exposure", type=float, default=None, help="Movie exposure in stops (default 0; recorded)."),
    click.option("--allow-gaps", is_flag=True, help="Make the movie even if frames of the job are missing "
                 "(each gap is named)."),
    click.option("--no-movie", is_flag=True, help="Do not assemble the movie afterwards."),
    click.option("--dry-run", is_flag=True, help="Print the plan and a time estimate (from a short calibration "
                 "render elsewhere); write nothing."),
    click.option("-q", "--quiet", is_flag=True, help="No progress display."),
    click.option("--log-json", is_flag=True, help="Events as JSON Lines on standard output."),
    click.option("--scheduler", "scheduler", metavar="ADDRESS", default=None,
                 help="Render on an existing Dask cluster, e.g. tcp://host:8786 (instead of local workers)."),
    click.option("--cluster", "cluster", metavar="local:N", default=None,
                 help="Render on a Dask LocalCluster of N single-threaded worker processes on this machine."),
    click.option("--shared-output", is_flag=True,
                 help="With --scheduler/--cluster: workers write into --out themselves (a shared filesystem)."),
]


@main.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@_options(RENDER_OPTIONS)
@_scene_options
@_user_errors
def render(scene: str, **options: Any) -> None:
    """Render frames of SCENE into an EXR sequence in parallel, then assemble the movie."""
    o = SimpleNamespace(**options)
    ctx = click.get_current_context()
    given = {name for name in options if ctx.get_parameter_source(name) not in (None, ParameterSource.DEFAULT)}
    interrupts = _Interrupts(o.log_json)  # from the parse on: a Ctrl-C then changes nothing
    try:
        return _render(scene, o, given, interrupts)
    finally:
        interrupts.restore()  # a render called in a longer-lived process (tests, scripts) leaves no handlers


def _render(scene: str, o: SimpleNamespace, given: set[str], interrupts: _Interrupts) -> None:
    """`render`'s body, with the interrupt handling installed (see render)."""
    from renderfarm.farm.job import run_job
    from renderfarm.farm.progress import Progress, json_event

    try:
        parsed = _parse(scene, o.strict, o.preprocessor)  # fail fast, before any worker starts
        _RenderEvents.scene_warnings(parsed, o.log_json)  # under --log-json as "warning" events
        job, notes = _render_job(scene, parsed, o, given)
        for note in notes:
            if o.log_json:
                json_event("note", {"message": note})
            else:
                click.echo(f"note: {note}", err=True)
        if o.dry_run:
            from renderfarm.farm.dryrun import dry_run

            plan = dry_run(job, job.record)
            click.echo(json.dumps(plan.to_json()) if o.log_json else plan.text())
            return
        progress = Progress(len(job.frames), quiet=o.quiet, as_json=o.log_json)
        events = _RenderEvents(progress, o.quiet, o.log_json, on_start=interrupts.frames_begin)
        try:
            result = run_job(job, events)
        except KeyboardInterrupt:
            progress.close()
            resume = _resume_command(job, events.rendered)
            if o.log_json:
                json_event("interrupted", {"out": str(job.out), "signal": interrupts.came, "resume_command": resume})
            what = f"`{resume}` renders what is left" if resume else "run the same command to resume"
            click.echo(f"interrupted ({interrupts.came}): finished frames are kept in {job.out}; {what}", err=True)
            sys.exit(interrupts.status)
    except (bsdl.BSDLError, RenderError, OSError) as err:
        if o.log_json:  # the stream says why it ends; the message itself follows on standard error
            text = err.format() if isinstance(err, bsdl.BSDLError) else _os_error(err) if isinstance(
                err, OSError) else str(err)
            json_event("error", {"message": text.removeprefix("error: ")})
        raise
    sys.exit(_render_status(result, o.log_json))


def _resume_command(job: Any, rendered: set[float]) -> str | None:
    """The command that renders what an interrupted run left: the job's plan (its current frames
    skip themselves), or under --force the frames this run had not finished yet, forced again;
    None before the job file was written (the same command then is the one)."""
    from renderfarm.farm.jobfile import job_path, render_command

    if not job_path(job.out).exists():
        return None
    if job.force:
        left = [f for f in job.frames if f not in rendered]
        return render_command(job.record.scene, job.out, left, force=True) if left else None
    return render_command(job.record.scene, job.out)


class _Interrupts:
    """Ctrl-C (SIGINT) and SIGTERM (what `timeout`, systemd and farm managers send) during a
    render. Until the first frame is handed out (the scene checked, Mitsuba imported: native code,
    inside which a KeyboardInterrupt ends in a SystemError or an abort) they end the process at
    once, with a line that says so: nothing is rendered yet, the workers die with it (their
    PR_SET_PDEATHSIG), and so does the folder's lock. From then on they raise KeyboardInterrupt:
    the run stops its workers, keeps its finished frames and says how to resume."""

    def __init__(self, log_json: bool) -> None:
        self.came, self.started, self.log_json = "SIGINT", False, log_json
        self._previous = {sig: signal.signal(sig, self._on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}

    def restore(self) -> None:
        """The handlers from before, back."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    @property
    def status(self) -> int:
        """The exit status: 128 + the signal's number, as a shell reports it."""
        return 143 if self.came == "SIGTERM" else 130

    def frames_begin(self) -> None:
        self.started = True

    def _on_signal(self, signum: int, frame: Any) -> None:  # noqa: ARG002 - the signal module's signature
        self.came = "SIGTERM" if signum == signal.SIGTERM else "SIGINT"
        if self.started:
            raise KeyboardInterrupt
        if self.log_json:
            from renderfarm.farm.progress import json_event

            json_event("interrupted", {"signal": self.came, "before_frames": True})
        sys.stderr.write(f"interrupted ({self.came}) before any frame was rendered: nothing changed\n")
        sys.stderr.flush()
        os._exit(self.status)


def _render_job(scene: str, parsed: bsdl.Scene, o: SimpleNamespace, given: set[str]) -> tuple[Any, list[str]]:
    """(the RenderJob that `render`'s options describe, notes for the user), with the output
    folder's job file (farm.jobplan: its settings unless an option given on the command line
    overrides one; an override that would mix settings in one sequence is refused)."""
    from renderfarm.farm.job import DaskCluster, LocalWorkers, default_frames, default_out, job_for_record
    from renderfarm.farm.jobfile import SEQUENCE_KEYS, settings_from_options
    from renderfarm.farm.jobplan import RunRequest, plan_run
    from renderfarm.farm.naming import FrameNaming
    from renderfarm.farm.policy import RecyclePolicy
    from renderfarm.io.movie import MovieSettings

    out = Path(o.out_dir) if o.out_dir else default_out(scene)
    values = {key: getattr(o, key) for key in SEQUENCE_KEYS}  # the options carry the job file's names
    values["resolution"] = _resolution(o.resolution)
    request = RunRequest(
        scene, out, settings_from_options(values),
        given=frozenset(given & SEQUENCE_KEYS.keys()),
        frames_spec=o.frames_spec, naming=FrameNaming.parse(o.name_pattern) if o.name_pattern is not None else None,
        movie={key: getattr(o, name) for name, key in _MOVIE_OPTIONS.items() if getattr(o, name) is not None},
        force=o.force, preprocessor=o.preprocessor)
    plan = plan_run(request, lambda: default_frames(parsed))
    recycle = RecyclePolicy(o.recycle_after, o.recycle_growth << 20)
    if o.scheduler or o.cluster:
        executor = DaskCluster(o.scheduler, _cluster_size(o.scheduler, o.cluster), o.shared_output, o.threads,
                               recycle, o.frame_timeout)
    elif o.shared_output:
        raise RenderError("--shared-output applies only with --scheduler or --cluster")
    else:
        executor = LocalWorkers(o.workers, o.threads, recycle, o.frame_timeout)
    record = plan.record
    movie = None if o.no_movie else MovieSettings(**record.movie, allow_gaps=o.allow_gaps,
                                                   view=record.settings.get("view"))
    job = job_for_record(record, parsed, out, plan.frames, executor=executor, force=o.force or plan.restart,
                         retries=o.retries, movie=movie, restart=plan.restart, moved_from=plan.moved_from)
    return job, plan.notes


# The movie options recorded in the job file, by click parameter name -> job file key.
_MOVIE_OPTIONS = {"fps": "fps", "movie_format": "format", "exposure": "exposure"}


class _RenderEvents:
    """Prints a job's events: the run loop's go to the progress display; warnings, the executor,
    the summary line and the movie are printed here. Under --log-json each is a JSON Lines event
    on standard output (farm.progress.json_event: time-stamped), warnings included; a backend
    warning is also said on standard error, as without it."""

    def __init__(self, progress: Any, quiet: bool, log_json: bool, on_start: Callable[[], None] | None = None) -> None:
        self.progress, self.quiet, self.log_json = progress, quiet, log_json
        self.on_start = on_start  # called when frames begin to be handed out
        self.rendered: set[float] = set()  # the frames this run finished (what an interrupt keeps)

    @staticmethod
    def scene_warnings(scene: bsdl.Scene, log_json: bool) -> None:
        """The parse's warnings: printed as the other commands print them, or under --log-json one
        "warning" event each (source "scene", with the file, line and column where known)."""
        if not log_json:
            _print_warnings(scene)
            return
        from renderfarm.farm.progress import json_event

        for w in scene.warnings:
            where = {"file": w.loc.file, "line": w.loc.line, "column": w.loc.column} if w.loc.line else {}
            json_event("warning", {"source": "scene", "message": w.message, **where,
                                   **({"hint": w.hint} if w.hint else {})})

    def __call__(self, kind: str, data: dict[str, Any]) -> None:
        from renderfarm.farm.job import FARM_EVENTS
        from renderfarm.farm.progress import json_event

        if kind in FARM_EVENTS:
            if kind == "frame":
                self.rendered.add(data["frame"])
            self.progress.event(kind, data)
        elif kind == "warning":
            if self.log_json:
                json_event("warning", data)
            if data["source"] == "backend" or not self.log_json:
                self.progress.message(f"warning: {data['message']}")  # above the bar, which stays whole
        elif kind == "start":
            if self.on_start is not None:
                self.on_start()
            if self.log_json:  # the settings the run renders with (the job file's)
                json_event("start", data)
        elif kind == "executor" and self.log_json:
            json_event("executor", data)
        elif kind == "executor" and not self.quiet:
            self.progress.message(f"dask: {data['where']}, dashboard {data['dashboard'] or 'not available'}")
        elif kind == "movie" and self.log_json:
            movie = data["report"]
            json_event("movie", {"path": str(movie.path), "frames": movie.frame_count, "fps": movie.fps,
                                 "view": movie.view, "still": movie.still, "notes": movie.notes})
        elif kind == "rendered":
            self.progress.close()
            report = data["report"]
            if not self.log_json:
                click.echo(f"{len(report.rendered)} rendered, {len(report.skipped)} skipped (current), "
                           f"{len(report.failed)} failed, in {report.seconds:.1f} s -> {data['out']}", err=self.quiet)
        elif kind == "movie" and not (self.quiet or self.log_json):
            _print_movie(data["report"])


def _render_status(result: Any, log_json: bool) -> int:
    """The exit status of a finished render (0, or 1 when frames failed or the run stopped),
    with the summary under --log-json and what to do about failures."""
    from renderfarm.farm.jobfile import frames_spec, render_command

    report, out = result.farm, result.out
    failed = sorted(report.failed)
    # The job file holds the settings: this command renders the frames exactly as the job did
    # (the scene by the job's absolute path: right from any folder), and completes its movie.
    command = render_command(result.scene, out, failed) if failed else None
    if log_json:
        from renderfarm.farm.progress import json_event

        json_event("summary", {"rendered": report.rendered, "skipped": report.skipped,
                               "failed": {str(k): v for k, v in report.failed.items()},
                               "seconds": report.seconds, "movie": str(result.movie.path) if result.movie else None,
                               "stopped": report.stopped, "not_rendered": report.not_rendered,
                               "movie_error": result.movie_error, "rerender_command": command})
    if report.stopped:
        click.echo(f"error: the run stopped: {report.stopped}", err=True)
        click.echo(f"{len(report.failed) + len(report.not_rendered)} frame(s) are missing; the finished ones "
                   f"are kept in {out}: make room, then `{render_command(result.scene, out)}` renders what is "
                   "left", err=True)
        return 1
    status = 0
    if failed:
        click.echo(f"error: {len(failed)} frame(s) failed: {frames_spec(failed)}", err=True)
        for f in failed:
            click.echo(f"  frame {f:g}: {report.failed[f]}", err=True)
        click.echo(f"re-render them with: {command}", err=True)
        status = 1
    if result.movie_error:
        click.echo(f"error: {result.movie_error}", err=True)
        status = 1
    return status


def _format_of(output: str | None) -> str | None:
    """The movie format an --output file's suffix names (.mp4, .mpg/.mpeg), if any: it chooses
    the format where --format is not given."""
    suffix = Path(output).suffix.lower() if output else ""
    return {".mp4": "mp4", ".mpg": "mpg", ".mpeg": "mpg"}.get(suffix)


def _stale_frames(out: Path) -> list[float]:
    """The done frames of the job in `out` that its scene and settings would render differently
    now (farm.status), for the movie's note; none where that cannot be told (no scene file)."""
    from renderfarm.farm.status import job_status

    try:
        return [f.frame for f in job_status(out).frames if f.state == "stale"]
    except RenderError:
        return []


def _print_movie(report: Any) -> None:
    """The movie's notes (duplicated frames, padding) and where it is."""
    for note in report.notes:
        click.echo(f"note: {note}", err=True)
    if report.still:
        click.echo(f"still: {report.path} (view {report.view})")
    else:
        click.echo(f"movie: {report.path} ({report.frame_count} frames at {report.fps:g} fps, view {report.view})")


@main.command()
@click.argument("out_dir", type=click.Path(file_okay=False, exists=True))
@click.option("--fps", type=click.FloatRange(0.01, MAX_FPS), default=None, help="Frames per second (default: the job's, 24).")
@click.option("--format", "fmt", type=click.Choice(["mp4", "mpg"]), default=None,
              help="H.264 .mp4, or MPEG-1 .mpg (the thesis' format); default: the job's, mp4.")
@click.option("--exposure", type=float, default=None, help="Exposure in stops (default: the job's, 0).")
@click.option("--allow-gaps", is_flag=True, help="Assemble even if frames of the job are missing (each is named).")
@click.option("--output", "output", type=click.Path(dir_okay=False), default=None,
              help="Movie file (default: beside OUT_DIR, named after it).")
@click.option("--view", type=click.Choice(VIEWS), default=None,
              help="Show the frames through this view instead of the one their EXRs record.")
@_user_errors
def movie(out_dir: str, fps: float | None, fmt: str | None, exposure: float | None, allow_gaps: bool,
          output: str | None, view: str | None) -> None:
    """(Re)assemble the movie of OUT_DIR's job from its frame plan; the settings given become the
    job's (a later render keeps them) unless --output names another file."""
    from renderfarm.farm.folderlock import output_lock
    from renderfarm.farm.job import assemble_movie
    from renderfarm.farm.jobfile import read_job
    from renderfarm.io.movie import MovieSettings

    with output_lock(Path(out_dir)):  # the job file is rewritten; a render into the folder must not race it
        record = read_job(out_dir)
        job = record.movie if record else {}
        settings = MovieSettings(fps=job.get("fps", 24.0) if fps is None else fps,
                                 format=fmt or _format_of(output) or job.get("format", "mp4"),
                                 exposure=job.get("exposure", 0.0) if exposure is None else exposure,
                                 allow_gaps=allow_gaps, view=view)
        _print_movie(assemble_movie(Path(out_dir), settings, output, stale=_stale_frames(Path(out_dir))))


@main.command(name="status")
@click.argument("out_dir", type=click.Path(file_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the status, every frame included, as JSON.")
@_user_errors
def status_command(out_dir: str, as_json: bool) -> None:
    """Where OUT_DIR's job stands: frames done, stale, failed (with reasons), missing or never
    rendered; time spent and left; the command that finishes it. Exit status 0 when the job is
    complete, 1 when frames are left to render, 2 on an error."""
    from renderfarm.farm.status import job_status

    status = job_status(Path(out_dir))
    click.echo(json.dumps(status.to_json()) if as_json else status.text())
    sys.exit(0 if status.complete else 1)


@main.command()
@click.argument("out_dir", type=click.Path(file_okay=False, exists=True))
@click.option("--frames", "frames_spec", default=None, help="Frames to export (default: every finished frame).")
@click.option("--output", "output", type=click.Path(file_okay=False), default=None,
              help="Folder for the PNGs (default: beside OUT_DIR, OUT_DIR-stills or OUT_DIR-thumbnails).")
@click.option("--view", type=click.Choice(VIEWS), default=None,
              help="Show the frames through this view instead of the one each EXR records.")
@click.option("--exposure", type=float, default=0.0, show_default=True, help="Exposure in stops.")
@click.option("--thumbnail", "max_size", type=click.IntRange(1), default=None, metavar="PIXELS",
              help="Thumbnails: shrink each frame to at most PIXELS on its longer side.")
@_user_errors
def stills(out_dir: str, frames_spec: str | None, output: str | None, view: str | None, exposure: float,
           max_size: int | None) -> None:
    """Write OUT_DIR's finished frames as PNG stills (8-bit bytes exactly as the view makes them)."""
    from renderfarm.farm.frames import parse_frames
    from renderfarm.farm.job import export_stills

    frames = None if frames_spec is None else parse_frames(frames_spec)
    report = export_stills(Path(out_dir), output, frames=frames, view=view, exposure=exposure, max_size=max_size)
    click.echo(report.summary())


@main.command()
@click.argument("out_dir", type=click.Path(file_okay=False, exists=True))
@click.option("--frames", "frames_spec", default=None, help="Frames to re-denoise (default: every finished frame).")
@click.option("--denoise-quality", type=click.Choice(list(DENOISE_QUALITIES)), default=None,
              help="OIDN's model (default: the one each frame was denoised with).")
@click.option("--no-movie", is_flag=True, help="Do not re-assemble the movie afterwards.")
@_user_errors
def denoise(out_dir: str, frames_spec: str | None, denoise_quality: str | None, no_movie: bool) -> None:
    """Denoise OUT_DIR's frames again from the raw, albedo and normal layers they keep."""
    from renderfarm.farm.folderlock import output_lock
    from renderfarm.farm.frames import parse_frames
    from renderfarm.farm.job import assemble_movie
    from renderfarm.farm.manifest import Manifest
    from renderfarm.frame.denoise import Denoiser, redenoise_exr

    with output_lock(Path(out_dir)):  # a render into the folder would rewrite the same frames
        manifest = Manifest(Path(out_dir))
        wanted = None if frames_spec is None else set(parse_frames(frames_spec))
        # Its frames by their EXR alone: a frame rewritten since (its colour overwritten, say) is
        # what re-denoising from the kept layers is for.
        frames = [(f, p) for f, p in manifest.done_frames(sized=False) if wanted is None or f in wanted]
        if not frames:
            raise RenderError(f"{out_dir}: no finished frames to denoise" + (f" in {frames_spec}" if frames_spec else ""))
        denoisers: dict[str, Denoiser] = {}
        try:
            for _, path in frames:
                redenoise_exr(path, denoisers, denoise_quality)
                manifest.rewritten(path.name)  # its new size is the frame's, not damage
        finally:
            manifest.save()  # the rewritten frames' sizes, also when one failed midway
            for denoiser in denoisers.values():
                denoiser.close()
        click.echo(f"{len(frames)} frame(s) denoised again in {out_dir}", err=True)
        if not no_movie:
            _print_movie(assemble_movie(Path(out_dir)))


def _resolution(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise RenderError(f"--resolution {text!r}: expected WxH, e.g. 320x240") from None
    if w < 1 or h < 1:
        raise RenderError(f"--resolution {text!r}: width and height must be at least 1")
    return w, h


def _cluster_size(scheduler: str | None, cluster: str | None) -> int | None:
    if cluster is None:
        return None
    if scheduler:
        raise RenderError("give one of --scheduler ADDRESS and --cluster local:N, not both")
    kind, _, n = cluster.partition(":")
    if kind != "local" or not n.isdigit() or int(n) < 1:
        raise RenderError(f"--cluster {cluster!r}: expected local:N with N >= 1, e.g. local:4")
    return int(n)


@main.command()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object with every check.")
def doctor(as_json: bool) -> None:
    """Try each tool render-anim needs on this machine (ffmpeg, each Mitsuba variant and libLLVM,
    the denoiser, the C preprocessor, the demo scene) and say how to fix what fails. Exit status 1
    when the main job (parse, render, encode the movie) cannot run."""
    from renderfarm.checks.doctor import diagnose, format_diagnosis

    diagnosis = diagnose()
    if as_json:
        click.echo(json.dumps({**diagnosis.to_json(), "versions": versions()}, indent=2))
    else:
        click.echo(", ".join(f"{name} {v}" for name, v in versions().items()))
        for line in format_diagnosis(diagnosis):
            click.echo(line)
    sys.exit(0 if diagnosis.can_run else 1)


@main.command()
@click.argument("out_dir", type=click.Path(file_okay=False, exists=True))
@click.option("--port", type=click.IntRange(0, 65535), default=0,
              help="Port on 127.0.0.1 to serve the page on (default: a free one).")
@click.option("--browser/--no-browser", default=None,
              help="Open the page in a web browser (default: where there is a display).")
@_user_errors
def view(out_dir: str, port: int, browser: bool | None) -> None:
    """Look at a render job in a local web page: contact sheet, player, provenance, re-render
    commands; or at the golden-check report in OUT_DIR (render/check/NAME)."""
    from renderfarm.viewer.server import serve

    serve(Path(out_dir), port, browser=browser, echo=click.echo)


@main.command()
@click.argument("out_dir", type=click.Path(file_okay=False, exists=True))
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
              help="The image to write, PNG, JPEG or WebP by its suffix (default: beside OUT_DIR, OUT_DIR-sheet.png).")
@click.option("--size", type=click.IntRange(16, 1024), default=None, metavar="PIXELS",
              help="Thumbnail size, on the longer side (default 160).")
@click.option("--columns", type=click.IntRange(1), default=None, help="Thumbnails across (default: up to 8).")
@_user_errors
def sheet(out_dir: str, output: str | None, size: int | None, columns: int | None) -> None:
    """Write OUT_DIR's contact sheet as one PNG: every frame's thumbnail with its value, failed,
    stale and missing frames marked (for mail and CI artefacts)."""
    from renderfarm.viewer.jobdata import write_job_sheet

    result = write_job_sheet(Path(out_dir), Path(output) if output else None, cell=size, columns=columns)
    counts = ", ".join(f"{n} {state}" for state, n in result.counts.items() if n)
    click.echo(f"sheet: {result.path} ({result.layout.columns} x {result.layout.rows} frames: {counts})")


CHECK_OPTIONS = [
    click.option("--golden", "golden_dir", required=True, type=click.Path(file_okay=False),
                 help="Golden folder (golden.json, per-frame pose JSON and EXR)."),
    click.option("--frames", "frames_spec", default=None, help="Frames to check (default: all the golden's frames; "
                 "with --update and no golden: 0)."),
    click.option("--update", is_flag=True, help="Rewrite the golden from this scene (explicitly; never automatic)."),
    click.option("--report", "report_dir", type=click.Path(file_okay=False), default=None,
                 help="Folder for the HTML failure report (default render/check/<golden folder name>)."),
    click.option("--variant", type=click.Choice(list(VARIANTS)), default="auto",
                 show_default=True, help="Mitsuba variant; pixels are compared only against a golden of the same one."),
    click.option("--spp", type=click.IntRange(1), default=None, help="With --update: samples per pixel (default 1024)."),
    click.option("--resolution", default=None, help="With --update: WxH (default 64x64)."),
    click.option("--seed", type=int, default=None, help="With --update: base seed (default 0)."),
    click.option("--denoise", is_flag=True, default=None,
                 help="With --update: render checks through the denoiser (the raw layer is compared)."),
    click.option("--compat", type=click.Choice(["booga"]), default=None,
                 help="With --update: the original's numbers and pictures (implies --integrator whitted)."),
    click.option("--integrator", type=click.Choice(INTEGRATORS), default=None, help="With --update: the integrator."),
    click.option("--snapshots-only", is_flag=True, help="Layer 1 only: compare posed scenes, render nothing."),
    click.option("--require-pixels", is_flag=True, help="Fail (exit 1) when the pixel layer is skipped."),
    click.option("--statistical", is_flag=True,
                 help="Layer 3: a Welch t-test against a high-sample reference, valid across backends "
                      "(slow; with --update, makes the reference)."),
]


@main.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@_options(CHECK_OPTIONS)
@_user_errors
def check(scene: str, golden_dir: str, frames_spec: str | None, update: bool, report_dir: str | None, variant: str,
          spp: int | None, resolution: str | None, seed: int | None, denoise: bool | None, compat: str | None,
          integrator: str | None, snapshots_only: bool, require_pixels: bool, statistical: bool) -> None:
    """Check SCENE against golden posed-scene snapshots and pixel images: exit 0 pass, 1 fail, 2 error."""
    from dataclasses import replace

    from renderfarm.checks.golden import GoldenSettings, run_check
    from renderfarm.farm.frames import parse_frames

    if statistical:
        _check_statistical(scene, golden_dir, frames_spec, update, variant)
        return
    frames = parse_frames(frames_spec) if frames_spec else None
    settings = None
    if spp is not None or resolution is not None or seed is not None or denoise or compat or integrator:
        if not update:
            raise RenderError("--spp, --resolution, --seed, --denoise, --compat and --integrator only apply with "
                              "--update (a check renders with the golden's settings)")
        settings, integrator = GoldenSettings(), integrator_for(compat, integrator)
        settings = replace(settings, spp=spp or settings.spp, resolution=_resolution(resolution) or settings.resolution,
                           base_seed=settings.base_seed if seed is None else seed,
                           denoise=bool(denoise) and integrator == "path",  # whitted frames have no noise
                           compat=compat, integrator=integrator)
    report = report_dir or str(Path("render") / "check" / Path(golden_dir).name)
    result = run_check(scene, golden_dir, frames=frames, update=update, variant=variant, report_dir=report,
                       settings=settings, pixels=not snapshots_only)
    click.echo(result.text(), err=result.exit_code == 2)
    code = result.exit_code
    if code == 0 and require_pixels and any(fc.pixels_skipped for fc in result.frames):
        click.echo("error: the pixel layer was skipped and --require-pixels was given", err=True)
        code = 1
    sys.exit(code)


def _check_statistical(scene: str, golden_dir: str, frames_spec: str | None, update: bool, variant: str) -> None:
    """Layer 3 of `check`: a Welch t-test against a high-sample reference (or, with `update`, make it)."""
    from renderfarm.checks import statistical
    from renderfarm.farm.frames import parse_frames
    from renderfarm.scene import backend

    parsed = _parse(scene, False, "auto")
    frames = parse_frames(frames_spec) if frames_spec else None
    choice = backend.choose(variant)
    mi = backend.activate(choice)
    if update:
        Path(golden_dir).mkdir(parents=True, exist_ok=True)
        statistical.make_reference(parsed, frames or [0.0], golden_dir, statistical.StatSettings(), mi, choice.variant)
        click.echo(f"statistical reference written to {golden_dir} ({choice.variant})")
        return
    results = statistical.check_against_reference(parsed, golden_dir, frames, mi, choice.variant)
    ok = all(r.passed for _, r in results)
    click.echo(f"{'PASS' if ok else 'FAIL'}: {scene} against the statistical reference in {golden_dir} "
               f"(this run: {choice.variant})")
    for f, r in results:
        click.echo(f"  frame {f:g}: layer 3 (statistical) {r.summary()}")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
