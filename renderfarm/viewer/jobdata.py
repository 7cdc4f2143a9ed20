"""What the viewer and the contact sheet show of a folder: a render job's frames, their states and
provenance (renderfarm.farm.status, the one source of truth that `render-anim status` reports
too), the job's fps, and the golden-check reports that belong to it; or, for a folder that
`render-anim check` wrote, the report itself.
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from renderfarm.errors import RenderError

DEFAULT_FPS = 24.0
REPORT_PAGE = "index.html"  # what renderfarm.checks.golden.write_report writes
_TITLE = re.compile(r"<title>(.*?)</title>", re.S)
_CHECK_TITLE = "render-anim check: "


def frame_label(value: float) -> str:
    """A frame's value as people write it (12, 12.5), exact where %g would round it."""
    short = f"{value:g}"
    return short if float(short) == value else repr(value)


def is_report_folder(folder: Path) -> bool:
    """True if `folder` holds a golden-check failure report (and is no render folder)."""
    from renderfarm.farm.status import is_render_folder

    folder = Path(folder)
    return (folder / REPORT_PAGE).is_file() and not is_render_folder(folder)


def report_title(folder: Path) -> str:
    """The <title> of the report page in `folder` ("render-anim check: SCENE"), or its folder name."""
    try:
        match = _TITLE.search((Path(folder) / REPORT_PAGE).read_text(errors="replace")[:4096])
    except OSError:
        match = None
    return html.unescape(match.group(1)).strip() if match else Path(folder).name


def find_reports(out: Path, scene: str | None) -> list[dict[str, str]]:
    """The check reports beside a render folder (`render/check/*/` for `render/<stem>`, where
    `render-anim check` writes them by default) of the job's scene (all of them when the scene
    is unknown), as {"name", "title"}."""
    check = Path(out).resolve().parent / "check"
    found = []
    for folder in sorted(check.glob(f"*/{REPORT_PAGE}")) if check.is_dir() else []:
        title = report_title(folder.parent)
        checked = title.removeprefix(_CHECK_TITLE)
        if scene is None or Path(checked).name == Path(scene).name:
            found.append({"name": folder.parent.name, "title": title})
    return found


def job_fps(record: Any) -> float:
    """The job's movie frame rate (job.json's movie.fps), DEFAULT_FPS without a job file."""
    fps = (record.movie or {}).get("fps") if record is not None else None
    return float(fps) if fps else DEFAULT_FPS


def folder_json(folder: Path, *, check_current: bool = True) -> dict[str, Any]:
    """The viewer's /api/job: for a render folder, renderfarm.farm.status's JSON with "kind":
    "job", the folder's "name", the "fps" to play at, each frame's "label" and "has_file", and the check
    "reports" of its scene; for a report folder {"kind": "report", "name", "title"}."""
    from renderfarm.farm.manifest import Manifest
    from renderfarm.farm.status import job_status

    folder = Path(folder)
    if is_report_folder(folder):
        return {"kind": "report", "name": folder.name, "title": report_title(folder)}
    status = job_status(folder, check_current=check_current)
    data = status.to_json()
    manifest = Manifest(folder)
    for entry in data["frames"]:
        entry["label"] = frame_label(entry["frame"])
        # A failed frame may keep the file of an earlier render: the page shows what there is, if
        # it is intact (an emptied or overwritten EXR has no picture to show, only an error).
        entry["has_file"] = entry["state"] not in ("missing", "never") and manifest.intact(entry["file"])
    data.update(kind="job", name=folder.resolve().name, fps=job_fps(status.record),
                reports=find_reports(folder, status.scene))
    return data


def requested_frames(folder: Path, spec: str) -> list[float]:
    """The frames of the frame spec `spec` (renderfarm.farm.frames; empty: none), each of which
    the job in `folder` has (its plan, or a frame its manifest records): a RenderError naming
    those it has not, since a command for them would render frames outside the job."""
    from renderfarm.farm.frames import parse_frames
    from renderfarm.farm.jobfile import frames_spec
    from renderfarm.farm.status import job_status

    if not spec.strip():
        return []
    frames = parse_frames(spec)
    known = {f.frame for f in job_status(folder, check_current=False).frames}
    unknown = [f for f in frames if f not in known]
    if unknown:
        def short(values: list[float]) -> str:  # a spec of irregular frames can be long
            text = frames_spec(values)
            return text if len(text) <= 120 else text[:120].rsplit(",", 1)[0] + f",... ({len(values)} frames)"

        raise RenderError(f"frame(s) {short(unknown)} not in the job (its frames: {short(sorted(known)) or 'none'})")
    return frames


def current_frames(folder: Path, frames: list[float]) -> list[float]:
    """Those of `frames` that are done and current in the job in `folder` (renderfarm.farm.status,
    the scene parsed: as far as could be checked), which a run skips unless --force."""
    from renderfarm.farm.status import job_status

    wanted = set(frames)
    return [f.frame for f in job_status(folder).frames if f.frame in wanted and f.state == "done"] if wanted else []


def rerender_command(folder: Path, frames: list[float], *, force: bool | None = None) -> str:
    """The exact command that renders `frames` of the job in `folder` again with its settings;
    with --force when one of them is done and current (a run would skip it: "1 of 1 frames are
    current and skipped"), or as `force` says."""
    from renderfarm.farm.jobfile import read_job, render_command
    from renderfarm.farm.manifest import Manifest

    record = read_job(folder)
    scene = record.scene if record is not None else Manifest(folder).recorded_scene
    if not scene:
        raise RenderError(f"{folder}: neither its job file nor its manifest names the scene")
    if not Path(scene).exists():  # a command naming it would fail: the job follows the scene's new path
        raise RenderError(f"the job's scene {scene} is gone: render with its new path "
                          f"(render-anim NEW/PATH/{Path(scene).name} --out {Path(folder).resolve()})")
    if force is None:
        force = bool(current_frames(folder, frames))
    # The folder as an absolute path: the command is pasted into other terminals, other folders.
    return render_command(scene, Path(folder).resolve(), frames, force=force)


def command_json(folder: Path, spec: str) -> dict[str, Any]:
    """The viewer's /api/command: {"command": the command that renders the frames of the frame
    spec `spec` again (requested_frames; empty: the job's own command, which renders what is not
    done), "spec": their spec (None for none), "current": how many of them are done and current,
    "force": whether the command has --force (for those: a run would skip them without)}."""
    from renderfarm.farm.jobfile import frames_spec

    frames = requested_frames(folder, spec)
    current = current_frames(folder, frames)
    return {"command": rerender_command(folder, frames, force=bool(current)),
            "spec": frames_spec(frames) if frames else None, "current": len(current), "force": bool(current)}


@dataclass(slots=True)
class JobSheet:
    """A written contact sheet: its path, layout and the frame counts by state."""

    path: Path
    layout: Any  # renderfarm.io.sheet.SheetLayout
    counts: dict[str, int]


def sheet_cells(folder: Path, frames: list[dict[str, Any]], cell: int) -> list[Any]:
    """SheetCells of status frames (folder_json's, or FrameState.to_json() dicts): a thumbnail for
    each whose EXR is on disk, intact and readable (a failed frame may still have one from an
    earlier run)."""
    from renderfarm.io.sheet import SheetCell, thumbnail

    cells = []
    for f in frames:
        exr = Path(folder) / f["file"]
        image = None
        if f.get("has_file", f["state"] in ("done", "stale", "failed") and exr.is_file()):
            try:
                image = thumbnail(exr, cell)
            except RenderError:
                image = None  # unreadable: shown as a gap, its state says why
        cells.append(SheetCell(frame_label(f["frame"]), f["state"], image))
    return cells


def sheet_title(data: dict[str, Any]) -> str:
    """The sheet's heading: the folder, the scene and the counts of the states present."""
    counts = ", ".join(f"{n} {state}" for state, n in data["counts"].items() if n)
    scene = Path(data["scene"]).name if data.get("scene") else "unknown scene"
    return f"{data['name']}: {scene}, {len(data['frames'])} frame(s): {counts or 'none'}"


def write_job_sheet(folder: Path, dest: Path | None = None, *, cell: int | None = None,
                    columns: int | None = None) -> JobSheet:
    """The contact sheet of the render folder `folder` as one image, `dest` (default: beside it,
    <folder>-sheet.png) in the format its suffix names (renderfarm.io.sheet.sheet_format)."""
    from renderfarm.io.sheet import DEFAULT_THUMBNAIL, sheet_format, write_sheet

    folder = Path(folder)
    if is_report_folder(folder):
        raise RenderError(f"{folder} is a check report, not a render folder: open it with render-anim view")
    if dest is not None:
        sheet_format(dest)  # an unknown suffix is refused before any thumbnail is made
    data = folder_json(folder)
    if not data["frames"]:
        raise RenderError(f"{folder}: no frames recorded yet, nothing to put on a sheet")
    size = cell or DEFAULT_THUMBNAIL
    dest = Path(dest) if dest else folder.resolve().parent / f"{folder.resolve().name}-sheet.png"
    layout = write_sheet(dest, sheet_cells(folder, data["frames"], size), title=sheet_title(data), cell=size,
                         columns=columns)
    return JobSheet(dest, layout, data["counts"])
