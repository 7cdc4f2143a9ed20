"""The rules both executors (local workers and Dask) apply to the processes that render: how
long a frame may run, and when a worker process is replaced by a fresh one."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

AUTO_TIMEOUT_FLOOR = 600.0  # seconds: the automatic frame timeout never goes below this


class FrameTimeout:
    """How long a frame may run before its worker is killed (locally) or restarted (on Dask):
    the explicit `timeout` (0: no limit), or automatically (None) 20 times the median of the
    last frames' seconds, at least AUTO_TIMEOUT_FLOOR, once 3 have finished. A hung frame (a
    deadlock in the renderer) cannot stall a night's run, and a slow one is safe."""

    def __init__(self, timeout: float | None = None) -> None:
        self.timeout = timeout
        self._recent: deque[float] = deque(maxlen=101)  # finished frames' seconds

    def finished(self, seconds: float) -> None:
        """A frame took `seconds` (feeds the automatic limit)."""
        self._recent.append(seconds)

    def limit(self) -> float | None:
        if self.timeout is not None:
            return self.timeout or None
        if len(self._recent) < 3:
            return None
        ordered = sorted(self._recent)
        return max(AUTO_TIMEOUT_FLOOR, 20.0 * ordered[len(ordered) // 2])


@dataclass(frozen=True, slots=True)
class RecyclePolicy:
    """When a worker process is replaced by a fresh one (Mitsuba is known to leak across many
    renders in one process): after `after_frames` frames, or once its resident memory has grown
    by more than `growth_bytes` since it was set up; 0 turns either off. Only between frames,
    so no rendered frame is lost."""

    after_frames: int = 200
    growth_bytes: int = 1 << 30

    def due(self, frames: int, rss: int, rss_at_setup: int) -> bool:
        """Whether a worker that has rendered (or holds) `frames` frames, with `rss` bytes now and
        `rss_at_setup` when it was set up, is due for replacement."""
        grown = bool(self.growth_bytes and rss_at_setup and rss - rss_at_setup > self.growth_bytes)
        return bool(self.after_frames and frames >= self.after_frames) or grown
