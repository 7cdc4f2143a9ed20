"""Shader programs in the path tracer (README "Shader programs in the path tracer"): real Mitsuba
renders (32x32, few spp) through the project's normal path, in llvm and in scalar_rgb. A lit
program is the albedo of a diffuse BSDF, an unlit one an unlit emitter, trace() a mask."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import bsdl
import materials
from bsdl.pose import pose
from materials.bsl import BSLError, BSLLimitError
from renderfarm.frame.render import render_posed
from renderfarm.scene import backend
from renderfarm.scene.translate import RenderSettings, fallback_warnings

CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus" / "shader"
SIZE = 32
CAMERA = ("camera { perspective { eye [0,-10,0]; lookat [0,0,0]; up [0,0,1]; resolution (32, 32); fov(20); } "
          "background [.2,.2,.2]; }\n")


@pytest.fixture(scope="module", params=["llvm", "scalar_rgb"])
def mi(request):
    """mitsuba in the backend's llvm variant, then in scalar_rgb (the variant set back afterwards:
    the backend allows one per process, and later tests expect its)."""
    choice = backend.choose("auto")
    mitsuba = backend.activate(choice)
    if request.param == "llvm":
        if not choice.variant.startswith("llvm"):
            pytest.skip("no llvm variant here")
        yield mitsuba
        return
    previous = mitsuba.variant()
    mitsuba.set_variant("scalar_rgb")
    try:
        yield mitsuba
    finally:
        mitsuba.set_variant(previous)


def _render(mi, path: Path, spp: int = 4) -> np.ndarray:  # noqa: ANN001
    settings = RenderSettings(spp=spp, resolution=(SIZE, SIZE), python_plugins=mi.variant() != "scalar_rgb")
    return render_posed(pose(bsdl.parse(path), 0.0), settings, mi).image[..., :3]


def _scene(tmp_path: Path, body: str, programs: dict[str, str]) -> Path:
    for name, text in programs.items():
        (tmp_path / name).write_text(text)
    path = tmp_path / "scene.bsdl3"
    path.write_text("using 3D;\n" + CAMERA + body)
    return path


BACKGROUND = 0.2 ** 2.2  # about: the sRGB decoding of .2 (0.0331)


def _is_background(pixel: np.ndarray) -> bool:
    return bool(np.allclose(pixel, materials.srgb_to_linear(np.array([0.2, 0.2, 0.2])), atol=1e-3))


def test_marble_sphere_is_bluish_white_not_grey(mi) -> None:
    image = _render(mi, CORPUS / "marbleSphere.bsdl3")
    sphere = image[8:24, 8:24].reshape(-1, 3)
    lit = sphere[sphere.sum(axis=1) > 0.3]
    assert len(lit) > 20
    mean = lit.mean(axis=0)
    assert mean[2] > mean[1] > mean[0] * 1.3, mean  # c1 = [.6,.8,.9]: blue above green above red
    assert not np.allclose(sphere, sphere[0], atol=1e-3)  # veined, not flat


def test_rgb_cube_shows_its_texture_positions_unlit(mi) -> None:
    image = _render(mi, CORPUS / "rgbCube.bsdl3")
    cube = image[6:26, 6:26].reshape(-1, 3)
    cube = cube[~np.all(np.isclose(cube, image[0, 0], atol=1e-3), axis=1)]
    # Col = TPos: the channels vary independently across the faces (reds, greens, blues, whites)
    assert cube[:, 0].max() > 1.0 and cube[:, 1].max() > 1.0 and cube[:, 2].max() > 1.0
    assert cube[:, 0].min() < 0.3 and cube[:, 1].min() < 0.3 and cube[:, 2].min() < 0.3
    assert not np.allclose(cube, 0.5 ** 2.2, atol=0.05)


def test_planet_has_sea_land_and_clouds(mi) -> None:
    image = _render(mi, CORPUS / "planet.bsdl3")
    planet = image[6:26, 6:26].reshape(-1, 3)
    planet = planet[planet.sum(axis=1) > 0.15]
    blue = planet[:, 2] > planet[:, 0] * 1.5
    assert blue.mean() > 0.2  # the sea, under clouds that mix over the previous texture's colour
    assert (planet.max(axis=1) - planet.min(axis=1) < 0.1).any()  # grey-white clouds


FLAT = "surface flat() { Col = [.5,.5,.5]; }\n"
LIT = "surface lit() { Col = diffuse([.5,.5,.5]) + specular([1,1,1], 5); }\n"


def test_an_unlit_program_is_not_darkened_by_the_lights(mi, tmp_path) -> None:
    # The light grazes the sphere from behind: a lit program is dark on the camera's side, an
    # unlit one keeps its flat colour everywhere.
    path = _scene(tmp_path, "pointLight (1, [1,1,1]) { position [0,10,0]; }\n"
                  'sphere (1, [-1.2,0,0]) { shader("flat.bsl"); }\nsphere (1, [1.2,0,0]) { shader("lit.bsl"); }\n',
                  {"flat.bsl": FLAT, "lit.bsl": LIT})
    posed = pose(bsdl.parse(path), 0.0)
    assert fallback_warnings(posed) == []
    image = _render(mi, path)
    flat, lit = image[16, 9], image[16, 23]
    assert np.allclose(flat, materials.srgb_to_linear(np.array([0.5, 0.5, 0.5])), atol=1e-3), flat
    assert lit.max() < 0.02, lit  # no light reaches the side the camera sees; no highlight of its own


def test_a_lit_program_is_lit_by_the_path_tracer(mi, tmp_path) -> None:
    path = _scene(tmp_path, "pointLight (1, [1,1,1]) { position [0,-10,0]; }\n"
                  'sphere (1, [0,0,0]) { shader("lit.bsl"); }\n', {"lit.bsl": LIT})
    shaded = _render(mi, path)
    matte = _render(mi, _scene(tmp_path, "pointLight (1, [1,1,1]) { position [0,-10,0]; }\n"
                               "sphere (1, [0,0,0]) { matte { diffuse [.5,.5,.5]; } }\n", {}))
    # The albedo is diffuse([.5,.5,.5]) under the stand-in light, .5: the program renders as that
    # matte does (its highlight left to the path tracer: none).
    assert shaded[16, 16].max() > 0.1
    assert np.allclose(shaded[8:24, 8:24], matte[8:24, 8:24], atol=0.02)


HOLE = "surface hole() { if (getx(OPos) > 0) Col = trace(WPos, RDir); else Col = [1,0,0]; }\n"
TINT = "surface tint() { Col = .5 * trace(WPos, RDir) + [0,0,.5]; }\n"


def test_a_tracing_program_shows_what_is_behind_it(mi, tmp_path) -> None:
    path = _scene(tmp_path, "pointLight (1, [1,1,1]) { position [0,-10,0]; }\n"
                  'polygon ([-2,0,-2],[2,0,-2],[2,0,2],[-2,0,2]) { shader("hole.bsl"); }\n'
                  'box ([-3,3,-3],[3,4,3]) { constant [0,1,0]; }\n', {"hole.bsl": HOLE})
    image = _render(mi, path)
    assert np.allclose(image[16, 8], [1, 0, 0], atol=1e-3), image[16, 8]  # x < 0: unlit red
    assert np.allclose(image[16, 24], [0, 1, 0], atol=1e-3), image[16, 24]  # x > 0: the green box behind


def test_a_half_transparent_program_blends_over_what_is_behind(mi, tmp_path) -> None:
    path = _scene(tmp_path, 'polygon ([-2,0,-2],[2,0,-2],[2,0,2],[-2,0,2]) { shader("tint.bsl"); }\n'
                  'box ([-3,3,-3],[3,4,3]) { constant [0,1,0]; }\n'
                  'box ([-3,-1,2.5],[3,-.5,3]) { constant [1,1,1]; }\n', {"tint.bsl": TINT})
    block = _render(mi, path, spp=8)[11:21, 11:21]
    blue = materials.srgb_to_linear(np.array([0.5]))[0]
    # t = .5: emission [0,0,.5] (decoded) plus half of the green constant behind; `mask` passes a
    # sample through with probability 1 - opacity, so the half is a mean over samples.
    assert np.allclose(block[..., 2], blue, atol=1e-3) and np.all(block[..., 0] == 0.0)
    assert abs(block[..., 1].mean() - 0.5) < 0.06, block[..., 1].mean()


def test_program_errors_name_the_bsl_position(mi, tmp_path) -> None:
    path = _scene(tmp_path, 'sphere (1, [0,0,0]) { shader("bad.bsl"); }\n',
                  {"bad.bsl": "surface bad() {\n  Col = [1,0,0] +;\n}\n"})
    posed = pose(bsdl.parse(path), 0.0)
    with pytest.raises(BSLError) as caught:
        _render(mi, path)
    assert f"{tmp_path / 'bad.bsl'}:2:" in caught.value.format()
    assert fallback_warnings(posed) == []  # not a warning: the render stops with the error
    loop = _scene(tmp_path, 'sphere (1, [0,0,0]) { shader("loop.bsl"); }\n',
                  {"loop.bsl": "surface loop() {\n  real i;\n  i = 0;\n  while (i < getx(OPos)) i = i + 1;\n"
                               "  Col = [i, 0, 0];\n}\n"})
    with pytest.raises(BSLLimitError, match="path tracer"):
        _render(mi, loop)


def test_program_warnings_are_reported(tmp_path) -> None:
    path = _scene(tmp_path, 'sphere (1, [0,0,0]) { shader("odd.bsl"); }\n',
                  {"odd.bsl": "surface odd() {\n  Col = [1,0,0] * nothing;\n}\n"})
    warnings = fallback_warnings(pose(bsdl.parse(path), 0.0))
    assert len(warnings) == 1 and "nothing" in warnings[0] and f"{tmp_path / 'odd.bsl'}:2:" in warnings[0]
