"""The manifest of an output folder: which frames exist, with which settings (fingerprint), seed,
time taken and status. Rewritten atomically after every frame, so an interrupted run (Ctrl-C,
kill, power loss) never leaves it corrupt and never forgets a finished frame."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from .atomic import atomic_path

MANIFEST_NAME = "manifest.json"
FORMAT_VERSION = 1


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
        self.scene = scene
        self.frames: dict[str, FrameRecord] = {}
        if self.path.exists():
            self._load()

    def _load(self) -> None:
        from . import RenderError

        try:
            data = json.loads(self.path.read_text())
        except (OSError, ValueError) as exc:
            raise RenderError(f"{self.path}: unreadable manifest ({exc}); move it away to start afresh") from None
        if data.get("format") != FORMAT_VERSION:
            raise RenderError(f"{self.path}: manifest format {data.get('format')!r}, expected {FORMAT_VERSION}")
        self.scene = self.scene or data.get("scene")
        for name, rec in data.get("frames", {}).items():
            self.frames[name] = FrameRecord(**rec)

    def is_current(self, name: str, fp: str) -> bool:
        """True if frame file `name` was rendered with fingerprint `fp` and is still on disk."""
        rec = self.frames.get(name)
        return rec is not None and rec.status == "done" and rec.fingerprint == fp and (self.folder / name).exists()

    def record(self, rec: FrameRecord) -> None:
        self.frames[rec.file] = rec
        self.save()

    def done_frames(self) -> list[tuple[float, Path]]:
        """(frame, path) of every finished frame whose file exists, in frame order."""
        out = [(r.frame, self.folder / r.file) for r in self.frames.values()
               if r.status == "done" and (self.folder / r.file).exists()]
        return sorted(out)

    def save(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        data = {"format": FORMAT_VERSION, "scene": self.scene,
                "frames": {k: asdict(v) for k, v in sorted(self.frames.items(), key=lambda kv: kv[1].frame)}}
        with atomic_path(self.path) as tmp:
            tmp.write_text(json.dumps(data, indent=1))
