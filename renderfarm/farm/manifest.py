"""The manifest of an output folder: which frames exist, with which settings (fingerprint), seed,
time taken and status.

Two files: `manifest.json`, a snapshot written atomically, and `manifest.journal`, one JSON line
per frame recorded since, appended and fsynced as each frame finishes. Loading replays the
journal over the snapshot; when the journal holds COMPACT_EVERY records or a quarter of the
frames, whichever is more (and when a run ends), the snapshot is rewritten and the journal
emptied. Recording a frame therefore costs one short fsynced append whatever the length of the
run (rewriting the whole snapshot per frame cost 28 ms at 1,000 frames and 215 ms at 10,000,
more than a frame takes), and the snapshots stay a fixed share of it (every 256 frames, 86,400
frames would have rewritten 20 MB 337 times, 1.6 s each). An interrupted run (Ctrl-C, kill, power
loss) never leaves the manifest corrupt and never forgets a finished frame: a torn last journal
line is ignored (at worst that one frame renders again).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from renderfarm.io.atomic import atomic_path

MANIFEST_NAME = "manifest.json"
JOURNAL_NAME = "manifest.journal"
FORMAT_VERSION = 1
COMPACT_EVERY = 256
EXR_MAGIC = bytes((0x76, 0x2F, 0x31, 0x01))  # the first four bytes of every OpenEXR file


@dataclass(slots=True)
class FrameRecord:
    frame: float
    file: str
    fingerprint: str
    seed: int
    seconds: float
    status: str  # "done" or "failed"
    error: str | None = None
    spp: int | None = None  # samples per pixel taken (a --time-limit render decides it per frame)
    time_limit: float | None = None  # the per-frame budget it was rendered with, if any
    bytes: int | None = None  # the file's size when it was recorded (None: recorded before sizes were)


def fingerprint(scene_hash: str, settings: dict[str, Any]) -> str:
    """What a frame's pixels depend on: the posed scene's hash and the render settings (which
    include the variant and the versions)."""
    text = json.dumps({"scene": scene_hash, "settings": settings}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:24]


class Manifest:
    """`manifest.json` in an output folder, keyed by frame file name."""

    def __init__(self, folder: Path, scene: str | None = None) -> None:
        self.folder = Path(folder)
        self.path = self.folder / MANIFEST_NAME
        self.journal_path = self.folder / JOURNAL_NAME
        self.scene = scene
        self.recorded_scene: str | None = None  # the scene the existing snapshot names, if any
        self.frames: dict[str, FrameRecord] = {}
        self._journal: Any = None  # the open journal file while records are being appended
        self._journaled = 0
        if self.path.exists():
            self._load()
        if self.journal_path.exists():
            self._replay()

    def _load(self) -> None:
        from renderfarm.errors import RenderError

        try:
            data = json.loads(self.path.read_text())
        except (OSError, ValueError) as exc:
            raise RenderError(f"{self.path}: unreadable manifest ({exc}); move it away to start afresh") from None
        if data.get("format") != FORMAT_VERSION:
            raise RenderError(f"{self.path}: manifest format {data.get('format')!r}, expected {FORMAT_VERSION}")
        self.recorded_scene = data.get("scene")
        self.scene = self.scene or self.recorded_scene
        for name, rec in data.get("frames", {}).items():
            self.frames[name] = FrameRecord(**rec)

    def _replay(self) -> None:
        try:
            lines = self.journal_path.read_text().splitlines()
        except OSError:
            return
        for line in lines:
            try:
                rec = FrameRecord(**json.loads(line))
            except (ValueError, TypeError):
                continue  # a line torn by a crash: that frame is simply not recorded
            self.frames[rec.file] = rec
            self._journaled += 1

    def intact(self, name: str, *, sized: bool = True) -> bool:
        """True if frame file `name` is on disk as it was written: its recorded size (where one
        was recorded; not with `sized` False) and an EXR's magic number. An emptied, truncated or
        overwritten file is not: it renders again instead of failing the movie."""
        path = self.folder / name
        try:
            size = path.stat().st_size
            with open(path, "rb") as fh:
                magic = fh.read(4)
        except OSError:
            return False
        rec = self.frames.get(name)
        return magic == EXR_MAGIC and (not sized or rec is None or rec.bytes is None or rec.bytes == size)

    def rewritten(self, name: str) -> None:
        """Record that frame file `name` was rewritten in place on purpose (`render-anim denoise`):
        its new size is the one `intact` expects (in memory: `save` writes it, once for many)."""
        rec = self.frames.get(name)
        if rec is not None:
            rec.bytes = (self.folder / name).stat().st_size

    def is_current(self, name: str, fp: str) -> bool:
        """True if frame file `name` was rendered with fingerprint `fp` and is still on disk, intact."""
        rec = self.frames.get(name)
        return rec is not None and rec.status == "done" and rec.fingerprint == fp and self.intact(name)

    def record(self, rec: FrameRecord) -> None:
        """Record a frame durably (an fsynced journal line), compacting now and then (see above)."""
        self.frames[rec.file] = rec
        if self._journal is None:
            self.folder.mkdir(parents=True, exist_ok=True)
            if not self.path.exists():
                self.save()  # the snapshot names the scene and the format from the first frame on
            self._journal = open(self.journal_path, "a", encoding="utf-8")  # noqa: SIM115 - kept open
        self._journal.write(json.dumps(asdict(rec)) + "\n")
        self._journal.flush()
        os.fsync(self._journal.fileno())
        self._journaled += 1
        if self._journaled >= max(COMPACT_EVERY, len(self.frames) // 4):
            self.save()

    def close(self) -> None:
        """Fold the journal into the snapshot (the end of a run)."""
        if self._journaled or self._journal is not None or (
                self.journal_path.exists() and self.journal_path.stat().st_size):
            self.save()

    def forget_all(self) -> None:
        """Drop every record (their files stay on disk, outside the manifest and the movie) and
        write the empty snapshot: the folder starts afresh for another scene."""
        self.frames.clear()
        self.save()
        self.recorded_scene = self.scene

    def done_frames(self, *, sized: bool = True) -> list[tuple[float, Path]]:
        """(frame, path) of every finished frame whose file is intact (`intact`), in frame order."""
        out = [(r.frame, self.folder / r.file) for r in self.frames.values()
               if r.status == "done" and self.intact(r.file, sized=sized)]
        return sorted(out)

    def save(self) -> None:
        """Write the whole snapshot atomically, then empty the journal (in this order: a crash in
        between replays records the snapshot already has, which changes nothing)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        data = {"format": FORMAT_VERSION, "scene": self.scene,
                "frames": {k: asdict(v) for k, v in sorted(self.frames.items(), key=lambda kv: kv[1].frame)}}
        with atomic_path(self.path) as tmp:
            tmp.write_text(json.dumps(data, indent=1))
        if self._journal is not None:
            self._journal.close()
            self._journal = None
        if self.journal_path.exists():
            with open(self.journal_path, "r+b") as fh:
                fh.truncate(0)
                os.fsync(fh.fileno())
        self._journaled = 0
