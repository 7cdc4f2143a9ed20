"""The render farm on one machine: frames to worker processes, results into the output folder.

`LocalExecutor` is the one small interface the rest uses (concurrent.futures-style: `submit`
returns a Future, `shutdown` stops): it keeps N worker processes, each rendering one frame at a
time, so a worker that dies (segfault, kill, out of memory) costs exactly the frame it held;
that frame's Future fails with WorkerDied and the worker is replaced. Workers are recycled after
a number of frames or when their memory has grown by more than a limit since start-up (Mitsuba
is known to leak across many renders in one process). A frame that runs past the frame timeout
(a hang) has its worker killed, which counts as a death. `dask_executor.DaskExecutor` stands in
for it without touching `run`.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import Future
from dataclasses import dataclass, field
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any

from . import RenderError
from .manifest import FrameRecord, Manifest, fingerprint
from .render import frame_filename, frame_settings
from .translate import RenderSettings
from .worker import FrameTask, WorkerSetup, serve


class WorkerDied(RenderError):
    """The worker process rendering a frame exited without answering."""


class FrameFailed(RenderError):
    """Rendering a frame raised an error in the worker; `stops_run` when later frames would meet
    it too (worker.stops_the_run: the output disk is full or read-only)."""

    def __init__(self, message: str, stops_run: bool = False) -> None:
        super().__init__(message)
        self.stops_run = stops_run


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
        self.recycle_after = recycle_after
        self.recycle_growth = recycle_growth
        self.ctx = mp.get_context("spawn")
        self.fork_ctx = mp.get_context("fork") if sys.platform.startswith("linux") else None
        self.queue: deque[tuple[FrameTask, Future]] = deque()
        self.workers: list[_Worker] = []
        self.lock = threading.Lock()
        self.closed = False
        self.setup_error: str | None = None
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
        """Stop every worker. After farm.run nothing is left; after an interrupt or a stopped run,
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
                w.conn.send(None)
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
                while len(active) < wanted and not self.setup_error and not self.closed:  # prestarted count
                    self.workers.append(self._spawn())
                    active.append(self.workers[-1])
                # Breadth first: every idle worker gets a frame before any gets a second one, and
                # frames are prefetched only while there are more waiting than workers, so that
                # at the end of a run no worker sits idle while another holds two.
                for depth in range(1, self.depth + 1):
                    if depth > 1 and len(self.queue) < len(active):
                        break
                    for w in active:
                        if w.ready and len(w.tasks) < depth and self.queue and not self._full(w):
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

    def _handle(self, w: _Worker, message: tuple) -> None:
        kind = message[0]
        if kind == "ready":
            w.ready, w.rss, w.rss_ready = True, message[1], message[1]
            return
        if kind == "setup-error":
            with self.lock:
                self.setup_error = message[1]
            self._retire(w)
            return
        _, fut = w.tasks.popleft()
        w.busy_since = time.monotonic() if w.tasks else None  # it starts its next held frame at once
        w.rss = message[2]
        w.done += 1
        if kind == "done":
            self.frame_timeout.finished(message[1]["seconds"])
            fut.set_result(message[1])
        else:
            fut.set_exception(FrameFailed(message[1], stops_run=message[3]))
        if w.done >= self.recycle_after or self._grown(w):
            w.retiring = True
        if w.retiring and not w.tasks:
            self._retire(w)  # a fresh worker replaces it on demand

    def _full(self, w: _Worker) -> bool:
        """Whether `w` may take no further frame: what it rendered and holds reaches
        `recycle_after`, or its memory grew past the limit since start-up."""
        return w.done + len(w.tasks) >= self.recycle_after or self._grown(w)

    def _grown(self, w: _Worker) -> bool:
        return bool(self.recycle_growth and w.rss - w.rss_ready > self.recycle_growth)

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


SCAN_SLICE = 0.05  # seconds of checking frames against the manifest between recording finished ones


@dataclass(slots=True)
class FarmReport:
    rendered: list[float] = field(default_factory=list)
    skipped: list[float] = field(default_factory=list)
    failed: dict[float, str] = field(default_factory=dict)
    retried: int = 0
    seconds: float = 0.0
    render_seconds: float = 0.0
    stopped: str | None = None  # why the run stopped before its end (the output disk is full)
    not_rendered: list[float] = field(default_factory=list)  # frames a stopped run left out


def run(frames: list[float], fingerprints: Mapping[float, str], manifest: Manifest, executor: LocalExecutor,
        make_task: Callable[[float], FrameTask], *, force: bool = False, retries: int = 2,
        on_event: Callable[[str, dict], None] | None = None) -> FarmReport:
    """Render the frames that are missing or stale (or all with `force`) through `executor`,
    recording each finished frame in the manifest as soon as it is written. A frame whose worker
    dies is retried on a fresh worker up to `retries` times, then reported as failed. An error
    that every later frame would meet too (the output disk is full or read-only: in a frame, or
    when recording one) stops the run (report.stopped, report.not_rendered).

    The frames are checked against the manifest in slices of SCAN_SLICE seconds between which
    finished frames are recorded: the first stale frames render while later ones are still
    fingerprinted. The "plan" event (how many are current) comes when all are checked."""
    report = FarmReport()
    started = time.perf_counter()
    emit = on_event or (lambda kind, data: None)
    unchecked = iter(frames)
    scanning, todo = True, 0
    attempts: dict[float, int] = {}
    pending: dict[Future, float] = {}
    # Finished futures arrive here from their done callbacks: waiting costs nothing per pending
    # frame (concurrent.futures.wait re-arms a waiter on every pending future, 9 ms at 10,000).
    finished: queue.SimpleQueue[Future] = queue.SimpleQueue()

    def submit(f: float) -> None:
        fut = executor.submit(make_task(f))
        pending[fut] = f
        fut.add_done_callback(finished.put)

    def stop(reason: str) -> None:
        """End the run early: nothing more is handed out, queued frames are cancelled (those being
        rendered end with the executor's shutdown)."""
        nonlocal scanning
        if report.stopped is None:
            report.stopped, scanning = reason, False
            for other in pending:
                other.cancel()

    def record(rec: FrameRecord) -> None:
        try:
            manifest.record(rec)
        except OSError as err:  # a full or read-only disk: every later frame would fail here too
            stop(f"cannot record frames in {manifest.folder}: {err}")

    def scan_slice() -> bool:
        """Check frames for SCAN_SLICE seconds, submitting the stale ones; False when all are."""
        nonlocal todo
        until = time.perf_counter() + SCAN_SLICE
        for f in unchecked:
            if not force and manifest.is_current(frame_filename(f), fingerprints[f]):
                report.skipped.append(f)
            else:
                todo += 1
                submit(f)
            if time.perf_counter() > until:
                return True
        emit("plan", {"total": len(frames), "todo": todo, "skipped": len(report.skipped)})
        return False

    try:
        while scanning or pending:
            if scanning:
                scanning = scan_slice()
            try:  # wakes as soon as a frame finishes; otherwise ticks the progress display
                done_now = [finished.get(timeout=0.05) if not scanning else finished.get_nowait()]
            except queue.Empty:
                if not scanning:
                    emit("tick", {"in_progress": executor.in_progress()})
                continue
            while not finished.empty():
                done_now.append(finished.get_nowait())
            for fut in done_now:
                f = pending.pop(fut)
                exc = fut.exception()
                if exc is None:
                    r = fut.result()
                    record(FrameRecord(f, r["file"], fingerprints[f], r["seed"], r["seconds"], "done",
                                       spp=r.get("spp"), time_limit=r.get("time_limit")))
                    report.rendered.append(f)
                    report.render_seconds += r["seconds"]
                    emit("frame", {"frame": f, **r})
                elif isinstance(exc, WorkerDied) and attempts.get(f, 0) < retries:
                    attempts[f] = attempts.get(f, 0) + 1
                    report.retried += 1
                    emit("retry", {"frame": f, "error": str(exc), "attempt": attempts[f]})
                    submit(f)
                else:
                    report.failed[f] = str(exc)
                    record(FrameRecord(f, frame_filename(f), fingerprints[f], 0, 0.0, "failed", str(exc)))
                    emit("failed", {"frame": f, "error": str(exc)})
                    if getattr(exc, "stops_run", False):
                        stop(str(exc))
            if report.stopped is not None:
                report.not_rendered = sorted({*pending.values(), *unchecked})  # or checked
                break
    finally:
        try:
            manifest.close()  # the journal folded into manifest.json, also after Ctrl-C
        except OSError as err:  # the journal keeps every record; the next run replays it
            report.stopped = report.stopped or f"cannot write {manifest.path}: {err}"
        report.seconds = time.perf_counter() - started
    return report


def default_workers(threads: int = 1) -> int:
    """As many workers as the cores this process may use hold `threads` render threads each: one
    single-threaded worker per core by default, since 2 processes x 1 thread beat 1 x 2 by 12 %
    on this machine's 2 cores (bench/farm.py: 4.89 s against 5.55 s for 48 frames)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, cores // max(1, threads))


def cleanup_partial_files(folder: Path) -> int:
    """Remove temporary frame files a killed run left behind (finished frames are never temporary)."""
    count = 0
    for tmp in Path(folder).glob(".frame_*.exr.tmp"):
        try:
            tmp.unlink()
            count += 1
        except OSError:
            pass
    return count


class FrameFingerprints(Mapping):
    """Each frame's fingerprint, computed when first asked for (then kept): its posed-scene hash
    (cheap with the pose plan), the settings it renders with (render.frame_settings: its seed,
    the variant's BSDFs) and what else the run fixes (`run`: variant, motion blur, versions).
    Lazy, so that farm.run hands out the first frames before the last ones are posed (a long
    animation's 43,200 frames take 15 s to fingerprint)."""

    def __init__(self, scene, frames: list[float], settings: RenderSettings, variant: str,  # noqa: ANN001
                 base_seed: int, run: dict[str, Any], pose_cache: dict | None = None) -> None:
        self.scene, self.frames, self.settings = scene, frames, settings
        self.variant, self.base_seed, self.run = variant, base_seed, run
        self._known: dict[float, str] = {}
        self._pose_cache = {} if pose_cache is None else pose_cache  # shareable with the caller's poses

    def __getitem__(self, frame: float) -> str:
        fp = self._known.get(frame)
        if fp is None:
            from bsdl.pose import pose

            posed = pose(self.scene, frame, compat=self.settings.compat, cache=self._pose_cache)
            fp = self._known[frame] = fingerprint(posed.hash, {
                **frame_settings(self.scene, frame, self.settings, self.variant, self.base_seed).fingerprint(),
                **self.run})
        return fp

    def __iter__(self) -> Iterator[float]:
        return iter(self.frames)

    def __len__(self) -> int:
        return len(self.frames)


def frame_fingerprints(scene, frames: list[float], settings: RenderSettings, variant: str, base_seed: int,  # noqa: ANN001
                       run: dict[str, Any], pose_cache: dict | None = None) -> FrameFingerprints:
    """The frames' fingerprints (FrameFingerprints: computed as they are asked for)."""
    return FrameFingerprints(scene, frames, settings, variant, base_seed, run, pose_cache)
