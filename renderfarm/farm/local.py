"""The render farm on one machine: frames to worker processes, results into the output folder.

`LocalExecutor` implements executor.Executor (concurrent.futures-style: `submit` returns a
Future, `shutdown` stops): it keeps N worker processes, each rendering one frame at a
time, so a worker that dies (segfault, kill, out of memory) costs exactly the frame it held;
that frame's Future fails with WorkerDied and the worker is replaced. Workers are recycled after
a number of frames or when their memory has grown by more than a limit since start-up (Mitsuba
is known to leak across many renders in one process). A frame that runs past the frame timeout
(a hang) has its worker killed, which counts as a death (policy.py has both rules).
`dask_executor.DaskExecutor` stands in for it without touching the run loop.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import threading
import time
from collections import deque
from concurrent.futures import Future
from dataclasses import dataclass, field
from multiprocessing.connection import wait
from typing import Any

from renderfarm.errors import RenderError

from .executor import FrameFailed, WorkerDied
from .messages import FrameDone, FrameError, FrameTask, Stop, WorkerReady, WorkerSetup, WorkerSetupFailed
from .policy import FrameTimeout, RecyclePolicy
from .worker import serve


@dataclass(slots=True)
class _Worker:
    process: Any
    conn: Any
    ready: bool = False
    # Sent and not yet answered, in order: the first is being rendered, the rest wait in the
    # worker's pipe so that it starts its next frame without a round trip to the dispatcher.
    tasks: deque[tuple[FrameTask, Future]] = field(default_factory=deque)
    retiring: bool = False  # takes no new frames; stopped once its held ones are answered
    done: int = 0
    rss: int = 0
    rss_ready: int = 0  # after start-up: growth beyond it is what recycling watches
    busy_since: float | None = None  # when it started the frame it renders now (monotonic)
    killed_because: str | None = None  # set when the dispatcher kills it (a frame over its time)


class LocalExecutor:
    """N spawned worker processes rendering frames (see the module docstring)."""

    def __init__(self, setup: WorkerSetup, workers: int, *, recycle_after: int = 200,
                 recycle_growth: int = 1 << 30, prefetch: int = 1, frame_timeout: float | None = None) -> None:
        self.setup = setup
        self.frame_timeout = FrameTimeout(frame_timeout)  # past it a frame's worker is killed
        self.size = max(1, workers)
        self.depth = 1 + max(0, prefetch)  # frames a worker holds: the one it renders + prefetched
        self.recycle = RecyclePolicy(recycle_after, recycle_growth)
        self.ctx = mp.get_context("spawn")
        self.fork_ctx = mp.get_context("fork") if sys.platform.startswith("linux") else None
        self.queue: deque[tuple[FrameTask, Future]] = deque()
        self.workers: list[_Worker] = []
        self.lock = threading.Lock()
        self.closed = False
        self.setup_error: str | None = None
        # A frame failed in a way every later one would (a full disk): no further frame is handed
        # out; the run loop stops and cancels the queued ones.
        self.halted = False
        # Started on first use, so that prestart() can still fork (a fork needs a lone thread).
        self.thread = threading.Thread(target=self._loop, name="render-farm", daemon=True)
        # Wakes the dispatcher from its wait on the workers when frames are submitted or the
        # executor shuts down (instead of up to one wait timeout later).
        self._wake_reader, self._wake_writer = mp.Pipe(duplex=False)

    # The interface.

    def submit(self, task: FrameTask) -> Future:
        future: Future = Future()
        with self.lock:
            if self.closed:
                raise RenderError("the executor is shut down")
            self.queue.append((task, future))
        self._start_dispatcher()
        self._wake()
        return future

    def prestart(self, count: int) -> None:
        """Start up to `count` workers now (they boot while the caller does other work)."""
        with self.lock:
            while len(self.workers) < min(count, self.size) and not self.setup_error:
                self.workers.append(self._spawn())
        self._start_dispatcher()

    def in_progress(self) -> list[float]:
        """The frame each busy worker holds (for the progress display)."""
        with self.lock:
            return [w.tasks[0][0].frame for w in self.workers if w.tasks]

    def shutdown(self) -> None:
        """Stop every worker. After runner.run nothing is left; after an interrupt or a stopped run,
        frames still queued are cancelled and workers still rendering are killed at once (their
        frames are abandoned: waiting would keep a Ctrl-C waiting a whole frame)."""
        with self.lock:
            self.closed = True
            while self.queue:
                _, fut = self.queue.popleft()
                fut.cancel()
            busy = [w for w in self.workers if w.tasks]
        for w in busy:
            w.process.kill()  # the dispatcher notices the deaths and ends
        self._wake()
        if self.thread.is_alive():
            self.thread.join(timeout=30)
        for w in list(self.workers):
            self._stop(w, kill=True)
        if not self.thread.is_alive():  # a dispatcher still waiting on them keeps them open
            self._wake_reader.close()
            self._wake_writer.close()

    # The dispatcher thread.

    def _wake(self) -> None:
        try:
            self._wake_writer.send_bytes(b"")
        except OSError:  # pragma: no cover - closed during interpreter shutdown
            pass

    def _start_dispatcher(self) -> None:
        if not self.thread.is_alive() and not self.thread.ident:
            self.thread.start()

    def _kill_overdue(self) -> None:
        limit = self.frame_timeout.limit()
        if limit is None:
            return
        now = time.monotonic()
        for w in list(self.workers):
            if w.busy_since is not None and now - w.busy_since > limit and w.killed_because is None:
                w.killed_because = (f"frame {w.tasks[0][0].frame:g} ran for more than {limit:g} s (the frame "
                                    f"timeout); its worker {w.process.pid} was killed")
                w.process.kill()  # noticed as a death: the frame is retried on a fresh worker

    def _fork_is_safe(self) -> bool:
        """A fork copies only the calling thread and all memory: safe while this process runs no
        other thread and has not imported drjit (whose thread pool and JIT state do not survive)."""
        return (self.fork_ctx is not None and threading.active_count() == 1
                and "drjit" not in sys.modules and "mitsuba" not in sys.modules)

    def _spawn(self) -> _Worker:
        # Forked workers skip the interpreter start and the imports (about 0.3 s each); replacements
        # started later, while the dispatcher thread runs, are spawned.
        ctx = self.fork_ctx if self._fork_is_safe() else self.ctx
        parent, child = ctx.Pipe()
        process = ctx.Process(target=serve, args=(child, self.setup), daemon=True)
        process.start()
        child.close()
        return _Worker(process, parent)

    def _stop(self, w: _Worker, kill: bool = False) -> None:
        try:
            if not kill and w.process.is_alive():
                w.conn.send(Stop())
                w.process.join(timeout=10)
        except (OSError, BrokenPipeError, EOFError):
            pass
        if w.process.is_alive():
            w.process.kill()
            w.process.join(timeout=10)
        w.conn.close()

    def _loop(self) -> None:
        while True:
            with self.lock:
                if self.closed and not any(w.tasks for w in self.workers):
                    return
                if self.setup_error:
                    while self.queue:
                        _, fut = self.queue.popleft()
                        fut.set_exception(RenderError(f"a render worker failed to start: {self.setup_error}"))
                active = [w for w in self.workers if not w.retiring]
                wanted = min(self.size, len(self.queue) + sum(1 for w in active if w.tasks))
                while len(active) < wanted and not (self.setup_error or self.closed or self.halted):  # prestarted count
                    self.workers.append(self._spawn())
                    active.append(self.workers[-1])
                # Breadth first: every idle worker gets a frame before any gets a second one, and
                # frames are prefetched only while there are more waiting than workers, so that
                # at the end of a run no worker sits idle while another holds two.
                for depth in range(1, self.depth + 1):
                    if depth > 1 and len(self.queue) < len(active):
                        break
                    for w in active:
                        if w.ready and len(w.tasks) < depth and self.queue and not self._full(w) and not self.halted:
                            task, fut = self.queue.popleft()
                            # A prefetched frame handed back by a dead worker is already running.
                            if not fut.running() and not fut.set_running_or_notify_cancel():
                                continue
                            if not w.tasks:
                                w.busy_since = time.monotonic()
                            w.tasks.append((task, fut))
                            try:
                                w.conn.send(task)
                            except (OSError, BrokenPipeError):
                                pass  # the death is noticed below
            sentinels = {w.process.sentinel: w for w in self.workers}
            conns = {w.conn: w for w in self.workers}
            ready = wait([*conns, *sentinels, self._wake_reader], timeout=0.2)
            if self._wake_reader in ready:
                while self._wake_reader.poll():
                    self._wake_reader.recv_bytes()
            for obj in ready:
                w = conns.get(obj) or sentinels.get(obj)
                if w is None or w not in self.workers:
                    continue
                if obj is w.conn:
                    try:
                        message = w.conn.recv()
                    except (EOFError, OSError):
                        self._died(w)
                        continue
                    self._handle(w, message)
                elif not w.process.is_alive() and not w.conn.poll():
                    self._died(w)
            self._kill_overdue()

    def _handle(self, w: _Worker, message: WorkerReady | WorkerSetupFailed | FrameDone | FrameError) -> None:
        if isinstance(message, WorkerReady):
            w.ready, w.rss, w.rss_ready = True, message.rss, message.rss
            return
        if isinstance(message, WorkerSetupFailed):
            with self.lock:
                self.setup_error = message.error
            self._retire(w)
            return
        _, fut = w.tasks.popleft()
        w.busy_since = time.monotonic() if w.tasks else None  # it starts its next held frame at once
        w.rss = message.rss
        w.done += 1
        if isinstance(message, FrameDone):
            self.frame_timeout.finished(message.record["seconds"])
            fut.set_result(message.record)
        else:
            self.halted = self.halted or message.stops_run
            fut.set_exception(FrameFailed(message.error, stops_run=message.stops_run))
        if self.recycle.due(w.done, w.rss, w.rss_ready):
            w.retiring = True
        if w.retiring and not w.tasks:
            self._retire(w)  # a fresh worker replaces it on demand

    def _full(self, w: _Worker) -> bool:
        """Whether `w` may take no further frame: what it rendered and holds makes it due for
        recycling."""
        return self.recycle.due(w.done + len(w.tasks), w.rss, w.rss_ready)

    def _retire(self, w: _Worker) -> None:
        with self.lock:
            if w in self.workers:
                self.workers.remove(w)
        self._stop(w)

    def _died(self, w: _Worker) -> None:
        code = w.process.exitcode
        with self.lock:
            if w in self.workers:
                self.workers.remove(w)
        if w.tasks:
            # Only the frame it was rendering is charged; prefetched ones go back to the front.
            (task, fut), *waiting = w.tasks
            with self.lock:
                closed = self.closed
                if not closed:
                    for item in reversed(waiting):
                        self.queue.appendleft(item)
            if closed:  # shutting down: nothing is handed out any more
                for _, waiting_future in waiting:
                    waiting_future.set_exception(RenderError("the executor was shut down"))
            fut.set_exception(WorkerDied(w.killed_because or f"worker {w.process.pid} died (exit code {code}) "
                                         f"while rendering frame {task.frame:g}"))
        elif not w.ready:
            with self.lock:
                self.setup_error = self.setup_error or f"worker {w.process.pid} exited with code {code} at start-up"
        self._stop(w, kill=True)


def default_workers(threads: int = 1) -> int:
    """As many workers as the cores this process may use hold `threads` render threads each: one
    single-threaded worker per core by default, since 2 processes x 1 thread beat 1 x 2 by 12 %
    on this machine's 2 cores (bench/farm.py: 4.89 s against 5.55 s for 48 frames)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, cores // max(1, threads))
