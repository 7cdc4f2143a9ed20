"""What the run loop needs of an executor (the local worker processes or a Dask cluster) and the
errors a frame's Future may fail with."""

from __future__ import annotations

from concurrent.futures import Future
from typing import Protocol

from renderfarm.errors import RenderError

from .messages import FrameTask


class Executor(Protocol):
    """Renders FrameTasks somewhere: `submit` returns a Future of the frame's record (the dict of
    frame.render.FrameResult.record) or fails with WorkerDied (retried by the run loop) or FrameFailed."""

    def submit(self, task: FrameTask) -> Future:
        """Queue one frame; the Future resolves once its EXR is in the output folder."""
        ...

    def in_progress(self) -> list[float]:
        """The frames being rendered now (for the progress display)."""
        ...

    def shutdown(self) -> None:
        """Stop: queued frames are cancelled, frames being rendered are abandoned."""
        ...


class WorkerDied(RenderError):
    """The worker process rendering a frame exited without answering."""


class FrameFailed(RenderError):
    """Rendering a frame raised an error in the worker; `stops_run` when later frames would meet
    it too (worker.stops_the_run: the output disk is full or read-only)."""

    def __init__(self, message: str, stops_run: bool = False) -> None:
        super().__init__(message)
        self.stops_run = stops_run
