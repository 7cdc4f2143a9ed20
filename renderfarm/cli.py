"""The `render-anim` command line: parses arguments, calls one function, prints. No logic here."""

from __future__ import annotations

import json
import sys
import time

import click

import bsdl
from bsdl.info import summarize

from . import __version__


def _fail(err: bsdl.BSDLError) -> None:
    for w in err.warnings:
        click.echo(w.format(), err=True)
    click.echo(err.format(), err=True)
    sys.exit(2)


def _print_warnings(scene: bsdl.Scene) -> None:
    for w in scene.warnings:
        click.echo(w.format(), err=True)


def _parse(path: str, strict: bool, preprocessor: str) -> bsdl.Scene:
    try:
        return bsdl.parse(path, strict=strict, preprocessor=preprocessor)
    except bsdl.BSDLError as err:
        _fail(err)
        raise AssertionError("unreachable") from None
    except RecursionError:
        click.echo(f"{path}: error: scene too deeply nested to process", err=True)
        sys.exit(2)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="render-anim")
def main() -> None:
    """render-anim: render BSDL 3D animations (BOOGA, 1996) with Mitsuba 3."""


def _scene_options(fn):  # noqa: ANN001, ANN202
    fn = click.option("--strict", is_flag=True, help="Treat warnings as errors.")(fn)
    fn = click.option("--preprocessor", type=click.Choice(["auto", "cpp", "pcpp"]), default="auto",
                      show_default=True, help="C preprocessor: GNU cpp (as the original) or pcpp.")(fn)
    return fn


@main.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@_scene_options
def info(scene: str, as_json: bool, strict: bool, preprocessor: str) -> None:
    """Summarise SCENE: camera, lights, object and material counts, animations, warnings."""
    started = time.perf_counter()
    parsed = _parse(scene, strict, preprocessor)
    summary = summarize(parsed)
    summary["parse_seconds"] = round(time.perf_counter() - started, 4)
    if as_json:
        click.echo(json.dumps(summary, indent=2))
        return
    _print_warnings(parsed)
    click.echo(format_summary(summary))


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
    for what, count in s["unsupported"].items():
        out.append(f"note        {count} x {what}")
    if s["warnings"]:
        out.append(f"warnings    {len(s['warnings'])} (printed above)")
    return "\n".join(out)


@main.command(name="pose")
@click.argument("scene", type=click.Path(dir_okay=False))
@click.option("--frame", "frame", type=float, help="One frame (a real number).")
@click.option("--frames", "frames_spec", help="Frames: values and half-open ranges, e.g. 0:24:0.5,30.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON Lines, one object per frame.")
@click.option("--compat", type=click.Choice(["booga"]), default=None,
              help="Reproduce the original's numbers exactly, quirks included.")
@_scene_options
def pose_command(scene: str, frame: float | None, frames_spec: str | None, as_json: bool, compat: str | None,
                 strict: bool, preprocessor: str) -> None:
    """Print what the renderer will see at each frame: camera, lights, shapes with world matrices."""
    from bsdl.pose import pose, to_json

    from . import RenderError
    from .frames import parse_frames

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
        try:
            posed = pose(parsed, f, compat=compat, cache=cache)
        except bsdl.BSDLError as err:
            _fail(err)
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


if __name__ == "__main__":
    main()
