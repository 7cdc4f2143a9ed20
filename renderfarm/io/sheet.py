"""Contact sheets: a job's frames as thumbnails in a grid, each frame's value under it, failed,
stale and missing frames marked; one image for mail and CI artefacts (`render-anim sheet`: PNG, or
the format its file's suffix names, JPEG, WebP, ..., written by Pillow), and the thumbnails the
viewer's page shows (`render-anim view`).

Thumbnails are made by renderfarm.io.stills.write_still (each frame through the view its EXR
records, shrunk in linear light) and cached in the output folder's `.thumbnails/`, one PNG per
frame and size whose modification time is set to the EXR's: a thumbnail is current exactly when
the two times are equal, so a re-rendered frame (a new EXR, renamed into place) gets a new one
whatever the clocks say. A folder that cannot be written (someone else's render) caches them in
the temporary folder instead.
"""

from __future__ import annotations

import errno
import hashlib
import os
import tempfile
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from renderfarm.errors import RenderError

THUMBNAIL_DIR = ".thumbnails"
DEFAULT_THUMBNAIL = 160  # pixels on the longer side: 8 across fit a mail or a CI page

# Marks of the states renderfarm.farm.status reports: the border colour, and the word under the
# value (none for a current frame: the sheet must stay quiet where nothing is wrong).
MARKS: dict[str, tuple[tuple[int, int, int], str]] = {
    "done": ((70, 70, 70), ""),
    "stale": ((230, 160, 30), "stale"),
    "failed": ((230, 40, 40), "FAILED"),
    "missing": ((150, 150, 150), "missing"),
    "never": ((110, 110, 110), "never rendered"),
}
# Pillow's save options for lossy formats: text and thin borders stay sharp at this quality.
SAVE_OPTIONS: dict[str, dict[str, int]] = {"JPEG": {"quality": 92}, "WEBP": {"quality": 92}}
BACKGROUND = (32, 32, 32)
TEXT = (220, 220, 220)

_locks: dict[Path, threading.Lock] = {}
_locks_guard = threading.Lock()


def _lock_for(path: Path) -> threading.Lock:
    # One lock per thumbnail: the viewer's server asks for many at once from several threads, and
    # two threads making the same one would do the work twice (harmless, atomic writes, but slow).
    with _locks_guard:
        return _locks.setdefault(path, threading.Lock())


def _fallback_cache(folder: Path) -> Path:
    digest = hashlib.sha256(str(folder.resolve()).encode()).hexdigest()[:16]
    return Path(tempfile.gettempdir()) / "render-anim-thumbnails" / digest


def thumbnail(exr: str | os.PathLike[str], max_size: int = DEFAULT_THUMBNAIL, cache: Path | None = None) -> Path:
    """The cached thumbnail PNG of the EXR frame `exr` (at most `max_size` pixels on its longer
    side), made now if it is missing or older or newer than the EXR. `cache` defaults to the
    frame's folder's THUMBNAIL_DIR. A RenderError if the EXR cannot be read."""
    from .stills import write_still

    exr = Path(exr)
    stat = exr.stat()
    folders = [cache or exr.parent / THUMBNAIL_DIR, _fallback_cache(exr.parent)]
    for folder in folders:
        png = folder / f"{exr.stem}.{max_size}.png"
        with _lock_for(png):
            try:
                if png.stat().st_mtime_ns == stat.st_mtime_ns:
                    return png
            except OSError:
                pass
            try:
                folder.mkdir(parents=True, exist_ok=True)
                write_still(exr, png, max_size=max_size)
                os.utime(png, ns=(stat.st_atime_ns, stat.st_mtime_ns))
                return png
            except OSError as err:
                if not isinstance(err, PermissionError) and err.errno != errno.EROFS:
                    raise  # a full disk or the like: the caller's to report
                # a read-only output folder: the temporary one
    raise PermissionError(f"cannot write a thumbnail of {exr} in {folders[0]} or {folders[1]}")


@dataclass(slots=True)
class SheetCell:
    """One frame on a sheet: the text under it (its value), its state (a key of MARKS) and its
    thumbnail PNG, if it has one."""

    label: str
    state: str
    image: Path | None = None


@dataclass(frozen=True, slots=True)
class SheetLayout:
    """Where things are on a sheet (pixels): `columns` cells of `cell` x `cell` thumbnail boxes
    with a `caption` strip under each, `gap` between them and around, a `title` strip on top."""

    count: int
    columns: int
    cell: int
    caption: int = 30
    gap: int = 8
    title: int = 28

    @property
    def rows(self) -> int:
        return max(1, -(-self.count // self.columns))

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the whole sheet."""
        return (self.gap + self.columns * (self.cell + self.gap),
                self.title + self.gap + self.rows * (self.cell + self.caption + self.gap))

    def box(self, index: int) -> tuple[int, int, int, int]:
        """(left, top, right, bottom) of cell `index`'s thumbnail box (right and bottom exclusive)."""
        row, col = divmod(index, self.columns)
        left = self.gap + col * (self.cell + self.gap)
        top = self.title + self.gap + row * (self.cell + self.caption + self.gap)
        return left, top, left + self.cell, top + self.cell


def layout_for(count: int, cell: int = DEFAULT_THUMBNAIL, columns: int | None = None) -> SheetLayout:
    """The layout of a sheet of `count` frames: `columns` across (default up to 8)."""
    return SheetLayout(count, max(1, min(columns or 8, count or 1)), cell)


def _font(size: int):  # noqa: ANN202 - a PIL font
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)  # scalable where Pillow has FreeType
    except (TypeError, OSError):
        return ImageFont.load_default()


def _fitted(draw, text: str, font, width: int) -> str:  # noqa: ANN001 - PIL's draw and font
    """`text`, cut with an ellipsis to fit `width` pixels (a narrow sheet of a few frames)."""
    if draw.textlength(text, font=font) <= width:
        return text
    while text and draw.textlength(text + "...", font=font) > width:
        text = text[:-1]
    return text + "..."


def render_sheet(cells: Sequence[SheetCell], *, title: str = "", cell: int = DEFAULT_THUMBNAIL,
                 columns: int | None = None) -> np.ndarray:
    """The sheet of `cells` as an (H, W, 3) uint8 image (see SheetLayout): each thumbnail centred
    in its box, a border and a word marking every frame not done, a cross where there is no image."""
    from PIL import Image, ImageDraw

    lay = layout_for(len(cells), cell, columns)
    sheet = Image.new("RGB", lay.size, BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    small, big = _font(12), _font(14)
    draw.text((lay.gap, lay.gap // 2 + 4), _fitted(draw, title, big, lay.size[0] - 2 * lay.gap), fill=TEXT, font=big)
    for i, c in enumerate(cells):
        colour, word = MARKS.get(c.state, MARKS["failed"])
        left, top, right, bottom = lay.box(i)
        draw.rectangle((left, top, right - 1, bottom - 1), fill=(20, 20, 20))
        if c.image is not None:
            with Image.open(c.image) as im:
                thumb = im.convert("RGB")
            room = cell - 6
            k = room // max(thumb.size)
            if k > 1:  # a tiny render (a test's 48 x 48) in whole pixels, as the check reports show them
                thumb = thumb.resize((thumb.width * k, thumb.height * k), Image.Resampling.NEAREST)
            thumb.thumbnail((room, room))  # a bigger cached entry than the cell
            sheet.paste(thumb, (left + (cell - thumb.width) // 2, top + (cell - thumb.height) // 2))
        else:  # no picture: a cross, so a gap is seen at a glance, not taken for a dark frame
            draw.line((left + 12, top + 12, right - 13, bottom - 13), fill=colour, width=2)
            draw.line((left + 12, bottom - 13, right - 13, top + 12), fill=colour, width=2)
        width = 1 if c.state == "done" else 3
        draw.rectangle((left, top, right - 1, bottom - 1), outline=colour, width=width)
        caption = c.label + (f"  {word}" if word else "")
        draw.text((left + 2, bottom + 6), caption, fill=TEXT if c.state == "done" else colour, font=small)
    return np.asarray(sheet)


def sheet_format(path: str | os.PathLike[str]) -> str:
    """The image format the suffix of `path` names ("PNG", "JPEG", "WEBP", ...: one Pillow
    writes), or a RenderError for a suffix that names none (a sheet is never written in one
    format under another's name)."""
    from PIL import Image

    Image.init()  # every plugin registered, not only the few Pillow loads up front
    suffix = Path(path).suffix.lower()
    found = Image.registered_extensions().get(suffix)
    if found is None or found not in Image.SAVE:
        why = f"its suffix {suffix!r} names no format Pillow writes" if suffix else "it has no suffix"
        raise RenderError(f"{path}: cannot tell which image format to write ({why}); name it .png, .jpg or .webp")
    return found


def write_sheet(path: str | os.PathLike[str], cells: Sequence[SheetCell], *, title: str = "",
                cell: int = DEFAULT_THUMBNAIL, columns: int | None = None) -> SheetLayout:
    """render_sheet written as the image `path` (atomically) in the format its suffix names
    (sheet_format); returns its layout."""
    from PIL import Image

    from .atomic import atomic_path
    from .tonemap import write_png

    fmt = sheet_format(path)
    image = render_sheet(cells, title=title, cell=cell, columns=columns)
    if fmt == "PNG":
        write_png(path, image)
    else:
        try:
            with atomic_path(path, Path(path).suffix + ".tmp") as tmp:
                Image.fromarray(image).save(tmp, format=fmt, **SAVE_OPTIONS.get(fmt, {}))
        except (KeyError, ValueError, OSError) as err:
            if isinstance(err, OSError) and err.errno is not None:
                raise  # the disk's error (full, read-only): the caller's to report, as for a PNG
            # A format Pillow names but cannot write an RGB picture in (a plugin it lacks, a 1-bit one).
            raise RenderError(f"{path}: Pillow cannot write a sheet as {fmt} ({err}); name it .png, .jpg or "
                              ".webp") from None
    return layout_for(len(cells), cell, columns)
