"""Denoising with OIDN: the AOV integrators and their channel layout (real Mitsuba renders of the
swing at 48x48), the background handling of the split, and the Denoiser (real OIDN)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from bsdl.parser import parse
from bsdl.pose import pose
from materials import srgb_to_linear
from renderfarm.errors import RenderError
from renderfarm.frame.denoise import AOVS, Denoiser, aux_integrator, aux_layers
from renderfarm.scene import backend
from renderfarm.scene.translate import RenderSettings, load, translate

SWING = Path(__file__).resolve().parents[2] / "scenes" / "swing.bsdl3"
SIZE = 48
GROUND = (46, 40)  # (row, column) of a lit ground pixel; the top-left corner is background


@pytest.fixture(scope="module")
def mi():
    return backend.activate(backend.choose("auto"))


@pytest.fixture(scope="module")
def swing():
    return pose(parse(SWING), 0.0)


def _scene(mi, posed, spp: int, one_pass: bool = False):  # noqa: ANN001, ANN202
    settings = RenderSettings(spp=spp, resolution=(SIZE, SIZE), python_plugins=mi.variant() != "scalar_rgb")
    desc = translate(posed, settings)
    if one_pass:  # the alternative the renderer measured and does not use (renderfarm.frame.denoise)
        desc["integrator"] = {"type": "aov", "aovs": AOVS, "integrator": desc["integrator"]}
    return load(desc, mi)


def _two_pass(mi, posed, spp: int, seed: int) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    scene = _scene(mi, posed, spp)
    color = np.array(mi.render(scene, seed=seed, spp=spp))
    aux = np.array(mi.render(scene, integrator=mi.load_dict(aux_integrator()), seed=seed, spp=spp))
    return color, aux


def test_the_aux_pass_renders_albedo_and_shading_normal():
    assert aux_integrator() == {"type": "aov", "aovs": "albedo:albedo,nn:sh_normal"}


def test_one_pass_render_is_rgba_then_albedo_then_normal(mi, swing):
    image = np.array(mi.render(_scene(mi, swing, 8, one_pass=True), seed=3, spp=8))
    assert image.shape == (SIZE, SIZE, 10)
    plain = np.array(mi.render(_scene(mi, swing, 8), seed=3, spp=8))
    assert np.array_equal(image[..., :4], plain)  # the colour is the plain path render's, same seed
    ground = image[GROUND]
    assert ground[3] == 1.0
    # The lawn's matte diffuse colour, as the path tracer reads it (an sRGB-encoded value).
    assert np.allclose(ground[4:7], srgb_to_linear([0.2, 0.5, 0.2]), atol=1e-6)
    assert np.allclose(ground[7:10], [0.0, 0.0, 1.0], atol=1e-5)  # world-space normal of the floor
    assert np.all(image[0, 0] == 0.0)  # background: no alpha, no albedo, no normal


def test_aux_pass_matches_the_one_pass_aovs(mi, swing):
    color, aux = _two_pass(mi, swing, 8, seed=3)
    assert color.shape == (SIZE, SIZE, 4) and aux.shape == (SIZE, SIZE, 6)
    one_pass = np.array(mi.render(_scene(mi, swing, 8, one_pass=True), seed=3, spp=8))
    if mi.variant().startswith("llvm"):  # same seed, same sample positions: identical
        assert np.array_equal(aux, one_pass[..., 4:])
    else:  # scalar draws the pixel positions in another order: equal up to edge coverage
        assert np.mean(np.abs(aux - one_pass[..., 4:])) < 0.02


def _split(color: np.ndarray, aux: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (np.array(color, dtype=np.float32), *aux_layers(aux))


def test_aux_layers_are_zero_where_nothing_was_hit(mi, swing):
    color, aux = _two_pass(mi, swing, 8, seed=3)
    rgba, albedo, normal = _split(color, aux)
    assert albedo.shape == normal.shape == (SIZE, SIZE, 3)
    assert albedo.dtype == normal.dtype == np.float32
    assert np.all(rgba[0, 0] == 0) and np.all(albedo[0, 0] == 0) and np.all(normal[0, 0] == 0)
    assert np.allclose(albedo[GROUND], srgb_to_linear([0.2, 0.5, 0.2]), atol=1e-6)


def test_aux_layers_keep_edge_coverage_and_clip_the_albedo():
    aux = np.zeros((1, 2, 6), dtype=np.float32)
    aux[0, 0] = [0.15, 0.05, 0.3, 0.0, 0.0, 0.5]  # half-covered edge pixel
    aux[0, 1] = [1.3, 0.5, 0.5, 1.0, 0.0, 0.0]  # albedo over 1 (a specular lobe)
    albedo, normal = aux_layers(aux)
    assert np.allclose(albedo[0, 0], [0.15, 0.05, 0.3]) and np.allclose(albedo[0, 1], [1.0, 0.5, 0.5])
    assert np.allclose(normal[0, 0], [0.0, 0.0, 0.5])  # kept as rendered (OIDN takes any length)
    with pytest.raises(RenderError, match="albedo/normal render"):
        aux_layers(np.zeros((4, 4, 3)))


def test_the_phong_albedo_is_its_diffuse_colour(mi, tmp_path: Path):
    """boogaphong's albedo AOV is kd (not Mitsuba's default, the BSDF at normal incidence, which
    adds the specular lobe): a phong sphere filling the view shows kd in the albedo."""
    from renderfarm.scene.translate import RenderSettings

    path = tmp_path / "phong.bsdl3"
    path.write_text("using 3D;\ncamera { perspective { eye [0,0,6]; lookat [0,0,0]; up [0,1,0]; fov 10; } }\n"
                    "pointLight (1, [1,1,1]) { position [0, 0, 6]; }\n"
                    "sphere (1, [0,0,0]) { phong { diffuse [.3,.5,.2]; specular [1,1,1]; specpow 30; } }\n")
    scene = parse(path)
    desc = translate(pose(scene, 0.0), RenderSettings(spp=4, resolution=(8, 8),
                                                      python_plugins=mi.variant() != "scalar_rgb"))
    aux = np.array(mi.render(load(desc, mi), integrator=mi.load_dict(aux_integrator()), spp=4))
    assert np.allclose(aux[4, 4, :3], srgb_to_linear([0.3, 0.5, 0.2]), atol=1e-5)


def test_denoising_brings_a_noisy_render_closer_to_a_converged_one(mi, swing):
    color, aux = _two_pass(mi, swing, 512, seed=1)
    reference = _split(color, aux)[0][..., :3]
    with Denoiser() as denoiser:
        raws, denoised = [], []
        for seed in (11, 12):
            color, aux = _two_pass(mi, swing, 1, seed=seed)
            rgba, albedo, normal = _split(color, aux)
            raws.append(rgba[..., :3])
            denoised.append(denoiser.denoise(rgba[..., :3], albedo, normal))
    for raw, out in zip(raws, denoised):
        assert out.shape == (SIZE, SIZE, 3) and out.dtype == np.float32
        assert np.mean((out - reference) ** 2) < 0.5 * np.mean((raw - reference) ** 2)
    # two seeds of one frame are what consecutive frames are for static pixels: less flicker
    assert np.mean(np.abs(denoised[0] - denoised[1])) < 0.7 * np.mean(np.abs(raws[0] - raws[1]))


def test_denoiser_reuses_its_filter_and_rebuilds_it_for_a_new_size():
    rng = np.random.default_rng(0)

    def frame(h: int, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        albedo = np.full((h, w, 3), 0.5, dtype=np.float32)
        normal = np.zeros((h, w, 3), dtype=np.float32)
        normal[..., 2] = 1.0
        return (0.5 * albedo * rng.exponential(size=(h, w, 3))).astype(np.float32), albedo, normal

    denoiser = Denoiser()
    assert denoiser.filters_built == 0  # nothing is created before the first frame
    first = frame(32, 32)
    kept = first[0].copy()
    out1 = denoiser.denoise(*first)
    out2 = denoiser.denoise(*first)
    assert denoiser.filters_built == 1
    assert np.array_equal(out1, out2) and np.array_equal(first[0], kept)  # deterministic; input untouched
    assert out1 is not out2  # each result is the caller's own array
    denoiser.denoise(*frame(32, 32))
    assert denoiser.filters_built == 1
    assert denoiser.denoise(*frame(24, 40)).shape == (24, 40, 3)
    assert denoiser.filters_built == 2
    assert np.array_equal(denoiser.denoise(*first), out1)
    assert denoiser.filters_built == 3
    denoiser.close()
    assert np.array_equal(denoiser.denoise(*first), out1)  # usable again after close
    denoiser.close()


def test_denoiser_errors_are_render_errors(monkeypatch):
    z = np.zeros((8, 8, 3), dtype=np.float32)
    with pytest.raises(RenderError, match="must match"):
        Denoiser().denoise(z, z[:4], z)
    with pytest.raises(RenderError, match="quality"):
        Denoiser(quality="best")

    import pyoidn

    denoiser = Denoiser()
    denoiser.denoise(z + 0.5, z + 0.5, z)
    # Break the committed filter the way a bad binding would: OIDN reports it on execution.
    denoiser._filter.set_image("albedo", np.zeros((4, 4, 3), dtype=np.float32), pyoidn.OIDN_FORMAT_FLOAT3)
    with pytest.raises(RenderError, match="Open Image Denoise failed"):
        denoiser.denoise(z + 0.5, z + 0.5, z)
    assert denoiser.denoise(z + 0.5, z + 0.5, z).shape == (8, 8, 3)  # a fresh filter after a failure
    denoiser.close()

    monkeypatch.setitem(sys.modules, "pyoidn", None)  # as if it were not installed
    with pytest.raises(RenderError, match="pip install pyoidn"):
        Denoiser().denoise(z, z, z)


@pytest.mark.integration
def test_a_render_that_needs_pyoidn_fails_before_any_frame_renders(tmp_path: Path) -> None:
    """With pyoidn hidden (a module shadowing it that fails to import), `render-anim` asked to
    denoise exits 2 with the fix before rendering anything; without --denoise (the default
    preset does not denoise) and with --no-denoise it renders."""
    import subprocess

    shadow = tmp_path / "shadow"
    shadow.mkdir()
    (shadow / "pyoidn.py").write_text("raise ImportError('hidden by the test')\n")
    env = {**__import__("os").environ, "PYTHONPATH": f"{shadow}:{Path(__file__).resolve().parents[2]}"}
    out = tmp_path / "out"
    args = [sys.executable, "-m", "renderfarm.cli", str(SWING), "--frames", "0", "--resolution", "16x16",
            "--spp", "1", "--out", str(out), "--no-movie", "--quiet"]
    r = subprocess.run([*args, "--denoise"], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2 and "pip install pyoidn" in r.stderr and "Traceback" not in r.stderr
    assert not list(out.glob("*.exr"))
    for extra in ([], ["--no-denoise"]):
        r = subprocess.run([*args, *extra, "--force"], capture_output=True, text=True, env=env, timeout=300)
        assert r.returncode == 0, r.stderr
