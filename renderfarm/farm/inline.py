"""Frames rendered in the calling process, one at a time, with its already activated backend: the
executor.Executor for the golden checks and the benchmarks, which render a few small frames
where starting worker processes would cost more than the frames (and which compare against a
Mitsuba module they hold themselves)."""

from __future__ import annotations

import os
from concurrent.futures import Future
from pathlib import Path
from typing import Any

from renderfarm.errors import RenderError

from .executor import FrameFailed
from .messages import FrameTask
from .worker import describe_error, render_task_frame, rss_bytes, stops_the_run


class InlineExecutor:
    """Renders each submitted frame at once, in this process (`mi`: the active mitsuba module of
    `variant`); the returned Future is already resolved. Poses and translations are cached
    across the frames as a worker caches them."""

    def __init__(self, scene: Any, mi: Any, variant: str, cache: dict | None = None) -> None:
        self.scene, self.mi, self.variant = scene, mi, variant
        self.cache: dict = {} if cache is None else cache  # the caller's pose cache: one pose plan
        self.closed = False

    def submit(self, task: FrameTask) -> Future:
        if self.closed:
            raise RenderError("the executor is shut down")
        future: Future = Future()
        future.set_running_or_notify_cancel()
        try:
            result = render_task_frame(self.scene, task, Path(task.out_dir), self.mi, self.variant, self.cache)
            future.set_result(result.record(os.getpid(), rss_bytes()))
        except Exception as exc:  # noqa: BLE001 - a frame's error is the Future's, as in a worker
            future.set_exception(FrameFailed(describe_error(exc), stops_run=stops_the_run(exc)))
        return future

    def in_progress(self) -> list[float]:
        return []

    def shutdown(self) -> None:
        self.closed = True
