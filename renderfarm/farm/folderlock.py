"""One writer per output folder: a render (or a re-denoise) holds an exclusive lock on
`<folder>/.render-anim.lock` while it runs. A second one into the same folder would clean up
the first one's partial files (killing its frames mid-write) and fold a stale view of the
manifest over its records; instead it stops at once with an error naming the holder.

The lock is flock(2) on an open file: the kernel releases it when the holder exits, however it
exits (Ctrl-C, SIGKILL, power loss), so a lock is never left stale. On platforms without fcntl
there is no locking. `lock_holder` tells a reader (`render-anim status`, the viewer) whether a
render holds the folder, and who, without taking the lock from it.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from renderfarm.errors import RenderError

LOCK_NAME = ".render-anim.lock"
# How long a writer keeps trying for a lock that is taken: a reader's probe (lock_holder) holds a
# shared lock for microseconds, which must not refuse a render that starts at that moment; a
# real holder keeps it far longer than this.
ACQUIRE_PATIENCE_S = 0.25
_PID = re.compile(r"\bpid (\d+)")


@dataclass(frozen=True, slots=True)
class LockHolder:
    """Who holds a folder's lock: the text it wrote into the lock file ("render-anim (pid N:
    COMMAND)"), its pid read from that text (None if the text has none) and when it took the lock
    (the lock file's modification time, written as it is taken; epoch seconds)."""

    text: str
    pid: int | None
    since: float | None


def lock_holder(folder: Path) -> LockHolder | None:
    """The holder of `folder`'s lock, or None when no process holds it (or the folder has no lock
    file, or the platform no locking). Never creates the folder or the lock file; the probe is a
    shared lock held for an instant, which output_lock waits out (ACQUIRE_PATIENCE_S)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None
    try:
        fh = open(Path(folder) / LOCK_NAME, encoding="utf-8", errors="replace")  # noqa: SIM115 - closed below
    except OSError:
        return None  # no lock file: nothing ever locked the folder (or it cannot be read: nothing to say)
    with fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            pass  # held exclusively: a writer is at work
        except OSError:
            return None  # a filesystem without flock: output_lock could not have locked it either
        else:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)
            return None
        text = fh.read().strip()
        try:
            since: float | None = os.fstat(fh.fileno()).st_mtime
        except OSError:
            since = None
    match = _PID.search(text)
    return LockHolder(text or "another process", int(match.group(1)) if match else None, since if text else None)


@contextlib.contextmanager
def output_lock(folder: Path) -> Iterator[None]:
    """Hold the folder's lock for the block (creating the folder), or raise RenderError if
    another process holds it."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    folder.mkdir(parents=True, exist_ok=True)
    fh = open(folder / LOCK_NAME, "a+", encoding="utf-8")  # noqa: SIM115 - held for the block
    try:
        deadline = time.monotonic() + ACQUIRE_PATIENCE_S
        while True:
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() < deadline:
                    time.sleep(0.01)  # perhaps a reader's probe (see ACQUIRE_PATIENCE_S)
                    continue
                fh.seek(0)
                holder = fh.read().strip() or "another process"
                raise RenderError(f"{folder} is in use by {holder}; wait for it to finish or choose another "
                                  f"--out") from None
        # Who holds it, for the message above and for lock_holder (the lock itself is the flock,
        # not this text); writing it also sets the file's time, which lock_holder reports as since.
        fh.seek(0)
        fh.truncate()
        fh.write(f"render-anim (pid {os.getpid()}: {' '.join([Path(sys.argv[0]).name, *sys.argv[1:]])})")
        fh.flush()
        yield
    finally:
        fh.close()  # closing the file releases the lock
