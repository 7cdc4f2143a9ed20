"""The viewer's web server: the standard library's ThreadingHTTPServer on 127.0.0.1 (a free port
unless one is asked for), serving the page (static/), the folder's data and its images.

Routes (GET):

    /                        the page (static/index.html); /static/NAME its script and style
    /api/job                 the folder: renderfarm.viewer.jobdata.folder_json (the status JSON
                             of `render-anim status --json`, plus kind, name, fps, labels, reports)
    /api/command?frames=SPEC {"command": the exact command that re-renders those frames (a frame
                             spec, `2,3` or `0-5`, of frames the job has; with --force when one
                             of them is done and current), "spec", "current": how many are, "force"}
    /api/frame/FILE          what FILE's EXR header records (variant, view, versions, ...) and its size
    /thumb/FILE              FILE's cached thumbnail (renderfarm.io.sheet.thumbnail)
    /frame/FILE?exposure=S   FILE at full size through its recorded view, S stops brighter
    /sheet.png               the contact sheet, as `render-anim sheet` writes it
    /report/NAME             a file of the check report being viewed (a report folder)
    /reports/REPORT/NAME     a file of the check report REPORT beside the job (render/check/REPORT)

Exposure is applied here, from the EXR, and not in the browser: the page only ever has 8-bit
pixels, in which everything brighter than white is already clipped and every dark value already
rounded, so a client-side exposure could only scale the clipped bytes; from the float frame the
player shows exactly what `render-anim movie --exposure S` would encode (same view, same bytes
before compression). Frames made at one exposure are kept in memory (FrameCache), so playing the
sequence back again costs nothing.
"""

from __future__ import annotations

import errno
import io
import json
import math
import mimetypes
import os
import sys
import tempfile
import threading
import webbrowser
from collections import OrderedDict
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

from renderfarm.errors import RenderError

from . import jobdata

HOST = "127.0.0.1"  # never another interface: the page has no authentication
STATIC = ("index.html", "viewer.js", "viewer.css")
MAX_EXPOSURE = 20.0  # stops either way: far past anything useful, short of overflowing a float32
FRAME_CACHE_BYTES = 256 * 1024 * 1024


class NotFound(Exception):
    """A request for something the folder does not have (HTTP 404)."""


class FrameCache:
    """PNG bytes of full-size frames at an exposure, least recently used dropped past a byte budget;
    keyed by the EXR's modification time too, so a re-rendered frame is made again."""

    def __init__(self, budget: int = FRAME_CACHE_BYTES) -> None:
        self.budget = budget
        self._items: OrderedDict[tuple[str, int, float], bytes] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, exr: Path, exposure: float) -> bytes:
        key = (str(exr), exr.stat().st_mtime_ns, exposure)
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
        data = frame_png(exr, exposure)
        with self._lock:
            if key not in self._items:
                self._items[key] = data
                self._bytes += len(data)
            while self._bytes > self.budget and len(self._items) > 1:
                _, old = self._items.popitem(last=False)
                self._bytes -= len(old)
        return data


def frame_png(exr: Path, exposure: float = 0.0) -> bytes:
    """The EXR frame `exr` as PNG bytes through the view its header records, `exposure` stops
    brighter: the pixels renderfarm.io.stills.write_still would write."""
    from PIL import Image

    from renderfarm.io.stills import still_image

    pixels, _ = still_image(exr, exposure=exposure)
    buffer = io.BytesIO()
    # compress_level 1: a local page, where encoding time matters and size hardly does.
    Image.fromarray(pixels).save(buffer, "PNG", compress_level=1)
    return buffer.getvalue()


# What a frame's EXR header says about how it was made (renderfarm.frame.render writes them).
HEADER_FIELDS = ("variant", "view", "integrator", "spp_taken", "max_depth", "denoised", "time_limit", "motion_blur",
                 "render_anim_version", "mitsuba_version", "drjit_version", "scene_hash")


def frame_header(exr: Path) -> dict[str, Any]:
    """The provenance in the EXR frame `exr`'s header (HEADER_FIELDS it has) and its size."""
    from renderfarm.io.exr import read_exr_header

    try:
        (width, height), header = read_exr_header(exr)  # no pixels: provenance is all the header
    except Exception as exc:  # OpenEXR fails in many ways (missing, truncated, not an EXR)
        raise RenderError(f"cannot read {exr}: {exc}") from None
    found = {k: header[k] for k in HEADER_FIELDS if isinstance(header.get(k), (int, float, str))}
    return {**found, "size": f"{width}x{height}"}


def _inside(root: Path, name: str) -> Path:
    """`root`/`name` if it is a file inside `root` (a request never reaches outside the folder)."""
    root = root.resolve()
    path = (root / name).resolve()
    if not name or not path.is_relative_to(root) or not path.is_file():
        raise NotFound(f"no file {name!r} here")
    return path


class ViewerServer(ThreadingHTTPServer):
    """The viewer of the render (or check report) folder `folder`, listening on HOST:`port`
    (0: a free one) once made; serve_forever() serves it."""

    daemon_threads = True  # a browser keeps connections open: they must not hold up the exit

    def __init__(self, folder: str | os.PathLike[str], port: int = 0) -> None:
        from renderfarm.farm.status import is_render_folder

        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise RenderError(f"{folder}: no such folder")
        self.kind = "report" if jobdata.is_report_folder(self.folder) else "job"
        if self.kind == "job" and not is_render_folder(self.folder):
            raise RenderError(f"{folder}: neither a render folder (no job.json or manifest.json) nor a check "
                              f"report (no {jobdata.REPORT_PAGE})")
        self.frames = FrameCache()
        try:
            super().__init__((HOST, port), ViewerHandler)
        except OSError as err:
            why = "the port is in use" if err.errno == errno.EADDRINUSE else (err.strerror or str(err))
            raise RenderError(f"cannot listen on {HOST}:{port}: {why}; choose another --port or leave it out "
                              "for a free one") from None

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"

    def report_folder(self, name: str | None) -> Path:
        """The folder of a check report: the viewed one (None), or REPORT beside the job."""
        if name is None:
            if self.kind != "report":
                raise NotFound("this folder is no check report")
            return self.folder
        if self.kind != "job" or name not in {r["name"] for r in jobdata.find_reports(self.folder, None)}:
            raise NotFound(f"no check report {name!r} beside this job")
        return self.folder.resolve().parent / "check" / name


class ViewerHandler(BaseHTTPRequestHandler):
    """One request (see the module docstring for the routes)."""

    server: ViewerServer
    protocol_version = "HTTP/1.1"  # keep-alive: a sheet is many small requests
    server_version = "render-anim-view"

    def do_GET(self) -> None:  # noqa: N802 - the standard library's name
        url = urlsplit(self.path)
        path, query = unquote(url.path), parse_qs(url.query)
        try:
            port = self.server.server_address[1]
            if self.headers.get("Host") not in (f"{HOST}:{port}", f"localhost:{port}"):
                # A page elsewhere that points its own name at 127.0.0.1 (DNS rebinding) reads nothing.
                raise NotFound("this viewer answers to 127.0.0.1 and localhost only")
            self._route(path, query)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the browser went away (a scrub past a frame cancels its request): nothing to answer
        except NotFound as err:
            self._send_json({"error": str(err)}, HTTPStatus.NOT_FOUND)
        except (RenderError, ValueError) as err:
            self._send_json({"error": str(err)}, HTTPStatus.UNPROCESSABLE_ENTITY)
        except Exception as err:  # noqa: BLE001 - one line in the terminal and the page, never a traceback
            print(f"view: {self.path}: {type(err).__name__}: {err}", file=sys.stderr)
            self._send_json({"error": f"{type(err).__name__}: {err}"}, HTTPStatus.INTERNAL_SERVER_ERROR)

    def _route(self, path: str, query: dict[str, list[str]]) -> None:
        server = self.server
        if path in ("/", "/index.html"):
            self._send_static("index.html")
        elif path == "/favicon.ico":
            self._send_bytes(b"", "image/x-icon", HTTPStatus.NO_CONTENT)  # none: quiet, not a 404 in the console
        elif path.startswith("/static/"):
            self._send_static(path.removeprefix("/static/"))
        elif path == "/api/job":
            self._send_json(jobdata.folder_json(server.folder))
        elif path == "/api/command":
            self._send_json(jobdata.command_json(server.folder, ",".join(query.get("frames", []))))
        elif path.startswith("/api/frame/"):
            self._send_json(frame_header(_inside(server.folder, path.removeprefix("/api/frame/"))))
        elif path.startswith("/thumb/"):
            from renderfarm.io.sheet import thumbnail

            png = thumbnail(_inside(server.folder, path.removeprefix("/thumb/")))
            self._send_bytes(png.read_bytes(), "image/png")
        elif path.startswith("/frame/"):
            exposure = float(query.get("exposure", ["0"])[0])
            if not math.isfinite(exposure) or abs(exposure) > MAX_EXPOSURE:
                raise ValueError(f"exposure must be between -{MAX_EXPOSURE:g} and {MAX_EXPOSURE:g} stops")
            exr = _inside(server.folder, path.removeprefix("/frame/"))
            self._send_bytes(server.frames.get(exr, exposure), "image/png")
        elif path == "/sheet.png":
            if server.kind != "job":
                raise NotFound("a check report has no contact sheet")
            with tempfile.TemporaryDirectory(prefix="render-anim-sheet-") as tmp:
                sheet = jobdata.write_job_sheet(server.folder, Path(tmp) / "sheet.png")
                self._send_bytes(sheet.path.read_bytes(), "image/png")
        elif path.startswith("/report/"):
            self._send_file(_inside(server.report_folder(None), path.removeprefix("/report/")))
        elif path.startswith("/reports/"):
            name, _, rest = path.removeprefix("/reports/").partition("/")
            self._send_file(_inside(server.report_folder(name), rest))
        else:
            raise NotFound(f"no page {path}")

    def _send_static(self, name: str) -> None:
        if name not in STATIC:
            raise NotFound(f"no page {name}")
        data = resources.files(__package__).joinpath("static", name).read_bytes()
        self._send_bytes(data, mimetypes.guess_type(name)[0] or "application/octet-stream")

    def _send_file(self, path: Path) -> None:
        self._send_bytes(path.read_bytes(), mimetypes.guess_type(path.name)[0] or "application/octet-stream")

    def _send_json(self, data: Any, status: HTTPStatus = HTTPStatus.OK) -> None:
        self._send_bytes(json.dumps(data).encode(), "application/json", status)

    def _send_bytes(self, data: bytes, content_type: str, status: HTTPStatus = HTTPStatus.OK) -> None:
        self.send_response(status)
        text = content_type.startswith(("text/", "application/json", "application/javascript"))
        self.send_header("Content-Type", content_type + ("; charset=utf-8" if text else ""))
        self.send_header("Content-Length", str(len(data)))
        # Frames and the job change under a viewer (a render in progress): always ask again.
        self.send_header("Cache-Control", "no-cache")
        self.end_headers()
        self.wfile.write(data)

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the standard library's name
        pass  # one line per thumbnail would bury the URL; errors are reported in do_GET


def _has_display() -> bool:
    """Whether a browser opened here would be seen: a desktop session, not a farm node over ssh
    (where webbrowser falls back to a text browser that takes over the terminal)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def start(folder: str | os.PathLike[str], port: int = 0) -> tuple[ViewerServer, threading.Thread]:
    """A viewer serving from a background thread (tests, notebooks); `server.shutdown()` ends it."""
    server = ViewerServer(folder, port)
    thread = threading.Thread(target=server.serve_forever, name="render-anim-view", daemon=True)
    thread.start()
    return server, thread


def serve(folder: str | os.PathLike[str], port: int = 0, *, browser: bool | None = None,
          echo: Callable[[str], Any] = print) -> None:
    """Serve the viewer of `folder` until Ctrl-C; open it in a browser if `browser` (None: where
    there is a display)."""
    server = ViewerServer(folder, port)
    echo(f"viewer of {folder} ({'check report' if server.kind == 'report' else 'render job'}): {server.url}")
    echo("Ctrl-C stops it")
    try:
        if browser or (browser is None and _has_display()):
            webbrowser.open(server.url)
        server.serve_forever()
    except KeyboardInterrupt:
        echo("viewer stopped")
    finally:
        server.server_close()
