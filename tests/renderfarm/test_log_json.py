"""`render --log-json`: every event is a time-stamped JSON line on standard output, and every
warning (the scene's parse warnings, the materials' fallbacks, the backend's) is one of them."""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from renderfarm.cli import _RenderEvents
from renderfarm.farm.progress import Progress

STAMP = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z$")
SCENE = """using 3D;
camera { perspective { eye [0,-12,3]; lookat [0,0,1]; resolution (16, 16); } background [.2,.2,.3]; }
pointLight (1, [1,1,1]) { position [5,-10,10]; }
sphere (1, [0,0,1]) { shader ("missing.bsl", 1); }
"""


@pytest.mark.integration
def test_every_event_has_a_time_stamp_and_every_warning_is_an_event(tmp_path: Path) -> None:
    scene = tmp_path / "grey.bsdl3"
    scene.write_text(SCENE)
    r = subprocess.run([sys.executable, "-m", "renderfarm.cli", str(scene), "--frames", "0", "--spp", "1",
                        "--workers", "1", "--out", str(tmp_path / "out"), "--no-movie", "--log-json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    events = [json.loads(line) for line in r.stdout.splitlines()]  # nothing else on standard output
    assert all(STAMP.match(e["time"]) for e in events), events
    assert events[-1]["event"] == "summary" and events[-1]["rendered"] == [0.0]
    assert {"plan", "frame"} <= {e["event"] for e in events}
    start = next(e for e in events if e["event"] == "start")  # the settings, before any frame
    assert [e["event"] for e in events].index("start") < [e["event"] for e in events].index("frame")
    assert start["job"]["settings"]["spp"] == 1 and start["job"]["naming"] == "grey.####" and start["variant"]
    warnings = [e for e in events if e["event"] == "warning"]
    parse = [w for w in warnings if w["source"] == "scene"]
    assert parse and "missing.bsl" in parse[0]["message"]
    assert parse[0]["file"].endswith("grey.bsdl3") and parse[0]["line"] == 4
    assert any(w["source"] == "materials" and "mid-grey matte" in w["message"] for w in warnings)
    assert "missing.bsl" not in r.stderr  # said once, as JSON


def _events(log_json: bool, quiet: bool = False) -> tuple[_RenderEvents, io.StringIO]:
    stream = io.StringIO()
    return _RenderEvents(Progress(3, quiet=quiet, as_json=log_json, stream=stream), quiet, log_json), stream


def test_under_log_json_warnings_the_executor_and_the_movie_are_events(capsys: pytest.CaptureFixture[str]) -> None:
    events, stream = _events(log_json=True)
    events("warning", {"message": "rendered as a mid-grey matte", "source": "materials"})
    events("warning", {"message": "rendering with scalar_rgb", "source": "backend"})
    events("executor", {"kind": "dask", "where": "local:2", "dashboard": None})
    movie = SimpleNamespace(path=Path("out/x.mp4"), frame_count=3, fps=24.0, view="standard", still=False, notes=[])
    events("movie", {"report": movie})
    out = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [(e["event"], e.get("source")) for e in out] == [
        ("warning", "materials"), ("warning", "backend"), ("executor", None), ("movie", None)]
    assert all(STAMP.match(e["time"]) for e in out)
    assert out[3]["path"] == str(Path("out/x.mp4")) and out[3]["frames"] == 3
    assert stream.getvalue() == "warning: rendering with scalar_rgb\n"  # the backend's is said on stderr too


def test_without_log_json_warnings_are_printed_even_when_quiet(capsys: pytest.CaptureFixture[str]) -> None:
    events, stream = _events(log_json=False, quiet=True)
    events("warning", {"message": "rendered as a mid-grey matte", "source": "materials"})
    events("executor", {"kind": "dask", "where": "local:2", "dashboard": None})
    assert stream.getvalue() == "warning: rendered as a mid-grey matte\n"
    assert capsys.readouterr().out == ""
