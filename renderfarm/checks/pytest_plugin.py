"""pytest plugin (entry point `render_anim`): golden-image checks as a one-line test.

    def test_swing(render_anim_check):
        render_anim_check("scenes/swing.bsdl3", golden="tests/golden/swing", frames="0,6")

Relative paths are taken from pytest's rootdir. `pytest --render-anim-update` rewrites the goldens
(the test then passes and says so); without it nothing is ever rewritten. A failing check writes
its HTML report under `--render-anim-report` (default: the test's tmp_path/render-anim-report) and
fails the test with the check's text. A skipped pixel layer (another variant) passes with a warning.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("render-anim", "render-anim golden checks")
    group.addoption("--render-anim-update", action="store_true", default=False,
                    help="Rewrite render-anim goldens instead of checking against them.")
    group.addoption("--render-anim-report", default=None,
                    help="Folder for render-anim failure reports (default: each test's tmp_path).")
    group.addoption("--render-anim-variant", default="auto",
                    help="Mitsuba variant for render-anim checks (default auto).")


@pytest.fixture
def render_anim_check(request: pytest.FixtureRequest, tmp_path: Path):  # noqa: ANN201
    """render_anim_check(scene, golden=DIR, frames="0,6", **run_check_options) -> CheckResult."""
    from renderfarm.scene.backend import prefer_compatible_llvm

    prefer_compatible_llvm()  # before anything imports drjit
    from renderfarm.farm.frames import parse_frames

    from .golden import run_check

    config = request.config
    root = Path(config.rootpath)

    def check(scene: str | Path, golden: str | Path, frames: str | list[float] | None = None, **options):  # noqa: ANN003, ANN202
        scene_path = Path(scene) if Path(scene).is_absolute() else root / scene
        golden_dir = Path(golden) if Path(golden).is_absolute() else root / golden
        frame_list = parse_frames(frames) if isinstance(frames, str) else frames
        report = config.getoption("--render-anim-report")
        report_dir = (Path(report) / request.node.name) if report else tmp_path / "render-anim-report"
        options.setdefault("variant", config.getoption("--render-anim-variant"))
        result = run_check(scene_path, golden_dir, frames=frame_list, update=config.getoption("--render-anim-update"),
                           report_dir=report_dir, **options)
        if result.status in ("fail", "error"):
            pytest.fail(result.text(), pytrace=False)
        skipped = {fc.pixels_skipped for fc in result.frames if fc.pixels_skipped}
        for why in skipped:
            warnings.warn(f"render-anim: pixel layer skipped for {scene}: {why}", stacklevel=2)
        return result

    return check
