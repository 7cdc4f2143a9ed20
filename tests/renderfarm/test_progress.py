"""The progress display (farm.progress.Progress): a bar that fits the terminal at any width and
redraws in place, no ETA before a frame finished, the frames in progress always current, plain
lines when not a terminal, nothing when quiet, time-stamped JSON Lines with --log-json."""

from __future__ import annotations

import io
import json
import re

import pytest
from rich.cells import cell_len

from renderfarm.farm.progress import Progress, json_event, time_stamp

ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")
STAMP = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z$")


class FakeTTY(io.StringIO):
    """A terminal as far as the display can tell."""

    def isatty(self) -> bool:
        return True


def _segments(raw: str) -> list[str]:
    """What each write left on the screen line: the text between carriage returns and newlines."""
    return [s for s in re.split(r"[\r\n]", ANSI.sub("", raw)) if s]


def _shown(raw: str) -> str:
    """The line on screen now (the last redraw)."""
    return _segments(raw)[-1]


def _run(progress: Progress, frames: int = 12, busy: int = 40) -> None:
    """A run's events: the plan, ticks with many frames in progress (a long status), finished frames."""
    progress.event("plan", {"total": frames, "todo": frames, "skipped": 0})
    for f in range(frames):
        progress.event("tick", {"in_progress": [float(x) for x in range(f, f + busy)]})
        progress.event("frame", {"frame": float(f), "seconds": 1.5, "file": f"frame_{f}.exr", "seed": 1})


@pytest.mark.parametrize("width", [40, 80, 200])
def test_the_bar_fits_the_terminal_and_redraws_in_place(width: int) -> None:
    tty = FakeTTY()
    progress = Progress(12, stream=tty, width=width)
    _run(progress)
    before_close = tty.getvalue()
    progress.close()
    raw = tty.getvalue()
    assert "\n" not in before_close, "a redraw started a new line"
    assert raw.count("\n") == 1 and ANSI.sub("", raw).endswith("\n")  # close() ends the bar's line once
    assert raw.count("\r") > 12  # redrawn in place: plan, each tick and frame
    for segment in _segments(raw):
        assert cell_len(segment) <= width, f"{cell_len(segment)} columns on a {width}-column terminal: {segment!r}"
    assert _shown(raw).startswith("━") or width < 40  # the bar, full at the end
    assert "12/12 frames" in _shown(raw)


def test_the_width_follows_the_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COLUMNS", "50")  # what rich asks when the stream has no terminal size of its own
    tty = FakeTTY()
    progress = Progress(12, stream=tty)
    _run(progress)
    progress.close()
    assert max(cell_len(s) for s in _segments(tty.getvalue())) <= 50


def test_a_very_narrow_terminal_still_gets_one_line_per_redraw() -> None:
    tty = FakeTTY()
    progress = Progress(12, stream=tty, width=12)
    _run(progress)
    progress.close()
    assert tty.getvalue().count("\n") == 1
    assert all(cell_len(s) <= 12 for s in _segments(tty.getvalue()))


def test_no_eta_before_the_first_frame_finished() -> None:
    tty = FakeTTY()
    progress = Progress(12, stream=tty, width=120)
    progress.event("plan", {"total": 12, "todo": 12, "skipped": 0})
    progress.event("tick", {"in_progress": [0.0, 1.0]})
    assert "ETA" not in progress.status_text()
    assert "ETA" not in tty.getvalue()
    assert "0/12 frames" in _shown(tty.getvalue())
    progress.event("frame", {"frame": 0.0, "seconds": 2.0})
    assert "ETA" in _shown(tty.getvalue()) and "2.00 s/frame" in _shown(tty.getvalue())
    progress.close()


def test_skipped_frames_alone_give_no_eta() -> None:
    progress = Progress(12, stream=FakeTTY(), width=120)
    progress.event("plan", {"total": 12, "todo": 2, "skipped": 10})
    assert "10/12 frames" in progress.status_text() and "ETA" not in progress.status_text()
    progress.close()


def test_the_frames_in_progress_are_always_current() -> None:
    tty = FakeTTY()
    progress = Progress(12, stream=tty, width=120)
    progress.event("plan", {"total": 12, "todo": 12, "skipped": 0})
    progress.event("tick", {"in_progress": [0.0, 2.0]})
    assert "rendering 0, 2" in _shown(tty.getvalue())
    progress.event("frame", {"frame": 0.0, "seconds": 1.0})  # at once, not at the next tick
    assert "rendering 2" in _shown(tty.getvalue()) and "0, 2" not in _shown(tty.getvalue())
    # A late tick (Dask's list is up to half a second old) still names the finished frame.
    progress.event("tick", {"in_progress": [0.0, 2.0]})
    assert "0, 2" not in _shown(tty.getvalue())
    progress.event("failed", {"frame": 2.0, "error": "boom"})
    assert "rendering" not in _shown(tty.getvalue())
    assert "frame 2: boom" in tty.getvalue()
    progress.event("tick", {"in_progress": [3.0]})  # a frame that starts is shown at once too
    assert "rendering 3" in _shown(tty.getvalue())
    progress.close()
    assert "rendering" not in _shown(tty.getvalue())


def test_a_retried_frame_leaves_the_display_until_a_worker_holds_it_again() -> None:
    tty = FakeTTY()
    progress = Progress(4, stream=tty, width=120)
    progress.event("tick", {"in_progress": [1.0]})
    progress.event("retry", {"frame": 1.0, "error": "worker died", "attempt": 1})
    assert "rendering" not in _shown(tty.getvalue())
    progress.event("tick", {"in_progress": [1.0]})
    assert "rendering 1" in _shown(tty.getvalue())
    progress.close()


def test_messages_are_printed_above_the_bar() -> None:
    tty = FakeTTY()
    progress = Progress(12, stream=tty, width=60)
    progress.event("tick", {"in_progress": [0.0]})
    progress.message("warning: [bold]not markup[/bold]")
    progress.event("frame", {"frame": 0.0, "seconds": 1.0})
    progress.close()
    screen = ANSI.sub("", tty.getvalue())
    assert "warning: [bold]not markup[/bold]\n" in screen
    assert "1/12 frames" in _shown(tty.getvalue())


def test_plain_lines_when_not_a_terminal() -> None:
    stream = io.StringIO()
    progress = Progress(3, stream=stream)
    _run(progress, frames=3, busy=2)
    progress.close()
    text = stream.getvalue()
    assert "\r" not in text and "\x1b" not in text
    assert text.splitlines() == [f"frame {f} done in 1.50 s ({f + 1}/3)" for f in range(3)]


@pytest.mark.parametrize("stream", [FakeTTY, io.StringIO])
def test_nothing_when_quiet(stream: type[io.StringIO]) -> None:
    out = stream()
    progress = Progress(12, quiet=True, stream=out)
    _run(progress)
    progress.event("retry", {"frame": 1.0, "error": "worker died", "attempt": 1})
    progress.close()
    assert out.getvalue() == ""


def test_json_events_carry_a_time_stamp(capsys: pytest.CaptureFixture[str]) -> None:
    progress = Progress(2, as_json=True, stream=FakeTTY())
    progress.event("plan", {"total": 2, "todo": 2, "skipped": 0})
    progress.event("tick", {"in_progress": [0.0]})
    progress.event("frame", {"frame": 0.0, "seconds": 1.0, "in_progress": [1.0]})
    progress.close()
    events = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [e["event"] for e in events] == ["plan", "frame"]  # ticks are the display's only
    assert all(STAMP.match(e["time"]) for e in events)
    assert "in_progress" not in events[1] and events[1]["frame"] == 0.0


def test_json_event_writes_one_line_with_the_kind_first() -> None:
    out = io.StringIO()
    json_event("start", {"settings": {"spp": 4}, "path": object(), "event": "ignored"}, out)
    line = out.getvalue()
    assert line.endswith("\n") and line.count("\n") == 1
    event = json.loads(line)
    assert list(event)[:2] == ["event", "time"] and event["event"] == "start"
    assert event["settings"] == {"spp": 4} and isinstance(event["path"], str)
    assert STAMP.match(time_stamp())


def test_the_cursor_stays_visible_while_the_bar_is_shown() -> None:
    """A command that ends in an error without close() must not leave the terminal without a cursor."""
    tty = FakeTTY()
    progress = Progress(12, stream=tty, width=80)
    progress.event("tick", {"in_progress": [0.0]})
    raw = tty.getvalue()
    assert raw.rfind("\x1b[?25h") > raw.rfind("\x1b[?25l")


def test_a_dumb_terminal_gets_plain_lines(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TERM", "dumb")
    tty = FakeTTY()
    progress = Progress(2, stream=tty, width=80)
    _run(progress, frames=2, busy=1)
    progress.close()
    assert tty.getvalue().splitlines() == ["frame 0 done in 1.50 s (1/2)", "frame 1 done in 1.50 s (2/2)"]
