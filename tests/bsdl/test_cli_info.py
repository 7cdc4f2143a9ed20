"""`render-anim info SCENE`: exit status, text and JSON output, errors without tracebacks."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

import bsdl
from renderfarm.cli import main

CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus"
SPHERES = CORPUS / "primitives3D" / "sphere.bsdl3"
SCRIPT = Path(sys.executable).with_name("render-anim")


def run(*args: str) -> tuple[int, str, str]:
    """Invoke the CLI in-process; (exit status, stdout, stderr)."""
    result = CliRunner().invoke(main, list(args), catch_exceptions=True)
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result.exit_code, result.stdout, result.stderr


@pytest.fixture
def corpus_scene() -> Path:
    if not SPHERES.exists():
        pytest.skip(f"no corpus at {CORPUS}")
    return SPHERES


def test_info_on_a_corpus_scene(corpus_scene: Path) -> None:
    code, out, err = run("info", str(corpus_scene))
    assert code == 0, err
    assert "camera" in out and "perspective" in out
    assert "sphere 4" in out
    assert "Traceback" not in out + err


def test_info_json_parses(corpus_scene: Path) -> None:
    code, out, err = run("info", "--json", str(corpus_scene))
    assert code == 0, err
    summary = json.loads(out)
    assert summary["file"] == str(corpus_scene)
    assert summary["camera"]["type"] == "perspective"
    assert summary["camera"]["resolution"] == [300, 300]
    assert summary["primitives"]["sphere"] == 4
    assert summary["lights"] and summary["lights"][0]["type"] == "pointLight"
    assert summary["warnings"] == []
    assert summary["frame_window"] is None


@pytest.mark.parametrize("engine", ["cpp", "pcpp"])
def test_info_preprocessor_option(engine: str, corpus_scene: Path) -> None:
    code, out, err = run("info", "--json", "--preprocessor", engine, str(corpus_scene))
    if code != 0 and "not installed" in err:
        pytest.skip("GNU cpp not installed")
    assert code == 0, err
    assert json.loads(out)["preprocessor"] == engine


def test_info_animation_scene() -> None:
    swing = CORPUS / "animation" / "swing.bsdl3"
    if not swing.exists():
        pytest.skip("no corpus")
    code, out, err = run("info", "--json", str(swing))
    assert code == 0, err
    summary = json.loads(out)
    assert summary["animations"]
    assert summary["frame_window"] is not None


def test_info_json_warnings_have_positions(write_scene) -> None:
    path = write_scene("using 3D;\nsphere(1, [0,0,0]) { frob; };\ncamera;\npointLight (1, [1,1,1]);\n")
    code, out, err = run("info", "--json", str(path))
    assert code == 0
    (warning,) = json.loads(out)["warnings"]
    assert (warning["line"], warning["column"]) == (2, len("sphere(1, [0,0,0]) { ") + 1)
    assert warning["category"] == "BSDLNameError"
    assert "frob" in warning["message"]


def test_info_prints_warnings_on_stderr(write_scene) -> None:
    path = write_scene("using 3D;\nsphere(1, [0,0,0]) { frob; };\n")
    code, out, err = run("info", str(path))
    assert code == 0
    assert f"{path}:2:22: warning: unknown specifier frob" in err
    assert "frob" not in out.split("warnings")[0]


@pytest.mark.parametrize(
    ("text", "line", "column", "kind"),
    [
        ("using 3D;\nlist { sphere(1, [0,0,0]); };;\n", 2, 30, "syntax error"),
        ("using 3D;\nlist { }\n", 2, 8, "syntax error"),
        ("using 3D;\nconst x [1,2,3] + 1;\n", 2, 17, "type error"),
        ('using 3D;\n#include "nothere.inc"\n', 2, None, "include error"),
        ("sphere(1, [0,0,0]);\n", 1, 1, "name error"),
        ("using 3D;\n" + "list {\n" * 300, 258, 1, "limit error"),
    ],
)
def test_bad_scene_exits_2_with_position_and_caret(text: str, line: int, column: int | None, kind: str,
                                                     write_scene) -> None:
    path = write_scene(text)
    code, out, err = run("info", str(path))
    assert code == 2
    assert out == ""
    assert "Traceback" not in err
    prefix = f"{path}:{line}:"
    # warnings collected before the error may come first
    first = next((x for x in err.splitlines() if x.startswith(prefix) and ": warning: " not in x), "")
    assert first, err
    col = int(first[len(prefix):].split(":")[0])
    if column is not None:
        assert col == column
    assert f": {kind}: " in first
    source_line = text.splitlines()[line - 1]
    lines = err.splitlines()
    assert f"    {source_line}" in lines
    caret = lines[lines.index(f"    {source_line}") + 1]
    assert caret == "    " + " " * (col - 1) + "^"


def test_strict_turns_warnings_into_exit_2(write_scene) -> None:
    path = write_scene("using 3D;\nsphere(0, [0,0,0]);\n")
    assert run("info", str(path))[0] == 0
    code, out, err = run("info", "--strict", str(path))
    assert code == 2
    assert "degenerate sphere" in err and f"{path}:2:" in err
    assert "Traceback" not in err


def test_missing_scene_file(tmp_path: Path) -> None:
    code, out, err = run("info", str(tmp_path / "nothere.bsdl3"))
    assert code == 2
    assert "nothere.bsdl3" in err
    assert "Traceback" not in err


def test_binary_junk_exits_cleanly(write_scene) -> None:
    path = write_scene(bytes(range(256)) * 64)
    code, out, err = run("info", str(path))
    assert code in (0, 2)
    assert "Traceback" not in out + err


@pytest.mark.integration
@pytest.mark.skipif(not SCRIPT.exists(), reason="console script not installed")
def test_console_script_exit_status(write_scene, corpus_scene: Path) -> None:
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    ok = subprocess.run([str(SCRIPT), "info", "--json", str(corpus_scene)], capture_output=True, text=True,
                        env=env, timeout=60)
    assert ok.returncode == 0, ok.stderr
    json.loads(ok.stdout)
    bad = write_scene("using 3D;\nsphere(1, [0,0,0]) {}\n")
    failed = subprocess.run([str(SCRIPT), "info", str(bad)], capture_output=True, text=True, env=env, timeout=60)
    assert failed.returncode == 2
    assert failed.stdout == ""
    assert f"{bad}:2:21: syntax error" in failed.stderr
    assert "    sphere(1, [0,0,0]) {}\n" + " " * 24 + "^" in failed.stderr
    assert "Traceback" not in failed.stderr


def test_info_counts_buildings_and_what_they_expanded_into() -> None:
    """The building system's `building`s are counted with the primitives they became (the
    original's counts for city/building_example: 19 buildings, 1292 primitives besides lights)."""
    from bsdl.info import summarize

    path = Path(__file__).resolve().parents[3] / "shared" / "corpus" / "city" / "building_example.bsdl3"
    if not path.exists():
        pytest.skip("no corpus")
    summary = summarize(bsdl.parse(path))
    assert summary["buildings"]["count"] == 19
    assert sum(summary["buildings"]["expanded_into"].values()) == 1290  # 2 of its boxes stand outside
    assert summary["unsupported"] == {}


def test_info_lists_the_shader_programs_with_their_parameters(tmp_path: Path) -> None:
    """Each shader texture's program: its parameters with the scene's arguments (by position) or
    the program's defaults, whether it lights and traces; a broken program says why, no traceback."""
    checkers = CORPUS / "shader" / "checkers.bsdl3"
    if not checkers.exists():
        pytest.skip(f"no corpus at {CORPUS}")
    code, out, err = run("info", str(checkers))
    assert code == 0, err
    assert 'checker3D(nx = 4, ny = 4, nz = 4, 1sEven = "eroded.bsl", sOdd = "marble.bsl"), lit' in out
    assert "checker2D(nu = 16, nv = 8, cEven = [0,0.8,0], cOdd = [1,0,0]), lit" in out
    (tmp_path / "bad.bsl").write_text("surface bad(f = 2) {\n  Col = f;\n}\n")
    scene = tmp_path / "s.bsdl3"
    scene.write_text(SPHERES.read_text().replace("using 3D;", "using 3D;\nsphere (1, [0,0,0]) { shader(\"bad.bsl\"); }", 1))
    code, out, err = run("info", "--json", str(scene))
    assert code == 0, err
    entry = json.loads(out)["shaders"][0]
    assert entry["program"] == "bad.bsl" and "bad.bsl:2:7" in entry["error"] and "Traceback" not in out + err
