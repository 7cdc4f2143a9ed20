"""Quality presets, denoised frames (layers in the EXR, re-denoising, determinism), the per-frame
time limit, and golden checks of denoised renders: real CLI runs, real Mitsuba and OIDN."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bsdl.parser import parse
from bsdl.pose import pose
from materials import srgb_to_linear
from renderfarm.farm.jobfile import frame_file
from renderfarm.frame.quality import DEFAULT_PRESET, PRESETS, resolve_quality
from renderfarm.frame.render import render_posed
from renderfarm.io.exr import read_exr, write_exr
from renderfarm.scene import backend
from renderfarm.scene.translate import RenderSettings

# The colours are sRGB-encoded (the path tracer decodes them): linear albedos .3,.6,.3 and
# .8,.2,.2, bright enough for the indirect light's noise that denoising has to remove.
SCENE = """using 3D;
camera { perspective { eye [0,-12,3]; lookat [0,0,1]; resolution (40, 32); } background [.2,.2,.3]; }
pointLight (1, [1,1,1]) { position [5,-10,10]; }
polygon ([-5,-5,0],[5,-5,0],[5,5,0],[-5,5,0]) { matte { diffuse [.584,.798,.584]; } }
move { action (0, 8) { direction ([4,0,0]); } sphere (1, [-2,0,1]) { matte { diffuse [.906,.485,.485]; } } }
"""


@pytest.fixture()
def scene_file(tmp_path: Path) -> Path:
    path = tmp_path / "roll.bsdl3"
    path.write_text(SCENE)
    return path


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "renderfarm.cli", *args], capture_output=True, text=True, timeout=300)


def test_presets_resolve_to_the_documented_settings() -> None:
    assert DEFAULT_PRESET == "final"
    expected = {"preview": (0.25, 4, 3, False, "fast"), "draft": (0.5, 8, 4, True, "fast"),
                "final": (1.0, 8, 6, False, "fast")}
    for name, values in expected.items():
        q = resolve_quality(name)
        assert (q.resolution_scale, q.spp, q.max_depth, q.denoise, q.denoise_quality) == values
        assert (PRESETS[name].resolution_scale, PRESETS[name].spp) == values[:2]
    # Each explicit option replaces only its own part; an explicit resolution replaces the scale.
    q = resolve_quality("draft", spp=3)
    assert (q.resolution_scale, q.spp, q.max_depth, q.denoise) == (0.5, 3, 4, True)
    q = resolve_quality("preview", max_depth=9, denoise=True, denoise_quality="high", resolution_given=True)
    assert (q.resolution_scale, q.spp, q.max_depth, q.denoise, q.denoise_quality) == (1.0, 4, 9, True, "high")
    assert resolve_quality(None) == resolve_quality("final")
    with pytest.raises(ValueError, match="unknown quality preset"):
        resolve_quality("ultra")


@pytest.mark.integration
def test_a_preset_sets_size_samples_and_denoising_and_options_override_it(scene_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "preview"
    r = cli(str(scene_file), "--frames", "1", "--quality", "preview", "--out", str(out), "--no-movie", "--quiet")
    assert r.returncode == 0, r.stderr
    image, header = read_exr(frame_file(out, 1.0))
    assert image.shape == (8, 10, 4)  # a quarter of 40x32
    assert header["spp"] == 4 and header["max_depth"] == 3 and header["denoised"] == 0
    out = tmp_path / "draft"
    r = cli(str(scene_file), "--frames", "1", "--quality", "draft", "--spp", "2", "--no-denoise",
            "--out", str(out), "--no-movie", "--quiet")
    assert r.returncode == 0, r.stderr
    image, header = read_exr(frame_file(out, 1.0))
    assert image.shape == (16, 20, 4) and header["spp"] == 2 and header["max_depth"] == 4
    assert header["denoised"] == 0


@pytest.mark.integration
def test_denoised_frames_keep_raw_albedo_and_normal_and_rerender_identically(scene_file: Path,
                                                                              tmp_path: Path) -> None:
    out = tmp_path / "out"
    args = (str(scene_file), "--frames", "0:2", "--spp", "1", "--resolution", "160x128", "--out", str(out),
            "--no-movie", "--quiet", "--denoise")
    r = cli(*args)  # with the default preset's model
    assert r.returncode == 0, r.stderr
    path = frame_file(out, 1.0)
    final, header = read_exr(path)
    raw, _ = read_exr(path, "raw")
    albedo, _ = read_exr(path, "albedo")
    normal, _ = read_exr(path, "normal")
    assert final.shape == raw.shape == (128, 160, 4) and albedo.shape == normal.shape == (128, 160, 3)
    assert header["denoised"] == 1 and header["pyoidn_version"] and header["denoise_quality"] == "fast"
    assert np.array_equal(final[..., 3], raw[..., 3])  # coverage is kept, only the colour is denoised
    assert not np.array_equal(final[..., :3], raw[..., :3])
    assert np.all(albedo[0, 0] == 0) and np.all(raw[0, 0] == 0)  # the raw render has no background
    background = np.float32(srgb_to_linear([0.2, 0.2, 0.3]))  # the path tracer decodes colours
    assert np.array_equal(final[0, 0, :3], background) and final[0, 0, 3] == 0.0  # composited after denoising: exact
    covered = raw[..., 3] == 1.0
    assert np.all(normal[0, 0] == 0) and covered.sum() > 100
    assert np.median(np.linalg.norm(normal[covered], axis=1)) == pytest.approx(1.0, abs=1e-3)  # unit normals
    # The denoised frame is closer to a converged render than the raw one (background composited).
    r = cli(*args[:2], "1", "--spp", "512", "--resolution", "160x128", "--no-denoise", "--out", str(tmp_path / "ref"),
            "--no-movie", "--quiet")
    assert r.returncode == 0, r.stderr
    reference, _ = read_exr(frame_file(tmp_path / "ref", 1.0))
    raw_composited = raw[..., :3] + (1 - raw[..., 3:]) * background
    error_raw = np.abs(raw_composited - reference[..., :3]).mean()
    error_denoised = np.abs(final[..., :3] - reference[..., :3]).mean()
    # Measured 0.92 with the fast model on this low-noise scene (test_denoise checks denoising itself).
    assert error_denoised < 0.97 * error_raw, (error_denoised, error_raw)
    # Re-rendering the frame gives the same pixels as the first run (seeds and OIDN deterministic).
    r = cli(*args[:2], "1", *args[3:], "--force")
    assert r.returncode == 0, r.stderr
    again, _ = read_exr(path)
    assert np.array_equal(again, final)
    # Re-denoising from the kept layers restores the colour, e.g. after the RGBA was overwritten.
    write_exr(path, np.zeros_like(final), {k: v for k, v in header.items() if isinstance(v, (int, float, str))
                                            and k not in ("compression", "type")},
              layers={"raw": raw, "albedo": albedo, "normal": normal})
    r = cli("denoise", str(out), "--frames", "1", "--no-movie")
    assert r.returncode == 0, r.stderr
    restored, restored_header = read_exr(path)
    assert np.array_equal(restored, final) and restored_header["scene_hash"] == header["scene_hash"]


@pytest.mark.integration
def test_redenoise_refuses_frames_without_layers(scene_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert cli(str(scene_file), "--frames", "0", "--spp", "2", "--no-denoise", "--out", str(out),
               "--no-movie", "--quiet").returncode == 0
    r = cli("denoise", str(out), "--no-movie")
    assert r.returncode == 2 and "only frames rendered with --denoise" in r.stderr and "Traceback" not in r.stderr


def test_a_time_limit_adds_passes_while_the_next_one_fits(scene_file: Path) -> None:
    mi = backend.activate(backend.choose("auto"))
    posed = pose(parse(scene_file), 1.0)
    ticks = iter(range(1000))

    def clock() -> float:  # one second per reading: every pass "takes" one second
        return float(next(ticks))

    settings = RenderSettings(spp=2, resolution=(8, 8), time_limit=3.5, seed=5,
                              python_plugins=mi.variant() != "scalar_rgb")
    frame = render_posed(posed, settings, mi, clock=clock)
    assert (frame.passes, frame.spp) == (3, 6)  # 1 s + 1 fits, 2 s + 1 fits, 3 s + 1 does not
    # At least one pass however small the budget; without a limit exactly one.
    assert render_posed(posed, settings.__class__(**{**_fields(settings), "time_limit": 0.001}), mi).passes == 1
    single = render_posed(posed, settings.__class__(**{**_fields(settings), "time_limit": None}), mi)
    assert (single.passes, single.spp) == (1, 2)
    # Later passes use new seeds: three passes average to less noise than one.
    assert not np.array_equal(frame.image, single.image)


def _fields(settings: RenderSettings) -> dict:
    return {name: getattr(settings, name) for name in settings.__dataclass_fields__}


@pytest.mark.integration
def test_the_time_limit_and_samples_taken_are_recorded(scene_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    r = cli(str(scene_file), "--frames", "0", "--spp", "1", "--time-limit", "0.5", "--no-denoise",
            "--resolution", "16x16", "--out", str(out), "--no-movie", "--quiet")
    assert r.returncode == 0, r.stderr
    record = json.loads((out / "manifest.json").read_text())["frames"][frame_file(out, 0.0).name]
    _, header = read_exr(frame_file(out, 0.0))
    assert record["time_limit"] == 0.5 and record["spp"] == header["spp_taken"] == header["passes"] >= 2
    assert header["time_limit"] == 0.5


@pytest.mark.integration
def test_golden_checks_of_denoised_renders_compare_the_raw_layer(scene_file: Path, tmp_path: Path) -> None:
    golden = tmp_path / "golden"
    r = cli("check", str(scene_file), "--golden", str(golden), "--frames", "1", "--update", "--denoise",
            "--spp", "256", "--resolution", "24x24")
    assert r.returncode == 0, r.stderr
    meta = json.loads((golden / "golden.json").read_text())
    assert meta["settings"]["denoise"] is True
    stored, header = read_exr(frame_file(golden, 1.0))
    assert header["layer"] == "raw" and stored.shape == (24, 24, 4)
    r = cli("check", str(scene_file), "--golden", str(golden))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "layer 2 (pixels): ok" in r.stdout
    r = cli("check", str(scene_file), "--golden", str(golden), "--denoise")
    assert r.returncode == 2 and "only apply with --update" in r.stderr
