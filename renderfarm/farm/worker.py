"""A render worker process: parses the scene once, activates the backend once, then renders the
frames it is sent, one at a time, and reports each result (or error) back.

Started by forking the main process when that is safe (before drjit is imported there and
before any other thread runs: the child inherits the imported modules for free) and by `spawn`
otherwise (drjit's thread pool does not survive a fork)."""

from __future__ import annotations

import contextlib
import errno
import os
import time
import traceback
from pathlib import Path
from typing import Any

from .frames import frame_filename
from .messages import FrameDone, FrameError, FrameTask, Stop, WorkerReady, WorkerSetup, WorkerSetupFailed


def rss_bytes() -> int:
    """This process's resident memory (Linux; 0 where /proc is missing)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def render_task_frame(scene: Any, task: FrameTask, out_dir: Path, mi: Any, variant: str, cache: dict) -> Any:
    """Render one FrameTask (local and Dask workers alike), returning frame.render.FrameResult. Test
    hooks: RENDER_ANIM_TEST_CRASH_FRAME kills the process when it meets that frame (a stand-in
    for a frame that crashes Mitsuba every time); RENDER_ANIM_TEST_HANG_FRAME hangs at that frame
    (a deadlock); RENDER_ANIM_TEST_DISK_FULL_FROM fails every frame from that one on as a full
    disk would."""
    from renderfarm.frame.render import render_frame

    crash_frame = os.environ.get("RENDER_ANIM_TEST_CRASH_FRAME")
    if crash_frame is not None and float(crash_frame) == task.frame:
        os.kill(os.getpid(), 9)
    hang_frame = os.environ.get("RENDER_ANIM_TEST_HANG_FRAME")
    if hang_frame is not None and float(hang_frame) == task.frame:
        time.sleep(3600)
    disk_full_from = os.environ.get("RENDER_ANIM_TEST_DISK_FULL_FROM")
    if disk_full_from is not None and task.frame >= float(disk_full_from):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(out_dir / "frame.exr"))
    path = out_dir / (task.filename or frame_filename(task.frame))
    return render_frame(scene, task.frame, task.settings, path, mi, variant=variant, cache=cache,
                        motion_blur=task.motion_blur, shutter=task.shutter, base_seed=task.base_seed)


# Errors every later frame would meet as well: the output disk is full or read-only.
RUN_STOPPING_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS})


def stops_the_run(exc: BaseException) -> bool:
    """Whether a frame's error means the run should stop rather than go on failing frame after
    frame (a night of renders thrown away at the EXR write)."""
    return isinstance(exc, OSError) and exc.errno in RUN_STOPPING_ERRNOS


def describe_error(exc: BaseException) -> str:
    """An error as the user reads it: our own errors (bad input, I/O) and a full or read-only disk
    (stops_the_run) by their message; anything else, an internal fault, also says where it was
    raised, for the bug report (no traceback)."""
    from bsdl.errors import BSDLError
    from renderfarm.errors import RenderError

    text = f"{type(exc).__name__}: {exc}"
    # A full or read-only disk is the machine's state, not a fault in the code: where it was
    # raised would only suggest a bug report.
    if isinstance(exc, (RenderError, BSDLError)) or exc.__traceback__ is None or stops_the_run(exc):
        return text
    where = traceback.extract_tb(exc.__traceback__)[-1]
    return f"{text} (raised at {Path(where.filename).name}:{where.lineno} in {where.name})"


def _exit_with_parent() -> None:
    """Have Linux SIGKILL this worker when the process that started it dies: a main process
    that is killed (SIGTERM, SIGKILL, out of memory) must not leave workers rendering the frames
    they hold for nobody. Its journal already holds every finished frame; the next run cleans up
    a frame killed mid-write."""
    import ctypes
    import multiprocessing
    import signal

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the worker ends at its next read instead
        return
    parent = multiprocessing.parent_process()
    if parent is not None and os.getppid() != parent.pid:  # the parent died before the prctl
        os._exit(1)


def serve(conn, setup: WorkerSetup) -> None:  # noqa: ANN001 - a multiprocessing Connection
    """The worker's main loop (messages.py): WorkerReady or WorkerSetupFailed once, then one
    FrameTask in, one FrameDone or FrameError out, until Stop."""
    _exit_with_parent()
    # A process group of its own: a terminal's Ctrl-C (SIGINT to the foreground group) reaches
    # only the main process, which stops the run and the workers. Delivered here as well, it
    # would print a worker traceback, and inside mi.render Mitsuba's own handler "winds down":
    # it cuts the frame short and returns it as if finished.
    with contextlib.suppress(OSError):
        os.setpgid(0, 0)
    try:
        from bsdl.parser import parse
        from renderfarm.scene import backend

        choice = backend.Choice(setup.variant, "chosen by the farm", setup.llvm_path)
        mi = backend.activate(choice, setup.threads)
        scene = setup.scene if setup.scene is not None else parse(setup.scene_path, preprocessor=setup.preprocessor)
        cache: dict = {}
        conn.send(WorkerReady(rss_bytes()))
    except BaseException as exc:  # noqa: BLE001 - report any set-up failure to the parent
        conn.send(WorkerSetupFailed(describe_error(exc)))
        return
    while True:
        task = conn.recv()
        if isinstance(task, Stop):
            return
        try:
            result = render_task_frame(scene, task, Path(task.out_dir), mi, setup.variant, cache)
            rss = rss_bytes()
            conn.send(FrameDone(result.record(os.getpid(), rss), rss))
        except Exception as exc:  # noqa: BLE001 - a frame's error is reported, the worker goes on
            conn.send(FrameError(describe_error(exc), rss_bytes(), stops_the_run(exc)))
