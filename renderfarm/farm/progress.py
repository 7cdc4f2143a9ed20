"""Progress of a render: a real progress bar on a terminal (frames done/total, ETA, seconds per
frame, the frame each worker holds), plain lines otherwise, JSON Lines with --log-json."""

from __future__ import annotations

import json
import sys
import time
from typing import Any


class Progress:
    def __init__(self, total: int, *, quiet: bool = False, as_json: bool = False, stream=None) -> None:  # noqa: ANN001
        self.total = total
        self.done = 0
        self.quiet = quiet
        self.as_json = as_json
        self.stream = stream or sys.stderr
        self.started = time.monotonic()
        self.last_draw = 0.0
        self.in_progress: list[float] = []
        self.rendered = 0  # frames finished in this run and their total seconds (for the ETA)
        self.render_seconds = 0.0
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.closed = False

    def event(self, kind: str, data: dict[str, Any]) -> None:
        """Farm events: plan, frame, retry, failed, tick."""
        if self.as_json:
            if kind != "tick":
                print(json.dumps({"event": kind, **{k: v for k, v in data.items() if k != "in_progress"}},
                                 default=str), flush=True)
            return
        if kind == "plan":  # comes once all frames are checked, perhaps after the first finished ones
            self.done += data["skipped"]
            if data["skipped"] and not self.quiet:
                self._line(f"{data['skipped']} of {data['total']} frames are current and skipped")
        elif kind == "frame":
            self.done += 1
            self.rendered += 1
            self.render_seconds += data["seconds"]
            if not self.tty and not self.quiet:
                self._line(f"frame {data['frame']:g} done in {data['seconds']:.2f} s ({self.done}/{self.total})")
        elif kind in ("retry", "failed"):
            self.done += kind == "failed"
            if not self.quiet:
                self._line(f"frame {data['frame']:g}: {data['error']}" + (" - retrying" if kind == "retry" else ""))
        elif kind == "tick":
            self.in_progress = data["in_progress"]
        if self.tty and not self.quiet and time.monotonic() - self.last_draw > 0.2:
            self._draw()

    def _draw(self) -> None:
        self.last_draw = time.monotonic()
        width = 30
        filled = int(width * self.done / max(1, self.total))
        elapsed = time.monotonic() - self.started
        rendered = self.rendered
        remaining = self.total - self.done
        eta = elapsed / rendered * remaining if rendered else 0.0
        per = self.render_seconds / rendered if rendered else 0.0
        busy = ", ".join(f"{f:g}" for f in sorted(self.in_progress)) or "-"
        text = (f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} frames  "
                f"ETA {int(eta // 60)}:{int(eta % 60):02d}  {per:.2f} s/frame  rendering {busy}")
        self.stream.write(text[:200].ljust(100))
        self.stream.flush()

    def _line(self, text: str) -> None:
        if self.tty:
            self.stream.write("\r" + " " * 100 + "\r")
        self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """The final bar (on a terminal); once, however often it is called."""
        if self.closed:
            return
        self.closed = True
        if self.tty and not self.quiet and not self.as_json:
            self.in_progress = []  # the last tick's frames are done by now
            self._draw()
            self.stream.write("\n")
            self.stream.flush()
