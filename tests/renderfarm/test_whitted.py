"""The whitted integrator's rules (booga-shading.md §6-§8), each on a small scene rendered for
real: mirrors that see nothing keep their diffuse term, untextured objects are black in a mirror,
matte surfaces take no shadows while whitted ones do, colours above 1 render, point lights have
no falloff, light spheres are drawn, and a frame is the same whenever it is rendered."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import bsdl
from bsdl.pose import pose
from renderfarm.frame.render import render_posed
from renderfarm.io.exr import read_exr
from renderfarm.scene.translate import RenderSettings

CAMERA = """using 3D;
camera { perspective { eye [0, 0, 10]; lookat [0, 0, 0]; up [0, 1, 0]; fov 60; resolution (32, 32); }
         background [.5, .5, .5]; }
"""


@pytest.fixture(scope="module")
def mi(jit_mi):  # noqa: ANN001, ANN201 - the module's name for it
    return jit_mi


def _render(mi, tmp_path: Path, body: str, *, spp: int = 1, seed: int = 0, frame: float = 0.0,  # noqa: ANN001
            motion_blur: int = 1, compat: str | None = "booga", camera: str = CAMERA) -> np.ndarray:
    path = tmp_path / "scene.bsdl3"
    path.write_text(camera + body)
    scene = bsdl.parse(path)
    settings = RenderSettings(spp=spp, seed=seed, integrator="whitted", compat=compat)
    posed = pose(scene, frame, compat=compat)
    return render_posed(posed, settings, mi, motion_blur=motion_blur,
                        pose_at=lambda t: pose(scene, t, compat=compat)).image


FLOOR = "polygon ([-20,-20,0], [20,-20,0], [20,20,0], [-20,20,0]) {{ {material} }}\n"
OVERHEAD = "pointLight (1, [1,1,1]) { position [0, 0, 1000]; radius .001; }\n"


def test_a_mirror_that_sees_nothing_keeps_its_full_diffuse_term(mi, tmp_path: Path) -> None:  # noqa: ANN001
    # The bike's floor: its reflection rays leave the scene, add nothing and do not dim the diffuse.
    image = _render(mi, tmp_path, OVERHEAD + FLOOR.format(material="whitted { diffuse [1,1,1]; reflectivity .9; }"))
    centre = image[16, 16, :3]
    assert np.all(centre > 0.99), centre  # cos ~ 1 at the centre: white, not 0.1 x white


def test_an_untextured_object_is_black_in_a_mirror(mi, tmp_path: Path) -> None:  # noqa: ANN001
    # A big untextured box over the whole view behind the camera... seen only in the mirror.
    body = (OVERHEAD + FLOOR.format(material="whitted { diffuse [1,1,1]; reflectivity .9; }")
            + "box ([-50,-50,11], [50,50,12]);\n")
    image = _render(mi, tmp_path, body)
    # The reflection hits the untextured box: 0.1 x diffuse x cos + 0.9 x black. The box also
    # shadows the floor (whitted casts shadow rays), so the diffuse part is 0 there.
    assert np.all(image[16, 16, :3] < 0.02), image[16, 16]


def test_matte_takes_no_shadows_and_whitted_does(mi, tmp_path: Path) -> None:  # noqa: ANN001
    # Lit from 45 degrees, the sphere's shadow falls left of it, where the camera (straight above)
    # sees the floor at x ~ -4.3 (column 4, 0.36 units a pixel).
    light = "pointLight (1, [1,1,1]) { position [1000, 0, 1000]; radius .001; }\n"
    blocker = "sphere (2, [0, 0, 3]) { constant [0, 0, 1]; }\n"
    matte = _render(mi, tmp_path, light + blocker + FLOOR.format(material="matte { diffuse [1,1,1]; }"))
    whitted = _render(mi, tmp_path, light + blocker + FLOOR.format(material="whitted { diffuse [1,1,1]; }"))
    assert matte[16, 4, 0] == pytest.approx(np.cos(np.pi / 4), abs=3e-3)  # lit as if nothing stood in the way
    assert whitted[16, 4, 0] == 0.0  # shadowed
    assert whitted[16, 28, 0] == pytest.approx(matte[16, 28, 0])  # and alike where the light is free


def test_point_lights_have_no_falloff(mi, tmp_path: Path) -> None:  # noqa: ANN001
    # Facing the camera, lit straight on: a near light and a light 100 times farther light the
    # plane alike (colour x luminance x cos, §6).
    plane = "polygon ([-20,-20,0], [20,-20,0], [20,20,0], [-20,20,0]) { matte { diffuse [.5,.5,.5]; } }\n"
    near = _render(mi, tmp_path, "pointLight (1, [1,1,1]) { position [0, 0, 5]; radius .001; }\n" + plane)
    far = _render(mi, tmp_path, "pointLight (1, [1,1,1]) { position [0, 0, 500]; radius .001; }\n" + plane)
    # Row 15, column 16 looks half a pixel off the axis both ways (BOOGA's ray offset, §2.3): 0.18
    # units at the plane, so cos is 0.9987 from the near light and 1 - 1e-7 from the far one.
    assert near[15, 16, 0] == pytest.approx(0.5 * 0.99870, abs=2e-4)
    assert far[15, 16, 0] == pytest.approx(0.5, abs=2e-5)


def test_colours_above_one_render_unclamped(mi, tmp_path: Path) -> None:  # noqa: ANN001
    # A held-out solar system: matte { diffuse [1,.5,3]; } (the path tracer clamps; BOOGA does not).
    body = "pointLight (1, [1,1,1]) { position [0, 0, 1000]; radius .001; }\n" \
           "sphere (3, [0,0,0]) { matte { diffuse [1,.5,3]; } }\n"
    image = _render(mi, tmp_path, body)
    assert image[15, 16, 2] == pytest.approx(3.0, rel=2e-3)  # the output clamps, the frame keeps it


def test_the_light_sphere_is_drawn_white(mi, tmp_path: Path) -> None:  # noqa: ANN001
    body = "pointLight (1, [1,0,0]) { position [0, 0, 0]; radius 2; }\n"
    image = _render(mi, tmp_path, body)
    assert np.all(image[16, 16, :3] == 1.0)  # white whatever the light's colour (§6.2)
    assert np.all(image[0, 0, :3] == np.float32(0.5))  # the background where nothing is hit


def test_a_frame_is_the_same_whenever_it_is_rendered(mi, tmp_path: Path) -> None:  # noqa: ANN001
    body = OVERHEAD + "sphere (3, [0,0,0]) { phong { diffuse [.5,.2,.2]; specular [1,1,1]; specpow 10; } }\n"
    a = _render(mi, tmp_path, body, spp=4, seed=7)
    b = _render(mi, tmp_path, body, spp=4, seed=7)
    c = _render(mi, tmp_path, body, spp=4, seed=8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)  # the jitter follows the seed
    one = _render(mi, tmp_path, body, spp=1)
    assert np.abs(one - a).mean() < 0.02  # the same picture, antialiased


def test_motion_blur_averages_time_samples(mi, tmp_path: Path) -> None:  # noqa: ANN001
    # 2 units a frame (5.6 pixels): across the half-frame shutter the sphere sweeps 2.8 pixels.
    body = OVERHEAD + """move { action (0, 10) { direction ([20,0,0], "id", 0, 1, 0); }
                                sphere (2, [0,0,0]) { constant [1,0,0]; } }\n"""
    sharp = _render(mi, tmp_path, body, spp=4, frame=1)
    blurred = _render(mi, tmp_path, body, spp=4, frame=1, motion_blur=4)
    touched = lambda image: np.count_nonzero(image[..., 0] > 0.51)  # noqa: E731 - any red at all
    assert touched(blurred) > touched(sharp) + 10
    assert np.count_nonzero(blurred[..., 0] == 1.0) < np.count_nonzero(sharp[..., 0] == 1.0)


@pytest.mark.integration
def test_compat_booga_renders_with_the_whitted_integrator_and_the_originals_view(tmp_path: Path) -> None:
    scene = tmp_path / "scene.bsdl3"
    scene.write_text(CAMERA + OVERHEAD + "sphere (3, [0,0,0]) { matte { diffuse [.2,.6,.2]; } }\n")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "renderfarm.cli", "render", str(scene), "--frames", "0", "--compat", "booga",
           "--spp", "1", "--out", str(out), "--no-movie", "--quiet", "--workers", "1"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    (exr,) = out.glob("*.exr")
    image, meta = read_exr(exr)
    assert meta["integrator"] == "whitted" and meta["view"] == "booga"
    # matte without shadows, no falloff: kd x cos near the centre (cos ~ 1 there)
    assert image[15, 16, 1] == pytest.approx(0.6, abs=3e-3)
    path_cmd = [*cmd[:cmd.index("--spp")], "--integrator", "path", "--spp", "4", "--out", str(tmp_path / "p"),
                "--no-movie", "--quiet", "--workers", "1"]
    path = subprocess.run(path_cmd, capture_output=True, text=True, timeout=300)
    assert path.returncode == 0, path.stderr
    (exr,) = (tmp_path / "p").glob("*.exr")
    assert read_exr(exr)[1]["integrator"] == "path"


def test_the_next_frame_compiles_no_kernel(mi, tmp_path: Path) -> None:  # noqa: ANN001
    # Camera, lights and the seed enter the kernels as opaque values: when camera, light and
    # objects move, the next frame reuses every kernel the first compiled (a worker compiles once
    # per scene). Half a frame apart, the two take the same branches (which rays spawn).
    import drjit as dr

    mover = 'move { action (0, 10) { direction ([4,0,0], "id", 0, 1, 0); } %s }\n'
    camera = CAMERA.replace("camera {", "") .replace("using 3D;", "")
    body = (mover % ("camera {" + camera)
            + mover % "pointLight (1, [1,1,1]) { position [0, 0, 100]; radius .001; }"
            + mover % "sphere (2, [0,0,0]) { whitted { diffuse [1,0,0]; reflectivity .5; } }"
            + FLOOR.format(material="whitted { diffuse [1,1,1]; }").replace(",0]", ",-3]"))
    _render(mi, tmp_path, body, spp=2, frame=1, compat=None, camera="using 3D;\n")
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()  # empties it
        _render(mi, tmp_path, body, spp=2, frame=1.5, compat=None, camera="using 3D;\n", seed=12345)
        kernels = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert kernels
    compiled = [k for k in kernels if not k.get("cache_hit") and not k.get("cache_disk")]
    assert not compiled, f"{len(compiled)} of {len(kernels)} kernels compiled again"


def test_a_static_scene_keeps_its_geometry_and_renders_as_afresh(mi, tmp_path: Path) -> None:  # noqa: ANN001
    # Only the camera moves: the next frame reuses the Mitsuba scene (its BVH) and still gives
    # exactly what a fresh render of that frame gives; a moving object builds it anew.
    from renderfarm.frame.whitted import GeometryMemo
    from renderfarm.scene.translate import TranslationMemo

    mover = 'move { action (0, 10) { direction ([4,0,0], "id", 0, 1, 0); } %s }\n'
    camera = "using 3D;\n" + mover % CAMERA.replace("using 3D;", "")
    path = tmp_path / "scene.bsdl3"
    path.write_text(camera + OVERHEAD + "sphere (3, [0,0,0]) { whitted { diffuse [1,0,0]; reflectivity .5; } }\n"
                    + FLOOR.format(material="whitted { diffuse [1,1,1]; }").replace(",0]", ",-3]"))
    scene = bsdl.parse(path)
    settings = RenderSettings(spp=2, integrator="whitted")
    memo, cache = TranslationMemo(), {}
    images = [render_posed(pose(scene, f, cache=cache), settings, mi, memo=memo).image for f in (1.0, 4.0)]
    assert not np.array_equal(images[0], images[1])  # the camera moved
    assert np.array_equal(images[1], render_posed(pose(scene, 4.0), settings, mi).image)
    geometry = memo.integrator_state["whitted"]
    assert isinstance(geometry, GeometryMemo)
    first = geometry.geometry(pose(scene, 5.0, cache=cache), settings, mi)
    assert geometry.geometry(pose(scene, 6.0, cache=cache), settings, mi).mitsuba is first.mitsuba


@pytest.mark.parametrize("integrator", ["whitted", "path"])
def test_a_polygonmappers_image_lies_as_the_original_maps_it(mi, tmp_path: Path, integrator: str) -> None:  # noqa: ANN001
    # §7.7 on a plane facing +z: s = N x X = +y, t = N x s = -x, so u runs up the picture (image
    # columns) and v to the left (image rows, row 0 the file's bottom row). A 2x2 image, file
    # rows top to bottom [red, green], [blue, white], over the square x in [-1, 0], y in [0, 1].
    (tmp_path / "quad.ppm").write_bytes(b"P6\n2 2\n255\n" + bytes([255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255]))
    camera = """using 3D;
camera { perspective { eye [-.5, .5, 10]; lookat [-.5, .5, 0]; up [0, 1, 0]; fov 5.7248; resolution (32, 32); }
         background [0, 0, 0]; }
pointLight (1, [1,1,1]) { position [-.5, .5, 1000]; radius .001; }
"""
    body = ('polygon ([-1,0,0], [0,0,0], [0,1,0], [-1,1,0]) { polygonmapper ("quad.ppm", 1, 1, 0, [0, 0]) '
            '{ ambient [0,0,0]; } }\n')
    path = tmp_path / "scene.bsdl3"
    path.write_text(camera + body)
    scene = bsdl.parse(path)
    settings = RenderSettings(spp=1 if integrator == "whitted" else 16, integrator=integrator)
    image = render_posed(pose(scene, 0.0), settings, mi).image[..., :3]
    # (row, column) of the texel centres: world (-0.25, 0.25) is u = v = 0.25: the bottom row's
    # first texel (blue); (-0.75, 0.25): the top row's first (red); (-0.25, 0.75): bottom, second (white).
    for (row, col), colour in (((24, 24), (0, 0, 1)), ((24, 8), (1, 0, 0)), ((8, 24), (1, 1, 1)), ((8, 8), (0, 1, 0))):
        got = image[row, col]
        assert (got > 0.5).tolist() == [c > 0.5 for c in colour], (integrator, row, col, got)
