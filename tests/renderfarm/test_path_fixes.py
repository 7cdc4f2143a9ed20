"""The path tracer's translation on real Mitsuba renders (16x16): colours outside [0, 1], unlit
spheres in ellipsoid sets, the load check a job makes before any frame is handed out, whitted
mirrors whose ray leaves the scene, and the sRGB reading of colours."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import bsdl
import materials
from bsdl.pose import pose
from renderfarm.errors import RenderError
from renderfarm.farm.job import InProcess, LocalWorkers, RenderJob, run_job
from renderfarm.frame.render import render_posed
from renderfarm.io.tonemap import to_srgb8
from renderfarm.scene import backend
from renderfarm.scene import translate as tr
from renderfarm.scene.translate import RenderSettings, background_radiance, check_frame, fallback_warnings

CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus"
SIZE = 16
CAMERA = ("camera { perspective { eye [0,-10,0]; lookat [0,0,0]; up [0,0,1]; resolution (16, 16); } "
          "background [.2,.2,.2]; }\n")
LIGHT = "pointLight (1, [1,1,1]) { position [0,-10,10]; }\n"


@pytest.fixture(scope="module")
def mi():
    return backend.activate(backend.choose("auto"))


def _settings(mi, **kw) -> RenderSettings:  # noqa: ANN001
    return RenderSettings(**{"spp": 4, "resolution": (SIZE, SIZE), "python_plugins": mi.variant() != "scalar_rgb",
                             **kw})


def _render(mi, path: Path, **kw) -> np.ndarray:  # noqa: ANN001
    """Frame 0 of the scene at `path`, path-traced: (H, W, 4), background composited."""
    return render_posed(pose(bsdl.parse(path), 0.0), _settings(mi, **kw), mi).image


# ------------------------------------------------------------------------------ colours above 1

OVER = ("using 3D;\n" + CAMERA + LIGHT
        + "define hot matte { diffuse [1,.5,3]; }\n"                                         # line 4
        + "sphere (1, [-2.5,0,0]) { hot; }\n"
        + "box ([-1,-1,-3],[1,1,-2]) { hot; }\n"                                             # the same, as a mesh
        + "sphere (1, [0,0,0]) { phong { diffuse [6.99,1,1]; specular [2,2,2]; specpow 5; } }\n"  # line 7
        + "sphere (1, [2.5,0,0]) { constant [3,3,3]; }\n"                                    # emission: kept
        + "polygon ([-4,-4,-3],[4,-4,-3],[4,4,-3],[-4,4,-3]) "
          "{ whitted { diffuse [2,2,2]; transparency .5; refractionIndex -1.5; } }\n")


def test_colours_above_one_render_clamped_and_are_said_once_per_material(mi, write_scene) -> None:
    path = write_scene(OVER)
    posed = pose(bsdl.parse(path), 0.0)
    warnings = fallback_warnings(posed)
    assert len(warnings) == 3, warnings  # matte (used twice), phong, whitted; not the constant
    assert any(w.startswith(f"{path}:4:") and "matte" in w and "diffuse [1, 0.5, 3] to [1, 0.5, 1]" in w
               for w in warnings)
    assert any(w.startswith(f"{path}:7:") and "phong" in w and "diffuse [6.99, 1, 1]" in w for w in warnings)
    assert any("whitted" in w and "diffuse [2, 2, 2] to [1, 1, 1], refractionIndex -1.5 to 1" in w for w in warnings)
    assert fallback_warnings(posed, integrator="whitted") == []  # the original's shading takes them as they are
    image = render_posed(posed, _settings(mi), mi).image
    assert np.all(np.isfinite(image))
    assert image[SIZE // 2, 13, :3].min() > 1.0  # the constant [3,3,3] is emission, not clamped


def test_a_job_says_each_clamp_once_for_all_its_frames(mi, write_scene, tmp_path: Path) -> None:
    path = write_scene(OVER)
    events: list[tuple[str, dict]] = []
    job = RenderJob.for_scene(bsdl.parse(path), RenderSettings(spp=1, resolution=(8, 8)), frames=[0.0, 1.0, 2.0],
                              out=tmp_path / "out", variant=backend.active_choice().variant, executor=InProcess(mi),
                              movie=None)
    report = run_job(job, lambda kind, data: events.append((kind, data)))
    assert len(report.farm.rendered) == 3 and not report.farm.failed
    said = [d["message"] for k, d in events if k == "warning" and d["source"] == "materials"]
    assert len(said) == len(set(said)) == 3


# ------------------------------------------------------------------------------ unlit spheres


def _row_of_spheres(count: int, texture: str, x: float = 0.0) -> str:
    """`count` spheres one behind the other along the view direction: the first fills the middle."""
    return "".join(f"sphere (1, [{x:g},{3 * i},0]) {{ {texture} }}\n" if texture else f"sphere (1, [{x:g},{3 * i},0]);\n"
                   for i in range(count))


@pytest.mark.parametrize("count", [3, 11])
@pytest.mark.parametrize("texture", ["constant [.9,.1,.1];", ""], ids=["constant", "no-material"])
def test_unlit_spheres_render_in_sets_of_three_and_of_many(mi, write_scene, count: int, texture: str) -> None:
    """Unlit spheres are one ellipsoid set with an emitter; three of them are split 2 + 1 (see
    translate), and each part needs an emitter of its own."""
    scene = "using 3D;\n" + CAMERA + LIGHT + _row_of_spheres(count, texture)
    image = _render(mi, write_scene(scene))
    expected = materials.srgb_to_linear([0.9, 0.1, 0.1] if texture else [0.2, 0.2, 0.2])
    assert np.allclose(image[SIZE // 2 - 1 : SIZE // 2 + 1, SIZE // 2 - 1 : SIZE // 2 + 1, :3], expected, atol=1e-6)
    assert image[SIZE // 2, SIZE // 2, 3] == 1.0  # a sphere, not the background


def test_equal_unlit_colours_in_two_groups_and_a_mesh_render(mi, write_scene) -> None:
    """A constant equal to the background gives two material groups with equal emitters (and
    the constant group has a mesh and a sphere set): each shape gets its own emitter."""
    scene = ("using 3D;\n" + CAMERA + LIGHT + _row_of_spheres(3, "constant [.2,.2,.2];", x=-2.5)
             + _row_of_spheres(4, "", x=2.5) + "box ([-1,-1,-3],[1,1,-2]) { constant [.2,.2,.2]; }\n")
    assert np.all(np.isfinite(_render(mi, write_scene(scene))))


# ------------------------------------------------------------------------------ the job's load check


@pytest.fixture
def refused(monkeypatch: pytest.MonkeyPatch):
    """Materials that Mitsuba refuses (a reflectance of 2): built-in or a Python plugin's."""

    def use(kind: str) -> None:
        bsdf = ({"type": "diffuse", "reflectance": {"type": "rgb", "value": [2.0, 0.0, 0.0]}} if kind == "builtin"
                else {"type": "boogaphong", "kd": {"type": "rgb", "value": [2.0, 0.0, 0.0]},
                      "ks": {"type": "rgb", "value": [1.0, 1.0, 1.0]}, "n": 5.0})
        monkeypatch.setattr(materials, "bsdf_for", lambda *args, **kw: dict(bsdf))

    return use


@pytest.mark.parametrize("kind", ["builtin", "python"])
@pytest.mark.parametrize("shape", ["sphere (1, [0,0,0]) { matte { diffuse [1,0,0]; } }",
                                   "box ([-1,-1,-1],[1,1,1]) { matte { diffuse [1,0,0]; } }"], ids=["sphere", "mesh"])
def test_a_frame_mitsuba_refuses_fails_the_job_once_before_any_frame(mi, write_scene, refused, tmp_path: Path,
                                                                    kind: str, shape: str) -> None:
    path = write_scene("using 3D;\n" + CAMERA + LIGHT + shape + "\n")
    refused(kind)
    job = RenderJob.for_scene(bsdl.parse(path), RenderSettings(spp=1), frames=[0.0, 1.0], out=tmp_path / "out",
                              variant=backend.active_choice().variant, executor=InProcess(mi), movie=None)
    with pytest.raises(RenderError) as caught:
        run_job(job)
    text = str(caught.value)
    assert text.startswith(f"{path}: frame 0 cannot be path-traced: {path}:4:")  # the material's line
    assert "matte: Mitsuba refuses" in text and "Invalid RGB reflectance value [2, 0, 0]" in text
    assert "Traceback" not in text and 'File "' not in text and "\n" not in text
    assert not list((tmp_path / "out").glob("*.exr"))


@pytest.mark.integration
def test_the_check_fails_a_local_job_before_its_workers_get_a_frame(mi, write_scene, refused, tmp_path: Path) -> None:
    path = write_scene("using 3D;\n" + CAMERA + LIGHT + "sphere (1, [0,0,0]) { matte { diffuse [1,0,0]; } }\n")
    refused("builtin")
    job = RenderJob.for_scene(bsdl.parse(path), RenderSettings(spp=1), frames=[0.0, 1.0, 2.0], out=tmp_path / "out",
                              executor=LocalWorkers(workers=1), movie=None)
    with pytest.raises(RenderError, match="Invalid RGB reflectance"):
        run_job(job)
    assert not list((tmp_path / "out").glob("*.exr"))


def test_the_check_runs_once_per_job(mi, write_scene, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    calls: list[float] = []
    real = tr.check_frame
    monkeypatch.setattr(tr, "check_frame", lambda posed, *a: (calls.append(posed.frame), real(posed, *a))[1])
    path = write_scene("using 3D;\n" + CAMERA + LIGHT + "sphere (1, [0,0,0]) { matte { diffuse [1,0,0]; } }\n")
    job = RenderJob.for_scene(bsdl.parse(path), RenderSettings(spp=1, resolution=(8, 8)), frames=[2.0, 0.0, 1.0],
                              out=tmp_path / "out", variant=backend.active_choice().variant, executor=InProcess(mi),
                              movie=None)
    assert len(run_job(job).farm.rendered) == 3
    assert calls == [2.0]  # the job's first frame, once


@pytest.mark.skipif(not CORPUS.is_dir(), reason="corpus not available")
@pytest.mark.parametrize("scene", ["animation/swing.bsdl3", "bike/bike.bsdl3", "city/building_simple.bsdl3"])
def test_the_check_passes_corpus_scenes_and_costs_little(mi, scene: str) -> None:
    parsed = bsdl.parse(CORPUS / scene)
    posed = pose(parsed, 0.0)
    check_frame(posed, _settings(mi), mi)  # the first one registers the plugins
    started = time.perf_counter()
    check_frame(posed, _settings(mi), mi)
    assert time.perf_counter() - started < 2.0  # stand-in meshes: nothing is tessellated (measured: < 0.05 s)


# ------------------------------------------------------------------------------ mirror misses

FLOOR = "polygon ([-3,-3,0],[3,-3,0],[3,3,0],[-3,3,0]) { %s }\n"
VIEW = ("camera { perspective { eye [0,-4,2]; lookat [0,0,0]; up [0,0,1]; resolution (16, 16); } "
        "background [0,0,0]; }\npointLight (1, [1,1,1]) { position [0,-1,1.5]; }\n")
SKY = "polygon ([-300,-300,2.5],[-300,300,2.5],[300,300,2.5],[300,-300,2.5]) { constant [0,0,1]; }\n"


@pytest.mark.parametrize("kind", ["reflectivity .9;", "transparency .9; refractionIndex 1;"])
def test_a_whitted_ray_that_leaves_the_scene_keeps_the_full_diffuse_term(mi, write_scene, kind: str) -> None:
    """BOOGA: a mirror (or refraction) ray that misses adds nothing and leaves the diffuse term
    undimmed, so such a floor looks like a matte one; where the ray hits (a blue sky above the
    mirror), it is 0.1 diffuse + 0.9 what it sees."""
    matte = _render(mi, write_scene("using 3D;\n" + VIEW + FLOOR % "matte { diffuse [.6,.6,.6]; }", "matte.bsdl3"),
                    spp=64)
    whitted = f"whitted {{ diffuse [.6,.6,.6]; {kind} }}"
    alone = _render(mi, write_scene("using 3D;\n" + VIEW + FLOOR % whitted, "alone.bsdl3"), spp=64)
    floor = matte[..., 3] == 1.0
    assert floor.sum() > 60
    ratio = alone[floor, :3].mean() / matte[floor, :3].mean()
    assert ratio == pytest.approx(1.0, abs=0.03)  # was 0.1 before the miss rule
    if "reflectivity" in kind:
        # The sky moves the scene's centre, to which the light is calibrated: compare like with like.
        matte = _render(mi, write_scene("using 3D;\n" + VIEW + FLOOR % "matte { diffuse [.6,.6,.6]; }" + SKY,
                                        "matte_sky.bsdl3"), spp=64)
        sky = _render(mi, write_scene("using 3D;\n" + VIEW + FLOOR % whitted + SKY, "sky.bsdl3"), spp=64)
        red = sky[floor, 0].mean() / matte[floor, 0].mean()
        assert red == pytest.approx(0.1, abs=0.02)  # the diffuse part dimmed by (1 - r) where the mirror sees
        assert sky[floor, 2].mean() == pytest.approx(0.9 + 0.1 * matte[floor, 2].mean(), abs=0.03)


# ------------------------------------------------------------------------------ colours as sRGB values


def test_the_path_tracer_reads_colours_as_srgb_values(mi, write_scene) -> None:
    """A constant colour and the background show their BSDL values in the sRGB-encoded display
    (what the original's 8-bit pictures held); lights' colours are decoded, luminances are not."""
    path = write_scene("using 3D;\ncamera { perspective { eye [0,-10,0]; lookat [0,0,0]; up [0,0,1]; "
                       "resolution (16, 16); } background [.25,.5,.75]; }\n"
                       "pointLight (2, [.5,.5,.5]) { position [0,-10,10]; }\n"
                       "sphere (2, [0,0,0]) { constant [.5,.3,.9]; }\n")
    posed = pose(bsdl.parse(path), 0.0)
    shown = to_srgb8(render_posed(posed, _settings(mi), mi).image[..., :3]).astype(int)
    assert np.abs(shown[SIZE // 2, SIZE // 2] - np.round(np.array([0.5, 0.3, 0.9]) * 255)).max() <= 1
    assert np.abs(shown[0, 0] - np.round(np.array([0.25, 0.5, 0.75]) * 255)).max() <= 1
    desc = tr.translate(posed, _settings(mi))
    light = next(v for k, v in desc.items() if k.startswith("light_"))
    r0 = np.linalg.norm(posed.lights[0].position)  # the distance to the scene's centre (the sphere)
    assert light["intensity"]["value"] == pytest.approx([np.pi * r0 * r0 * 2 * 0.21404114] * 3, rel=1e-6)
    whitted = _settings(mi, integrator="whitted")
    assert background_radiance(posed, whitted) == [0.25, 0.5, 0.75]  # the original's shading: as written
    assert background_radiance(posed, _settings(mi)) == pytest.approx(materials.srgb_to_linear([0.25, 0.5, 0.75]))


def test_a_small_sphere_far_from_the_eye_is_tessellated(write_scene) -> None:
    # Mitsuba's float32 ellipsoids lose such a sphere's surface (translate.FAR_SPHERE_RATIO).
    path = write_scene("""using 3D;
camera { perspective { eye [0, 0, 50]; lookat [0, 0, 0]; up [0, 1, 0]; fov 2; resolution (16, 16); } }
pointLight (1, [1,1,1]) { position [0, 0, 100]; }
sphere (.2, [0,0,0]) { matte { diffuse [1,1,1]; } }
sphere (10, [0,0,-30]) { matte { diffuse [1,1,1]; } }
""")
    desc = tr.translate(pose(bsdl.parse(path), 0.0), RenderSettings())
    shapes = [v for v in desc.values() if isinstance(v, dict) and v.get("type") in ("ellipsoids", "render_anim_mesh")]
    kinds = sorted(v["type"] for v in shapes)
    assert kinds == ["ellipsoids", "render_anim_mesh"]  # the near, large one stays analytic
    (ellipsoids,) = [v for v in shapes if v["type"] == "ellipsoids"]
    assert np.allclose(ellipsoids["scales"], 10.0)


def test_the_scenery_memo_follows_the_eye_where_it_decides_a_spheres_shape(write_scene) -> None:
    # The camera backs away over static scenery: the sphere turns from ellipsoid to mesh, and the
    # memo must not hand the first frame's choice to the second (a re-render must equal the run).
    path = write_scene("""using 3D;
move { action (0, 10) { direction ([0,0,100], "id", 0, 1, 0); }
  camera { perspective { eye [0, 0, 5]; lookat [0, 0, 0]; up [0, 1, 0]; fov 30; resolution (16, 16); } } }
pointLight (1, [1,1,1]) { position [0, 0, 100]; }
sphere (1, [0,0,0]) { matte { diffuse [1,1,1]; } }
""")
    scene = bsdl.parse(path)
    kinds = lambda desc: sorted(v["type"] for v in desc.values()  # noqa: E731
                                if isinstance(v, dict) and v.get("type") in ("ellipsoids", "render_anim_mesh"))
    memo, cache = tr.TranslationMemo(), {}
    near = tr.translate(pose(scene, 0.0, cache=cache), RenderSettings(), memo)
    far = tr.translate(pose(scene, 10.0, cache=cache), RenderSettings(), memo)
    assert kinds(near) == ["ellipsoids"]
    assert kinds(far) == kinds(tr.translate(pose(scene, 10.0), RenderSettings())) == ["render_anim_mesh"]
