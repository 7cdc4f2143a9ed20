"""What crosses the process boundary between the main process and a render worker (local or on
Dask): small typed records, pickled by multiprocessing or Dask.

Main process -> worker: WorkerSetup once (at start), then FrameTask per frame, Stop at the end.
Worker -> main process: WorkerReady or WorkerSetupFailed once, then FrameDone or FrameError per
frame, in the order the tasks were sent."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True, slots=True)
class WorkerSetup:
    """How a worker process sets itself up: the scene, the backend (variant, libLLVM), threads."""

    scene_path: str
    preprocessor: str
    variant: str
    llvm_path: str | None
    threads: int
    # The scene the main process parsed and checked (nodes pickle small): workers render exactly
    # that, even if the file is edited during a long run; None makes the worker parse scene_path.
    scene: Any = None


@dataclass(frozen=True, slots=True)
class FrameTask:
    """One frame to render into `out_dir`, as the file `filename` there: the main process names
    it (the folder's naming.FrameNaming; runner.run fills it in); "" means frames.frame_filename."""

    frame: float
    out_dir: str
    settings: Any  # scene.translate.RenderSettings
    motion_blur: int
    shutter: float
    base_seed: int
    filename: str = ""


@dataclass(frozen=True, slots=True)
class Stop:
    """The worker ends its loop (after the frames it was sent)."""


@dataclass(frozen=True, slots=True)
class WorkerReady:
    """Set up (backend active, scene loaded); `rss`: its resident memory now, the base that
    recycling measures growth from."""

    rss: int


@dataclass(frozen=True, slots=True)
class WorkerSetupFailed:
    """The worker could not set up (no such variant, unreadable scene); it exits."""

    error: str


@dataclass(frozen=True, slots=True)
class FrameDone:
    """A frame is written: `record` is frame.render.FrameResult.record (file, seed, seconds, ...)."""

    record: dict[str, Any]
    rss: int


@dataclass(frozen=True, slots=True)
class FrameError:
    """A frame failed with `error` (as describe_error words it); `stops_run` when every later
    frame would fail too (the output disk is full or read-only)."""

    error: str
    rss: int
    stops_run: bool
