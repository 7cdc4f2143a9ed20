"""The render farm on a Dask distributed cluster: the executor.Executor interface, as
`local.LocalExecutor` (`submit` -> Future, `in_progress`, `shutdown`), so the run loop (manifest,
resume, retries, progress) is unchanged.

Each frame is one Dask task. The parsed scene travels to every worker once in a worker plugin
(also to workers that join or restart later) and is unpickled once per worker process, keyed by
its hash; the backend is chosen and activated once
per worker process with one render thread. A task renders its frame into a temporary folder on
the worker and returns (record, EXR bytes); the client writes the bytes atomically into the
output folder before it resolves the frame's Future, so no shared filesystem is needed. With
`shared_output` the worker writes into the output folder itself and returns only the record.

A worker that dies mid-frame: the scheduler reschedules the task on another worker; a frame that
keeps killing workers ends as `distributed.KilledWorker` after the scheduler's
`allowed-failures`, reported here as `farm.FrameFailed`.

Recycling (Mitsuba leaks across many renders in one process), as for local workers: a worker
process that has rendered `recycle_after` frames, or grown by `recycle_growth` bytes since it
was set up, hands its next task back (`distributed.Reschedule`) and closes gracefully, and its
nanny starts a fresh process. Only then, between frames, so no rendered frame is lost; a worker
without a nanny cannot restart and goes on rendering.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import os
import pickle
import shutil
import tempfile
import threading
import time
from concurrent.futures import Future
from pathlib import Path
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from renderfarm.errors import RenderError
from renderfarm.io.atomic import atomic_path
from renderfarm.versions import versions

from .executor import FrameFailed
from .messages import FrameTask, WorkerSetup
from .policy import FrameTimeout, RecyclePolicy
from .worker import describe_error, render_task_frame, rss_bytes, stops_the_run

# Per worker process: the unpickled scenes (by hash) with their pose caches, and the active backend.
_SCENES: dict[str, tuple[Any, dict]] = {}
_BACKEND: dict[str, Any] = {}
_LOCK = threading.Lock()
# Per worker process: frames rendered, RSS once set up, whether a restart was asked for.
_RECYCLING: dict[str, Any] = {"frames": 0, "rss_start": 0, "requested": False}


def environment_report(variant: str) -> dict[str, Any]:
    """Run on every worker (client.run): versions and whether `variant` works there."""
    from renderfarm.scene import backend

    report: dict[str, Any] = {**versions(), "pid": os.getpid()}
    try:
        choice = backend.choose(variant)
        report["variant"] = choice.variant
        report["variant_error"] = None if choice.variant == variant else f"{variant} does not work: {choice.reason}"
    except RenderError as exc:
        report["variant"], report["variant_error"] = None, str(exc)
    return report


def _mitsuba(setup: WorkerSetup):  # noqa: ANN202 - the mitsuba module
    with _LOCK:
        if "mi" not in _BACKEND:
            from renderfarm.scene import backend

            choice = backend.choose(setup.variant)  # this worker's own libLLVM, not the client's path
            if choice.variant != setup.variant:
                raise RenderError(f"{setup.variant} does not work on this worker ({choice.reason})")
            _BACKEND["mi"] = backend.activate(choice, setup.threads)
        return _BACKEND["mi"]


def _install_scene(blob: bytes, key: str) -> None:
    with _LOCK:
        if key not in _SCENES:
            _SCENES[key] = (pickle.loads(blob), {})


def _scene(key: str) -> tuple[Any, dict]:
    with _LOCK:
        if key not in _SCENES:
            raise RenderError(f"the scene {key[:12]} was never sent to this worker (its plugin did not run)")
        return _SCENES[key]


class SceneOnWorker(WorkerPlugin):
    """A worker plugin that carries the pickled scene to every worker once (also to workers that
    join or restart later) and unpickles it there once per worker process."""

    def __init__(self, blob: bytes, key: str) -> None:
        self.blob, self.key = blob, key
        self.name = f"render-anim-scene-{key[:16]}"

    def setup(self, worker: Any) -> None:
        _install_scene(self.blob, self.key)

    def teardown(self, worker: Any) -> None:
        with _LOCK:
            _SCENES.pop(self.key, None)


def _recycle_if_due(recycle: RecyclePolicy) -> None:
    """Called before a frame: when this process is due for recycling, ask its nanny for a fresh
    one and hand the frame back to the scheduler (raises Reschedule)."""
    from distributed import Reschedule, get_worker

    with _LOCK:
        if not recycle.due(_RECYCLING["frames"], rss_bytes(), _RECYCLING["rss_start"]):
            return
        worker = get_worker()
        if worker.nanny is None:  # nobody could start the replacement: keep this process
            return
        first = not _RECYCLING["requested"]
        _RECYCLING["requested"] = True
    if first:
        # The previous frames' results leave the worker as the client collects them; retiring
        # before that would copy them to another worker (or lose them on a one-worker cluster).
        deadline = time.monotonic() + 5.0
        while worker.data and time.monotonic() < deadline:
            time.sleep(0.01)
        reason = f"render-anim: recycled after {_RECYCLING['frames']} frames"
        worker.loop.add_callback(worker.close_gracefully, restart=True, reason=reason)
    else:
        time.sleep(0.1)  # handed this frame again while retiring: do not spin the scheduler
    raise Reschedule()


def render_task(key: str, setup: WorkerSetup, task: FrameTask, shared_output: bool,
                recycle: RecyclePolicy | None = None) -> tuple[dict, bytes | None]:
    """One frame on a Dask worker: (the record, the EXR bytes or None with shared output).
    `recycle`: when this worker process is replaced (None: never)."""
    if recycle is not None and (recycle.after_frames or recycle.growth_bytes):
        _recycle_if_due(recycle)
    mi = _mitsuba(setup)
    with _LOCK:  # growth counts from here, the worker set up, as for local workers
        _RECYCLING["rss_start"] = _RECYCLING["rss_start"] or rss_bytes()
    scene, cache = _scene(key)
    tmp = None if shared_output else tempfile.mkdtemp(prefix="render-anim-")
    try:
        out_dir = Path(task.out_dir) if shared_output else Path(tmp)
        result = render_task_frame(scene, task, out_dir, mi, setup.variant, cache)
        data = None if shared_output else result.path.read_bytes()
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    with _LOCK:
        _RECYCLING["frames"] += 1
    return result.record(os.getpid(), rss_bytes()), data


class _FrameFuture(Future):
    """A concurrent.futures Future whose cancel() also cancels the Dask task."""

    def __init__(self, dask_future: Any = None) -> None:
        super().__init__()
        self.dask_future = dask_future

    def cancel(self) -> bool:
        if not self.done():
            self.cancel_dask()
        return super().cancel()

    def cancel_dask(self) -> None:
        """Cancel the Dask task behind this future (its result is no longer wanted)."""
        if self.dask_future is not None:
            try:
                self.dask_future.cancel()
            except Exception:  # noqa: BLE001 - a closed client: nothing left to cancel
                pass


class DaskExecutor:
    """Frames as tasks on a Dask cluster: an existing scheduler at `address`, or a
    LocalCluster of `local_workers` single-threaded processes on loopback."""

    def __init__(self, setup: WorkerSetup, address: str | None = None, local_workers: int | None = None,
                 shared_output: bool = False, *, scene: Any = None, connect_timeout: float = 30.0,
                 recycle_after: int = 200, recycle_growth: int = 1 << 30, frame_timeout: float | None = None,
                 retries: int = 2) -> None:
        try:
            import dask
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - a dependency
            raise RenderError(f"the Dask executor needs dask[distributed]: {exc}") from None
        if (address is None) == (local_workers is None):
            raise RenderError("give exactly one of a scheduler address or a local cluster size")
        # The scene travels once per worker (the plugin below), not with every task.
        scene = scene if scene is not None else setup.scene
        self.setup = dataclasses.replace(setup, scene=None)
        self.shared_output = shared_output
        self.recycle = RecyclePolicy(recycle_after, recycle_growth)
        # A task seen running past the frame timeout has its worker restarted; after `retries`
        # such restarts the frame fails with the reason.
        self.frame_timeout, self.retries = FrameTimeout(frame_timeout), retries
        self._running_since: dict[str, float] = {}  # Dask key -> when first seen processing
        self._timeouts: dict[float, int] = {}  # frame -> workers restarted for it
        self._last_limit = 0.0
        self.cluster = None
        self.closed = False
        self.lock = threading.Lock()
        self.futures: dict[str, tuple[FrameTask, _FrameFuture]] = {}  # by Dask key, until resolved
        self._processing: tuple[float, list[float]] = (0.0, [])
        try:
            if local_workers is not None:
                # Our own cluster's routine warnings (a worker restarted for a timeout or recycling,
                # cancelled tasks at an interrupt) are not the user's business; errors still show.
                # The variable reaches the worker processes, which configure logging at import.
                os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "error")
                logging.getLogger("distributed").setLevel(logging.ERROR)
                # One task per worker thread (not 1.1x): when a worker dies, every task assigned to it
                # counts towards KilledWorker, so a queued innocent frame must not ride along.
                with dask.config.set({"distributed.scheduler.allowed-failures": 2,
                                      "distributed.scheduler.worker-saturation": 1.0}):
                    self.cluster = LocalCluster(n_workers=max(1, local_workers), threads_per_worker=1,
                                                processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0")
                self.client = Client(self.cluster, set_as_default=False)
            else:
                self.client = Client(address, timeout=connect_timeout, set_as_default=False)
        except (OSError, RuntimeError) as exc:  # unreachable scheduler, a local cluster that did not start
            self._close_cluster()
            where = f"reach the Dask scheduler {address}" if address else "start the local Dask cluster"
            raise RenderError(f"cannot {where}: {type(exc).__name__}: {exc}") from None
        try:
            self.dashboard_link = self.client.dashboard_link
        except Exception:  # noqa: BLE001 - a scheduler without a dashboard
            self.dashboard_link = None
        try:
            self._check_workers(connect_timeout)
            if scene is None:
                from bsdl.parser import parse

                scene = parse(setup.scene_path, preprocessor=setup.preprocessor)
            blob = pickle.dumps(scene, protocol=pickle.HIGHEST_PROTOCOL)
            self.scene_key = hashlib.sha256(blob).hexdigest()
            self.plugin = SceneOnWorker(blob, self.scene_key)
            self.client.register_plugin(self.plugin)
        except BaseException:
            self._close()
            raise

    # Start-up.

    def _check_workers(self, timeout: float) -> None:
        try:
            self.client.wait_for_workers(1, timeout=timeout)
        except Exception:  # noqa: BLE001 - TimeoutError of several kinds
            raise RenderError(f"no Dask worker connected to the scheduler within {timeout:g} s") from None
        reports = self.client.run(environment_report, self.setup.variant)
        expected = versions()
        problems = []
        for addr, rep in sorted(reports.items()):
            diffs = [f"{k} {rep.get(k)} (here {v})" for k, v in expected.items() if rep.get(k) != v]
            if rep.get("variant_error"):
                diffs.append(rep["variant_error"])
            if diffs:
                problems.append(f"worker {addr}: " + "; ".join(diffs))
        if problems:
            raise RenderError("Dask workers do not match this machine: " + " | ".join(problems))

    # The interface.

    def submit(self, task: FrameTask) -> Future:
        with self.lock:
            if self.closed:
                raise RenderError("the executor is shut down")
            key = f"render-frame-{task.frame!r}-{os.urandom(6).hex()}"
            dfut = self.client.submit(render_task, self.scene_key, self.setup, task, self.shared_output,
                                      self.recycle, key=key, pure=False)
            fut = _FrameFuture(dfut)
            self.futures[key] = (task, fut)
        dfut.add_done_callback(lambda d: self._finish(key, d))
        return fut

    def in_progress(self) -> list[float]:
        """Frames that workers are rendering now (asked of the scheduler at most twice a second;
        runner.run asks while it waits, which also drives the frame timeout)."""
        now = time.monotonic()
        if now - self._processing[0] < 0.5 or self.closed:
            return self._processing[1]
        try:
            processing = self.client.processing()
        except Exception:  # noqa: BLE001 - the display is best-effort
            processing = {}
        busy = {k: addr for addr, keys in processing.items() for k in keys}
        with self.lock:
            frames = [t.frame for k, (t, _) in self.futures.items() if k in busy]
        self._running_since = {k: self._running_since.get(k, now) for k in busy}
        self._processing = (now, frames)
        self._restart_overdue(busy, now)
        return frames

    def _restart_overdue(self, busy: dict[str, str], now: float) -> None:
        """Restart the workers of tasks running past the frame timeout (a hung frame would hold
        its worker for ever); a frame that timed out `retries` + 1 times fails."""
        limit = self.frame_timeout.limit()
        if limit is None:
            return
        for key, since in list(self._running_since.items()):
            if now - since <= limit:
                continue
            with self.lock:
                entry = self.futures.get(key)
            if entry is None:
                continue
            task, fut = entry
            self._running_since.pop(key)
            count = self._timeouts[task.frame] = self._timeouts.get(task.frame, 0) + 1
            self._last_limit = limit
            if count > self.retries:
                fut.set_exception(self._timed_out(task.frame))
                fut.cancel_dask()
            try:
                self.client.restart_workers([busy[key]], raise_for_error=False)
            except Exception:  # noqa: BLE001 - a worker that is already gone
                pass

    def shutdown(self) -> None:
        """Cancel the outstanding frames (after runner.run none are left) and close the client and
        the local cluster."""
        with self.lock:
            self.closed = True
            outstanding = list(self.futures.values())
        for _, fut in outstanding:
            fut.cancel()
        self._close()

    def _timed_out(self, frame: float) -> FrameFailed:
        return FrameFailed(f"frame {frame:g} ran for more than {self._last_limit:g} s (the frame timeout) on "
                           f"{self._timeouts[frame]} worker(s), each restarted")

    # Results.

    def _finish(self, key: str, dfut: Any) -> None:
        with self.lock:
            entry = self.futures.pop(key, None)
        if entry is None:
            return
        task, fut = entry
        if fut.done():
            return
        try:
            status = dfut.status
            if status == "cancelled":
                if self.closed:
                    fut.cancel()
                else:  # cancelled by the cluster, not by us: a failure runner.run can report
                    fut.set_exception(FrameFailed(f"frame {task.frame:g}: the Dask cluster cancelled its task"))
                return
            if status == "error":
                exc = dfut.exception()
                # A frame whose hangs made Dask give up (KilledWorker) failed by its timeouts.
                fut.set_exception(self._timed_out(task.frame) if task.frame in self._timeouts
                                  else self._failure(task, exc))
                return
            record, data = dfut.result()
            if data is not None:
                with atomic_path(Path(task.out_dir) / record["file"], ".exr.tmp") as tmp:
                    tmp.write_bytes(data)
            fut.dask_future = None  # the result is here: let the worker drop its copy (and recycle)
            self.frame_timeout.finished(record["seconds"])
            fut.set_result(record)
        except Exception as exc:  # noqa: BLE001 - the frame's Future carries every failure
            if not fut.done():  # e.g. writing the EXR bytes here on a full disk
                fut.set_exception(exc if isinstance(exc, RenderError) else
                                  FrameFailed(f"frame {task.frame:g}: {describe_error(exc)}", stops_the_run(exc)))

    @staticmethod
    def _failure(task: FrameTask, exc: BaseException) -> RenderError:
        from distributed import KilledWorker

        if isinstance(exc, KilledWorker):
            return FrameFailed(f"frame {task.frame:g} killed every Dask worker that tried it "
                               f"(distributed.KilledWorker: {exc})")
        return exc if isinstance(exc, FrameFailed) else FrameFailed(describe_error(exc), stops_the_run(exc))

    def _close(self) -> None:
        try:
            self.client.close(timeout=10)
        except Exception:  # noqa: BLE001 - closing is best-effort
            pass
        self._close_cluster()

    def _close_cluster(self) -> None:
        if self.cluster is not None:
            try:
                self.cluster.close(timeout=20)
            except Exception:  # noqa: BLE001
                pass
            self.cluster = None
