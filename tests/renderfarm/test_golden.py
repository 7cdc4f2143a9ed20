"""Golden checks (renderfarm.checks.golden): the repository's goldens pass (posed-scene snapshots and
pixels), real changes fail with a diff that names what changed, and re-renders with 20 other
seeds stay within the documented tolerance (no false alarms)."""

from __future__ import annotations

import json
import shutil
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import bsdl
from renderfarm.checks.golden import (
    GoldenSettings,
    Tolerance,
    compare_images,
    compare_snapshots,
    run_check,
    snapshot,
    snapshot_text,
)
from renderfarm.cli import main
from renderfarm.frame.render import render_frame
from renderfarm.io.exr import read_exr
from renderfarm.scene import backend
from renderfarm.scene.translate import RenderSettings

pytest_plugins = ["pytester"]
if not any(ep.value == "renderfarm.checks.pytest_plugin" for ep in entry_points(group="pytest11")):
    pytest_plugins.append("renderfarm.checks.pytest_plugin")  # an editable install made before the entry point

REPO = Path(__file__).resolve().parents[2]
GOLDEN = REPO / "tests" / "golden"
SWING = REPO / "scenes" / "swing.bsdl3"
CASES = [("swing", SWING), ("turnAround", GOLDEN / "scenes" / "turnAround.bsdl3"),
         ("sphere", GOLDEN / "scenes" / "sphere.bsdl3"), ("box", GOLDEN / "scenes" / "box.bsdl3")]


@pytest.fixture(scope="module")
def mi():
    choice = backend.choose("auto")
    return backend.activate(choice)


def _variant() -> str:
    return backend._ACTIVE[0].variant


def _golden_variant(name: str) -> str:
    return json.loads((GOLDEN / name / "golden.json").read_text())["variant"]


def _modified_swing(tmp_path: Path, old: str, new: str) -> Path:
    text = SWING.read_text()
    assert text.count(old) == 1, old
    path = tmp_path / "swing.bsdl3"  # same stem: the same per-frame seeds as the golden
    path.write_text(text.replace(old, new))
    return path


# ------------------------------------------------------------------ the repository's goldens

@pytest.mark.parametrize(("name", "scene"), CASES, ids=[c[0] for c in CASES])
def test_golden_snapshots_match(name: str, scene: Path) -> None:
    result = run_check(scene, GOLDEN / name, pixels=False)
    assert result.status == "pass", result.text()
    assert all(not fc.snapshot_diffs for fc in result.frames)


@pytest.mark.parametrize(("name", "scene"), CASES, ids=[c[0] for c in CASES])
def test_golden_pixels_match(mi, name: str, scene: Path, tmp_path: Path) -> None:
    if _golden_variant(name) != _variant():
        pytest.skip(f"golden rendered with {_golden_variant(name)}, this machine uses {_variant()}")
    result = run_check(scene, GOLDEN / name, mi=mi, report_dir=tmp_path / "report")
    assert result.status == "pass", result.text()
    assert all(fc.image is not None and fc.image.passed for fc in result.frames)


def test_goldens_are_small() -> None:
    for name, _ in CASES:
        for f in (GOLDEN / name).iterdir():
            assert f.stat().st_size < 64_000, f


# ------------------------------------------------------------------ layer 1

def test_snapshot_is_canonical() -> None:
    scene = bsdl.parse(SWING)
    a, b = snapshot(scene, 6.0), snapshot(scene, 6.0)
    assert snapshot_text(a) == snapshot_text(b)
    assert "hash" not in a

    def floats(v):  # noqa: ANN001, ANN202
        if isinstance(v, float):
            yield v
        elif isinstance(v, dict):
            for x in v.values():
                yield from floats(x)
        elif isinstance(v, list):
            for x in v:
                yield from floats(x)

    for x in floats(a):
        assert x == float(f"{x:.9g}") and (x == 0.0 or abs(x) >= 1e-12)
        assert not (x == 0.0 and str(x) == "-0.0")


def test_small_move_fails_and_names_shape_and_field(mi, tmp_path: Path) -> None:
    moved = _modified_swing(tmp_path, "box ([-3.5,-1,4.8],[3.5,1,5])", "box ([-3.5,-0.99,4.8],[3.5,1.01,5])")
    result = run_check(moved, GOLDEN / "swing", mi=mi, report_dir=tmp_path / "report")
    assert result.status == "fail" and result.exit_code == 1
    diffs = [d for fc in result.frames for d in fc.snapshot_diffs]
    assert any(d.startswith("shape swing/list/turn/seat/list/box#0: params.") for d in diffs), diffs
    assert any("bbox" in d for d in diffs), diffs
    assert not any("cylinder" in d for d in diffs), diffs  # only the box moved
    report = Path(result.report)
    assert report.name == "index.html" and "swing/list/turn/seat/list/box#0" in report.read_text()
    # reference, result, difference, failing pixels and (with flip-evaluator) the FLIP map
    assert len(list(report.parent.glob("*.png"))) == 5 * len(result.frames)
    assert all(fc.flip_mean is not None for fc in result.frames)


def test_colour_change_fails(mi, tmp_path: Path) -> None:
    changed = _modified_swing(tmp_path, "define brown   matte { diffuse [.3,.2,.2]; }",
                              "define brown   matte { diffuse [.3,.2,.21]; }")
    result = run_check(changed, GOLDEN / "swing", pixels=False)
    assert result.status == "fail"
    for fc in result.frames:
        assert fc.snapshot_diffs == ["shape swing/list/turn/seat/list/box#0: material.diffuse[2]: 0.2 -> 0.21"]


def test_pixel_layer_alone_sees_a_colour_change(mi, tmp_path: Path) -> None:
    """The ground's green 0.5 -> 0.575 (15 %): the pixel layer fails on its own (the seat box is too
    small at 64x64 for a colour change there to exceed `failpercent`: layer 1 is what catches it).
    The path tracer decodes colours as sRGB values: a channel as dark as the blue 0.2 changes by
    less than the absolute tolerance in linear light, so the change is in the bright channel."""
    if _golden_variant("swing") != _variant():
        pytest.skip("pixel golden made with another variant")
    changed = _modified_swing(tmp_path, "define green   matte { diffuse [.2,.5,.2]; }",
                              "define green   matte { diffuse [.2,.575,.2]; }")
    result = run_check(changed, GOLDEN / "swing", mi=mi)
    assert result.status == "fail"
    for fc in result.frames:
        assert fc.image is not None and not fc.image.passed, fc.image.summary()


def test_modelling_function_change_fails(mi, tmp_path: Path) -> None:
    changed = _modified_swing(tmp_path, 'alpha (60, "sin",0,0.05,0)', 'alpha (60, "id",0,0.05,0)')
    result = run_check(changed, GOLDEN / "swing", frames=[6.0], mi=mi)
    assert result.status == "fail"
    diffs = result.frames[0].snapshot_diffs
    assert any(d.startswith("shape swing/list/turn/seat/list/box#0: to_world") for d in diffs), diffs
    assert not any("stage" in d for d in diffs), diffs  # the frame did not move
    # frame 0 is the rest pose either way: unchanged
    assert run_check(changed, GOLDEN / "swing", frames=[0.0], pixels=False).status == "pass"


def test_pixel_layer_alone_sees_a_one_unit_move(mi, tmp_path: Path) -> None:
    if _golden_variant("swing") != _variant():
        pytest.skip("pixel golden made with another variant")
    moved = _modified_swing(tmp_path, "box ([-3.5,-1,4.8],[3.5,1,5])", "box ([-3.5,-1,5.8],[3.5,1,6])")
    scene = bsdl.parse(moved)
    s = GoldenSettings()
    r = render_frame(scene, 0.0, RenderSettings(spp=s.spp, resolution=s.resolution), tmp_path / "out.exr", mi,
                     variant=_variant())
    golden, _ = read_exr(GOLDEN / "swing" / "frame_+000000.000000.exr")
    cmp = compare_images(golden, read_exr(r.path)[0])
    assert not cmp.passed, cmp.summary()


# ------------------------------------------------------------------ layer 2: tolerances

def test_compare_images_semantics() -> None:
    g = np.full((10, 10, 4), 0.5, np.float32)
    tol = Tolerance(fail=0.02, failrelative=0.05, failpercent=3.0, hardfail=0.3, hardfailrelative=0.25)
    assert compare_images(g, g, tol).passed
    r = g.copy()
    r[0, :3, 0] += 0.05  # 3 % of the pixels just over 0.02 + 0.05 * 0.5
    assert compare_images(g, r, tol).passed and compare_images(g, r, tol).failed_pixels == 3
    r[0, 3, 0] += 0.05
    assert not compare_images(g, r, tol).passed  # 4 %
    r = g.copy()
    r[5, 5, 1] += 0.45  # one pixel over the hard limit 0.3 + 0.25 * 0.5
    c = compare_images(g, r, tol)
    assert not c.passed and c.hard_pixels == 1 and c.max_at == (5, 5)
    r = g.copy()
    r[..., 3] = 0.0  # alpha is not compared
    assert compare_images(g, r, tol).passed
    assert not compare_images(g, g[:5], tol).passed


SEED_CASES = [(SWING, 6.0), (GOLDEN / "scenes" / "turnAround.bsdl3", 5.0)]


@pytest.mark.integration
@pytest.mark.parametrize(("scene_path", "frame"), SEED_CASES, ids=["swing", "turnAround"])
def test_other_seeds_pass_within_tolerance(mi, scene_path: Path, frame: float, tmp_path: Path) -> None:
    """No false alarm: a golden rendered with base seed 0 and 20 re-renders with base seeds 1..20 at
    the same settings (32x32, 1024 spp) all pass with the default Tolerance."""
    scene = bsdl.parse(scene_path)
    settings = RenderSettings(spp=1024, resolution=(32, 32))

    def render(seed: int) -> np.ndarray:
        r = render_frame(scene, frame, settings, tmp_path / f"{seed}.exr", mi, variant=_variant(), base_seed=seed)
        return read_exr(r.path)[0]

    golden = render(0).astype(np.float16)  # as stored
    worst = []
    for seed in range(1, 21):
        cmp = compare_images(golden, render(seed))
        assert cmp.passed, f"seed {seed}: {cmp.summary()}"
        worst.append(cmp.failed_percent)
    assert max(worst) < Tolerance().failpercent


# ------------------------------------------------------------------ other variants, CLI, plugin

def test_other_variant_skips_pixels_and_says_why(mi, tmp_path: Path) -> None:
    golden = tmp_path / "golden"
    shutil.copytree(GOLDEN / "swing", golden)
    meta = json.loads((golden / "golden.json").read_text())
    meta["variant"] = "cuda_ad_rgb" if _variant() != "cuda_ad_rgb" else "llvm_ad_rgb"
    (golden / "golden.json").write_text(json.dumps(meta))
    result = run_check(SWING, golden, mi=mi)
    assert result.status == "pass"
    for fc in result.frames:
        assert fc.image is None and "--statistical" in fc.pixels_skipped
    assert "SKIPPED" in result.text()


def test_cli_exit_codes_and_explicit_update(mi, tmp_path: Path) -> None:
    runner = CliRunner()
    golden = tmp_path / "g"
    r = runner.invoke(main, ["check", str(SWING), "--golden", str(golden)])
    assert r.exit_code == 2 and "--update" in r.output and not golden.exists()  # never created silently
    r = runner.invoke(main, ["check", str(SWING), "--golden", str(golden), "--frames", "0,6", "--update",
                             "--resolution", "16x16", "--spp", "64"])
    assert r.exit_code == 0, r.output
    assert json.loads((golden / "golden.json").read_text())["settings"]["resolution"] == [16, 16]
    r = runner.invoke(main, ["check", str(SWING), "--golden", str(golden)])
    assert r.exit_code == 0 and "PASS" in r.output, r.output
    moved = _modified_swing(tmp_path, "box ([-3.5,-1,4.8],[3.5,1,5])", "box ([-3.5,-1,4.9],[3.5,1,5])")
    r = runner.invoke(main, ["check", str(moved), "--golden", str(golden), "--snapshots-only",
                             "--report", str(tmp_path / "rep")])
    assert r.exit_code == 1 and "box#0" in r.output, r.output
    r = runner.invoke(main, ["check", str(SWING), "--golden", str(golden), "--frames", "3"])
    assert r.exit_code == 2 and "not in the golden" in r.output
    r = runner.invoke(main, ["check", str(SWING), "--golden", str(golden), "--spp", "4"])
    assert r.exit_code == 2


@pytest.mark.integration
def test_pytest_plugin_fixture_and_update_option(mi, pytester: pytest.Pytester) -> None:
    shutil.copy(SWING, pytester.path / "swing.bsdl3")
    pytester.makepyfile(test_user="""
        def test_swing(render_anim_check):
            render_anim_check("swing.bsdl3", golden="golden/swing", frames="0,6")
    """)
    args = [] if "renderfarm.checks.pytest_plugin" not in pytest_plugins else ["-p", "renderfarm.checks.pytest_plugin"]
    args += ["-p", "no:cacheprovider", "-q"]
    pytester.runpytest_inprocess(*args).assert_outcomes(failed=1)  # no golden yet: an error, not a silent write
    assert not (pytester.path / "golden").exists()
    pytester.runpytest_inprocess(*args, "--render-anim-update").assert_outcomes(passed=1)
    assert (pytester.path / "golden" / "swing" / "golden.json").exists()
    pytester.runpytest_inprocess(*args).assert_outcomes(passed=1)
    text = (pytester.path / "swing.bsdl3").read_text().replace("[.3,.2,.2]", "[.3,.2,.25]")
    (pytester.path / "swing.bsdl3").write_text(text)
    res = pytester.runpytest_inprocess(*args)
    res.assert_outcomes(failed=1)
    res.stdout.fnmatch_lines(["*material.diffuse*"])


def test_compare_snapshots_names_added_removed_and_changed_fields() -> None:
    scene = bsdl.parse(SWING)
    golden = snapshot(scene, 6.0)
    current = json.loads(json.dumps(golden))
    current["camera"]["eye"][0] = 31.0
    current["shapes"].pop(1)  # the first stage cylinder goes: the later ones shift by one occurrence
    diffs = compare_snapshots(golden, current)
    assert "camera.eye[0]: 30.0 -> 31.0" in diffs
    assert "shape swing/list/stage/list/cylinder#4: removed" in diffs
    assert any(d.startswith("shape swing/list/stage/list/cylinder#0: params.") for d in diffs)
    assert compare_snapshots(golden, golden) == []
