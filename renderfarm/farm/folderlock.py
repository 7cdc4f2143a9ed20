"""One writer per output folder: a render (or a re-denoise) holds an exclusive lock on
`<folder>/.render-anim.lock` while it runs. A second one into the same folder would clean up
the first one's partial files (killing its frames mid-write) and fold a stale view of the
manifest over its records; instead it stops at once with an error naming the holder.

The lock is flock(2) on an open file: the kernel releases it when the holder exits, however it
exits (Ctrl-C, SIGKILL, power loss), so a lock is never left stale. On platforms without fcntl
there is no locking.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path

from renderfarm.errors import RenderError

LOCK_NAME = ".render-anim.lock"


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
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "another process"
            raise RenderError(f"{folder} is in use by {holder}; wait for it to finish or choose another "
                              f"--out") from None
        # Who holds it, for the message above (the lock itself is the flock, not this text).
        fh.seek(0)
        fh.truncate()
        fh.write(f"render-anim (pid {os.getpid()}: {' '.join([Path(sys.argv[0]).name, *sys.argv[1:]])})")
        fh.flush()
        yield
    finally:
        fh.close()  # closing the file releases the lock
