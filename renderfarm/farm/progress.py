"""Progress of a render: a progress bar on a terminal (frames done/total, ETA, seconds per frame,
the frames being rendered) that fits the terminal at any width, plain lines otherwise, JSON Lines
with --log-json (json_event, which other commands can use too)."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Mapping
from datetime import UTC, datetime
from typing import Any, TextIO

BAR_MIN, BAR_MAX = 10, 40  # the bar's columns: a quarter of the terminal, none below 2 * BAR_MIN
TICK_REDRAW = 1.0  # seconds between redraws when only the clock moved (the ETA)


def time_stamp() -> str:
    """Now as ISO 8601 UTC with milliseconds, e.g. 2026-12-18T05:21:36.123Z (every JSON event's "time")."""
    return datetime.now(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def json_event(kind: str, data: Mapping[str, Any], stream: TextIO | None = None) -> None:
    """Write one JSON Lines event, {"event": kind, "time": time_stamp(), **data}, to `stream`
    (standard output by default, looked up at the call: click's test runner replaces it) and flush,
    so that a reader sees each event when it happens. Values JSON cannot hold are written as str."""
    record = {"event": kind, "time": time_stamp(), **{k: v for k, v in data.items() if k not in ("event", "time")}}
    out = stream or sys.stdout
    out.write(json.dumps(record, default=str) + "\n")
    out.flush()


def _clock(seconds: float) -> str:
    seconds = int(seconds + 0.5)
    h, rest = divmod(seconds, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


class _BarLine:
    """One line that fits the console whatever its width: the bar shrinks (and goes, below
    BAR_MIN columns) and the text is cut with an ellipsis; never padded, never wrapped. Measured
    at each redraw, so a resized terminal is followed."""

    def __init__(self, done: int, total: int, text: str) -> None:
        self.done, self.total, self.text = done, total, text

    def __rich_console__(self, console, options):  # noqa: ANN001, ANN204 - rich's protocol
        from rich.progress_bar import ProgressBar
        from rich.table import Table
        from rich.text import Text

        width = options.max_width
        text = Text(self.text, no_wrap=True, overflow="ellipsis", end="")
        # A quarter of the line whatever the text: the bar does not jump as the text grows; on a
        # terminal too narrow for both, the numbers matter more.
        bar = min(BAR_MAX, width // 4) if width >= 2 * BAR_MIN else 0
        if not bar:
            text.truncate(width, overflow="ellipsis")
            yield text
            return
        grid = Table.grid(padding=(0, 1), expand=False)
        grid.add_column(width=bar, no_wrap=True)
        grid.add_column(width=min(text.cell_len, width - bar - 1), no_wrap=True, overflow="ellipsis")
        # Named colours: rich's default RGB styles fall back to grey for "finished" on 16-colour terminals.
        grid.add_row(ProgressBar(total=max(1, self.total), completed=self.done, width=bar, style="bright_black",
                                 complete_style="cyan", finished_style="green"), text)
        yield grid


class Progress:
    """Shows a render's farm events ("plan", "frame", "retry", "failed", "tick": farm.runner.run's):
    a one-line progress bar (rich's live display) on a terminal, a line per finished or failed
    frame otherwise, JSON Lines (json_event) on standard output with `as_json`, nothing with
    `quiet` (except message()). `width`: the terminal's columns (default: asked of the terminal
    at each redraw)."""

    def __init__(self, total: int, *, quiet: bool = False, as_json: bool = False, stream: TextIO | None = None,
                 width: int | None = None) -> None:
        self.total = total
        self.done = 0
        self.quiet = quiet
        self.as_json = as_json
        self.stream = stream or sys.stderr
        self.width = width
        self.started: float | None = None  # at the first farm event
        self.last_draw = 0.0
        self.in_progress: list[float] = []
        self.ended: set[float] = set()  # finished or failed: never shown again, whatever a late tick says
        self.rendered = 0  # frames finished in this run and their total seconds (for the ETA)
        self.render_seconds = 0.0
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.closed = False
        self._live = None  # rich.live.Live, started at the first redraw
        self._console = None
        if self.tty and not (quiet or as_json):
            from rich.console import Console

            self._console = Console(file=self.stream, width=width, force_terminal=True, highlight=False)
            self.tty = not self._console.is_dumb_terminal  # TERM=dumb: no cursor control, plain lines

    def event(self, kind: str, data: dict[str, Any]) -> None:
        """Farm events: plan, frame, retry, failed, tick."""
        if self.as_json:
            if kind != "tick":
                json_event(kind, {k: v for k, v in data.items() if k != "in_progress"})
            return
        if self.started is None:  # the ETA's clock: from the first frame handed out, not the workers' start
            self.started = time.monotonic() - (data.get("seconds", 0.0) if kind == "frame" else 0.0)
        redraw = kind != "tick"
        if kind == "plan":  # comes once all frames are checked, perhaps after the first finished ones
            self.done += data["skipped"]
            if data["skipped"] and not self.quiet:
                self.message(f"{data['skipped']} of {data['total']} frames are current and skipped")
        elif kind == "frame":
            self.done += 1
            self.rendered += 1
            self.render_seconds += data["seconds"]
            self._ended(data["frame"])
            if not self.tty and not self.quiet:
                self.message(f"frame {data['frame']:g} done in {data['seconds']:.2f} s ({self.done}/{self.total})")
        elif kind in ("retry", "failed"):
            if kind == "failed":
                self.done += 1
                self._ended(data["frame"])
            else:  # back in the queue: shown again once a worker holds it
                self.ended.discard(data["frame"])
                self.in_progress = [f for f in self.in_progress if f != data["frame"]]
            if not self.quiet:
                self.message(f"frame {data['frame']:g}: {data['error']}" + (" - retrying" if kind == "retry" else ""))
        elif kind == "tick":
            busy = [f for f in data["in_progress"] if f not in self.ended]
            redraw = sorted(busy) != sorted(self.in_progress) or time.monotonic() - self.last_draw > TICK_REDRAW
            self.in_progress = busy
        if redraw and self.tty and not self.quiet and not self.closed:
            self._draw()

    def _ended(self, frame: float) -> None:
        self.ended.add(frame)
        self.in_progress = [f for f in self.in_progress if f != frame]

    def status_text(self) -> str:
        """The text beside the bar: frames done, the ETA and seconds per frame (once a frame of this
        run finished: before, there is nothing to estimate from) and the frames being rendered."""
        parts = [f"{self.done}/{self.total} frames"]
        if self.rendered and self.started is not None:
            elapsed = time.monotonic() - self.started
            eta = elapsed / self.rendered * max(0, self.total - self.done)
            parts.append(f"ETA {_clock(eta)}  {self.render_seconds / self.rendered:.2f} s/frame")
        if self.in_progress:
            parts.append("rendering " + ", ".join(f"{f:g}" for f in sorted(self.in_progress)))
        return "  ".join(parts)

    def _draw(self, refresh: bool = True) -> None:
        from rich.live import Live

        self.last_draw = time.monotonic()
        line = _BarLine(self.done, self.total, self.status_text())
        if self._live is None:
            # Redrawn only here (no refresh thread): the run loop's ticks drive it. Standard
            # streams are left alone; other output goes through message().
            self._live = Live(line, console=self._console, auto_refresh=False, transient=False,
                              redirect_stdout=False, redirect_stderr=False)
            self._live.start(refresh=refresh)
            # Live hides the cursor until stop(): an error that ends the command without close()
            # would leave the user's terminal without one.
            self._console.show_cursor(True)
        else:
            self._live.update(line, refresh=refresh)

    def message(self, text: str) -> None:
        """Print a line (a warning, a failed frame) above the bar, which stays below it."""
        if self._live is not None and not self.closed:
            from rich.text import Text

            self._console.print(Text(text), soft_wrap=True)  # Text: no markup in messages
        else:
            self.stream.write(text + "\n")
            self.stream.flush()

    def close(self) -> None:
        """The final bar (on a terminal); once, however often it is called."""
        if self.closed:
            return
        if self.tty and not self.quiet and not self.as_json:
            self.in_progress = []  # the last tick's frames are done by now
            self._draw(refresh=False)
            self._live.stop()  # draws it, ends the line and shows the cursor again
        self.closed = True
