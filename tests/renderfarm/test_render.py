"""Real Mitsuba renders at tiny sizes: every corpus scene renders, EXRs carry their provenance,
and silhouettes land where BOOGA's camera model puts the posed shapes."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bsdl.errors import BSDLError
from bsdl.parser import parse
from bsdl.pose import pose
from materials import srgb_to_linear
from renderfarm.farm.frames import frame_filename
from renderfarm.frame.render import frame_seed, render_frame
from renderfarm.io.exr import read_exr
from renderfarm.scene import backend
from renderfarm.scene.translate import RenderSettings

CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus"
SIZE = 40


def _corpus_scenes() -> list[Path]:
    if not CORPUS.is_dir():
        return []
    out = []
    for path in sorted(CORPUS.rglob("*.bsdl3")):
        try:
            scene = parse(path)
        except BSDLError:
            continue  # fragments meant for #include
        if pose(scene, 0.0).camera is not None:
            out.append(path)
    return out


SCENES = _corpus_scenes()
# Each corpus scene once; the city of Bern (1.1 MB, seconds a render) is a large input, left out
# of `make test-fast`.
SCENE_PARAMS = [pytest.param(p, id=str(p.relative_to(CORPUS)),
                             marks=[pytest.mark.integration] if p.stat().st_size > 256 * 1024 else []) for p in SCENES]


@pytest.fixture(scope="module")
def mi():
    choice = backend.choose("auto")
    return backend.activate(choice), choice.variant


def _render_text(mi_variant, tmp_path: Path, text: str, spp: int):
    """Write a scene, render its frame 0 at the scene's own resolution: (scene, RGBA image)."""
    mi, variant = mi_variant
    path = tmp_path / "scene.bsdl3"
    path.write_text(text)
    scene = parse(path)
    result = render_frame(scene, 0.0, RenderSettings(spp=spp), tmp_path / frame_filename(0.0), mi, variant=variant)
    return scene, read_exr(result.path)[0]


def _render(mi_variant, path: Path, frame: float, out: Path, spp: int = 4, size: int = SIZE):
    mi, variant = mi_variant
    scene = parse(path)
    settings = RenderSettings(spp=spp, resolution=(size, size))
    result = render_frame(scene, frame, settings, out / frame_filename(frame), mi, variant=variant)
    image, header = read_exr(result.path)
    return scene, result, image, header


@pytest.mark.skipif(not SCENES, reason="corpus not available")
@pytest.mark.parametrize("path", SCENE_PARAMS)
def test_corpus_scene_renders_at_frame_0(mi, path: Path, tmp_path: Path) -> None:
    scene, result, image, header = _render(mi, path, 0.0, tmp_path)
    assert image.shape == (SIZE, SIZE, 4)
    assert np.all(np.isfinite(image))
    assert header["frame"] == 0.0 and header["spp"] == 4 and header["variant"] == mi[1]
    assert header["scene_hash"] == pose(scene, 0.0).hash
    assert header["seed"] == frame_seed(path.stem, 0.0)


ANIMATED = [p for p in SCENES if "animation" in p.parts]


@pytest.mark.skipif(not ANIMATED, reason="corpus not available")
@pytest.mark.parametrize("path", ANIMATED, ids=[p.name for p in ANIMATED])
def test_animated_scene_renders_at_a_few_frames(mi, path: Path, tmp_path: Path) -> None:
    for frame in (2.5, 11.0):
        _, result, image, _ = _render(mi, path, frame, tmp_path, spp=2, size=24)
        assert result.path.name == frame_filename(frame)
        assert np.all(np.isfinite(image))


def _project(cam, width: int, height: int, point: np.ndarray,  # noqa: ANN001 - a PosedCamera
             resolution_given: bool = True) -> tuple[float, float] | None:
    """Pixel (column, row from the top) of a world point in BOOGA's camera model (reference 8):
    n forward, v up, u = n x v right; horizontal fov h, vertical from the pixel aspect."""
    m = cam.to_world
    u, v, n, eye = m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3]
    d = point - eye
    depth = float(d @ n)
    if depth <= 1e-9:
        return None
    h, vfov = cam.fov_deg
    du = 2 * math.tan(math.radians(h) / 2) / width
    # A render given a resolution derives the vertical fov for square pixels (translate._sensor),
    # even where the camera names two angles; at the camera's own resolution they apply.
    dv = du if resolution_given else 2 * math.tan(math.radians(vfov) / 2) / height
    if cam.type == "orthographic":
        x = float(d @ u) / du + width / 2
        y = float(d @ v) / dv + height / 2
    else:
        x = float(d @ u) / depth / du + width / 2
        y = float(d @ v) / depth / dv + height / 2
    return x, height - y


def _projected_box(posed, width: int, height: int):
    xs, ys = [], []
    for shape in posed.shapes:
        lo, hi = shape.bbox
        if not np.all(np.isfinite(lo)):
            continue  # a nullobject: nothing to see
        for corner in np.array(np.meshgrid(*zip(lo, hi))).T.reshape(-1, 3):
            p = _project(posed.camera, width, height, corner)
            if p is None:
                return None  # a shape reaches behind the eye: its projection is unbounded
            xs.append(p[0])
            ys.append(p[1])
    if not xs:
        return None
    return min(xs), max(xs), min(ys), max(ys)


@pytest.mark.skipif(not SCENES, reason="corpus not available")
@pytest.mark.parametrize("path", SCENE_PARAMS)
def test_silhouettes_lie_inside_the_projected_bounds(mi, path: Path, tmp_path: Path) -> None:
    """Every covered pixel (alpha > 0) lies inside the union of the posed shapes' projected
    world boxes: a wrong fov, a mirrored or upside-down view, or misplaced geometry fails."""
    scene, _, image, _ = _render(mi, path, 0.0, tmp_path, spp=4, size=SIZE)
    posed = pose(scene, 0.0)
    box = _projected_box(posed, SIZE, SIZE)
    if box is None:
        pytest.skip("geometry reaches behind the camera; projected bounds are unbounded")
    alpha = image[..., 3]
    rows, cols = np.nonzero(alpha > 0.05)
    if len(rows) == 0:
        assert box[1] < 0 or box[0] > SIZE or box[3] < 0 or box[2] > SIZE or not posed.shapes
        return
    margin = 1.5
    assert cols.min() + 0.5 >= box[0] - margin and cols.max() + 0.5 <= box[1] + margin
    assert rows.min() + 0.5 >= box[2] - margin and rows.max() + 0.5 <= box[3] + margin


ORIENTATION = """
using 3D;
camera { {view} { eye [0,-10,0]; lookat [0,0,0]; up [0,0,1]; fov {fov}; resolution (48, 32); } {background} }
pointLight (1, [1,1,1]) { position [0,-10,10]; }
sphere (.4, [2, 0, 1]) { matte { diffuse [1,1,1]; } }
"""


@pytest.mark.parametrize("view", ["perspective", "orthographic"])
def test_orientation_up_is_up_and_right_is_right(mi, tmp_path: Path, view: str) -> None:
    """A ball right of and above the view axis (camera on -y looking at the origin, z up) must
    appear in the upper right of the image, at the pixel BOOGA's camera model predicts."""
    # Orthographic: the visible width is 2 tan(fov/2) world units (fov 143 is about 6 units).
    fov = "40" if view == "perspective" else "143"
    text = ORIENTATION.replace("{view}", view).replace("{fov}", fov).replace("{background}", "")
    scene, image = _render_text(mi, tmp_path, text, spp=8)
    assert image.shape == (32, 48, 4)
    rows, cols = np.nonzero(image[..., 3] > 0.5)
    assert len(rows) > 0
    posed = pose(scene, 0.0)
    expect = _project(posed.camera, 48, 32, np.array([2.0, 0.0, 1.0]))
    assert expect is not None
    assert abs((cols.mean() + 0.5) - expect[0]) < 1.0
    assert abs((rows.mean() + 0.5) - expect[1]) < 1.0
    assert cols.mean() > 24 and rows.mean() < 16


def test_background_is_composited_and_alpha_kept(mi, tmp_path: Path) -> None:
    _, image = _render_text(mi, tmp_path, ORIENTATION.replace("{view}", "perspective").replace("{fov}", "40").replace(
        "{background}", "background [.25, .5, .75];"), spp=4)
    corner = image[0, 0]
    assert corner[3] == 0.0
    assert np.allclose(corner[:3], srgb_to_linear([0.25, 0.5, 0.75]))  # the path tracer decodes colours


def test_rerender_gives_identical_pixels(mi, tmp_path: Path) -> None:
    if not SCENES:
        pytest.skip("corpus not available")
    path = CORPUS / "animation" / "swing.bsdl3"
    _, _, first, _ = _render(mi, path, 3.5, tmp_path / "a")
    _, _, again, _ = _render(mi, path, 3.5, tmp_path / "b")
    assert np.array_equal(first, again)
    _, _, other, _ = _render(mi, path, 4.0, tmp_path / "c")
    assert not np.array_equal(first, other)


@pytest.mark.integration
def test_scalar_backend_renders_in_a_fresh_process(tmp_path: Path) -> None:
    """The scalar fallback works on any machine (one variant per process, hence a subprocess)."""
    path = tmp_path / "s.bsdl3"
    path.write_text(ORIENTATION.replace("{view}", "perspective").replace("{fov}", "40").replace("{background}", ""))
    r = subprocess.run([sys.executable, "-m", "renderfarm.cli", "render", str(path), "--variant", "scalar_rgb",
                        "--spp", "2", "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    image, header = read_exr(tmp_path / "out" / "s.0000.exr")
    assert header["variant"] == "scalar_rgb"
    assert image[..., 3].max() > 0.5


NON_SIMILAR = [("animation/growAround.bsdl3", 5.0), ("animation/shearAround.bsdl3", 5.0),
               ("animation/shearAround.bsdl3", 12.5), ("animation/growAround.bsdl3", 17.0)]


@pytest.mark.skipif(not SCENES, reason="corpus not available")
@pytest.mark.parametrize(("name", "frame"), NON_SIMILAR)
def test_grown_and_sheared_frames_match_the_posed_geometry(mi, tmp_path: Path, name: str, frame: float) -> None:
    """Frames whose world transforms are not similarities (per-axis grow, shear) are tessellated
    or drawn as ellipsoids; their silhouettes still lie inside the posed shapes' projected boxes."""
    path = CORPUS / name
    scene, _, image, _ = _render(mi, path, frame, tmp_path, spp=4, size=SIZE)
    posed = pose(scene, frame)
    assert any(not _similar(s.to_world) for s in posed.shapes), "the frame should hold a non-similar transform"
    box = _projected_box(posed, SIZE, SIZE)
    assert box is not None
    rows, cols = np.nonzero(image[..., 3] > 0.05)
    assert len(rows) > 0
    assert cols.min() + 0.5 >= box[0] - 1.5 and cols.max() + 0.5 <= box[1] + 1.5
    assert rows.min() + 0.5 >= box[2] - 1.5 and rows.max() + 0.5 <= box[3] + 1.5


def _similar(m: np.ndarray) -> bool:
    g = m[:3, :3].T @ m[:3, :3]
    return bool(np.allclose(g, np.eye(3) * g[0, 0], atol=1e-9 * max(1.0, g[0, 0])))


def test_motion_blur_averages_time_samples(mi, tmp_path: Path) -> None:
    """A moving ball with --motion-blur smears along its path: its alpha covers more pixels,
    more thinly, than the sharp frame, at the same total sample count."""
    path = tmp_path / "blur.bsdl3"
    path.write_text("""using 3D;
camera { perspective { eye [0,-10,0]; lookat [0,0,0]; fov 60; resolution (48, 32); } }
pointLight (1, [1,1,1]) { position [0,-10,10]; }
move { action (0, 1) { direction ([4,0,0]); } sphere (.5, [-2,0,0]) { matte { diffuse [1,1,1]; } } }
""")
    mi_, variant = mi
    scene = parse(path)
    sharp = render_frame(scene, 0.5, RenderSettings(spp=32), tmp_path / "a.exr", mi_, variant=variant)
    blurred = render_frame(scene, 0.5, RenderSettings(spp=32), tmp_path / "b.exr", mi_, variant=variant,
                           motion_blur=8, shutter=0.5)
    a, _ = read_exr(sharp.path)
    b, header = read_exr(blurred.path)
    assert header["motion_blur"] == 8 and header["spp_taken"] == 32  # 8 time samples x 4 spp
    odd = render_frame(scene, 0.5, RenderSettings(spp=10), tmp_path / "c.exr", mi_, variant=variant, motion_blur=3)
    assert read_exr(odd.path)[1]["spp_taken"] == 10 == odd.spp  # 4 + 3 + 3, the remainder first
    covered_a = (a[..., 3] > 0.02).sum()
    covered_b = (b[..., 3] > 0.02).sum()
    assert covered_b > 1.3 * covered_a
    assert abs(a[..., 3].sum() - b[..., 3].sum()) < 0.2 * a[..., 3].sum()  # same ball, spread out


def test_two_angle_fov_distorts_like_the_original(mi, tmp_path: Path) -> None:
    """`fov (40, 20)` at a square resolution: the vertical angle is half the horizontal one, so a
    ball appears stretched vertically, at the pixel BOOGA's camera model predicts."""
    scene, image = _render_text(mi, tmp_path, """using 3D;
camera { perspective { eye [0,-10,0]; lookat [0,0,0]; fov (40, 20); resolution (40, 40); } }
pointLight (1, [1,1,1]) { position [0,-10,10]; }
sphere (.4, [1, 0, .6]) { matte { diffuse [1,1,1]; } }
""", spp=16)
    assert image.shape == (40, 40, 4)
    rows, cols = np.nonzero(image[..., 3] > 0.5)
    posed = pose(scene, 0.0)
    assert posed.camera.fov_deg == (40.0, 20.0)
    expect = _project(posed.camera, 40, 40, np.array([1.0, 0.0, 0.6]), resolution_given=False)
    assert abs(cols.mean() + 0.5 - expect[0]) < 1.0 and abs(rows.mean() + 0.5 - expect[1]) < 1.0
    height, width = rows.max() - rows.min() + 1, cols.max() - cols.min() + 1
    assert height > 1.5 * width  # tan(20)/tan(10) ~ 2x taller than wide


@pytest.mark.parametrize("name", ["animation/swing.bsdl3", "molecules/benzen.bsdl3", "animation/action.bsdl3"])
def test_a_translation_memo_gives_exactly_the_fresh_translation(name: str) -> None:
    """Frames translated with a memo (reusing unchanged groups' merged geometry) equal fresh
    translations array for array; static groups are reused (the same arrays), moving ones not."""
    from renderfarm.scene.translate import TranslationMemo, translate

    path = CORPUS / name
    if not path.exists():
        pytest.skip("corpus not available")
    scene = parse(path)
    settings = RenderSettings(spp=4, resolution=(32, 32))
    memo = TranslationMemo()
    previous = None
    reused = 0
    for f in (0.0, 0.5, 1.0, 1.0, 7.25):
        with_memo = translate(pose(scene, f), settings, memo)
        fresh = translate(pose(scene, f), settings)
        assert with_memo.keys() == fresh.keys()
        for key, value in fresh.items():
            if isinstance(value, dict) and ("positions" in value or "centers" in value):
                arrays = ("positions", "faces", "normals") if "positions" in value else ("centers", "scales", "quaternions")
                for a in arrays:
                    assert np.array_equal(with_memo[key][a], value[a]), (f, key, a)
                if previous is not None and key in previous:
                    same = all(np.array_equal(previous[key][a], value[a]) for a in arrays)
                    is_reused = np.shares_memory(with_memo[key][arrays[0]], previous[key][arrays[0]])
                    assert is_reused == same, (f, key)  # reused exactly when unchanged
                    reused += is_reused
            elif key.startswith("light_"):
                assert with_memo[key] == value
        previous = with_memo
    assert reused > 0  # frame 1.0 twice: everything is reused the second time


@pytest.mark.parametrize("viewing, fov, shift", [("perspective", 30, 1.0), ("orthographic", 120, 0.5)])
def test_compat_reproduces_the_originals_pixel_offset(mi, tmp_path: Path, viewing: str, fov: int, shift: float) -> None:
    """BOOGA's rays leave pixel x at (x - W/2 - 0.5) steps (perspective) or (x - W/2) steps
    (orthographic) from the axis, y counted upwards: with --compat booga the picture sits one
    (half a) pixel right and up of the symmetric default one."""
    mi_, variant = mi
    path = tmp_path / "offset.bsdl3"
    path.write_text(f"""using 3D;
camera {{ {viewing} {{ eye [0,-10,0]; lookat [0,0,0]; fov {fov}; resolution (40, 30); }} }}
pointLight (1, [1,1,1]) {{ position [0,-10,0]; }}
sphere (.6, [.3, 0, .2]) {{ matte {{ diffuse [1,1,1]; }} }}
""")
    scene = parse(path)

    def centroid(compat: str | None) -> np.ndarray:
        result = render_frame(scene, 0.0, RenderSettings(spp=256, compat=compat), tmp_path / f"{compat}.exr", mi_,
                              variant=variant)
        alpha = read_exr(result.path)[0][..., 3].astype(np.float64)
        rows, cols = np.indices(alpha.shape)
        return np.array([(alpha * cols).sum(), (alpha * rows).sum()]) / alpha.sum()

    dx, drow = centroid("booga") - centroid(None)
    assert dx == pytest.approx(shift, abs=0.05) and drow == pytest.approx(-shift, abs=0.05)  # right, up


def _projected_area(cam, shape) -> float:  # noqa: ANN001 - a PosedCamera and a PosedShape
    """Pixels covered by a flat shape's projected outline (shoelace; holes ignored)."""
    world = [shape.to_world @ np.array([*v, 1.0]) for v in shape.node.vertices]
    points = [_project(cam, SIZE, SIZE, w[:3]) for w in world]
    if any(p is None for p in points):
        return math.inf
    xs, ys = np.array([p[0] for p in points]), np.array([p[1] for p in points])
    return abs(float(xs @ np.roll(ys, -1) - ys @ np.roll(xs, -1))) / 2


def _building_scenes() -> list:
    """The corpus scenes with a camera that use the building system (the city of Bern is a large
    input: integration)."""
    return [pytest.param(p, id=str(p.relative_to(CORPUS)),
                         marks=[pytest.mark.integration] if p.stat().st_size > 256 * 1024 else [])
            for p in SCENES if re.search(r"\bbuilding\b", p.read_text(errors="replace"))]


@pytest.mark.skipif(not SCENES, reason="corpus not available")
@pytest.mark.parametrize("path", _building_scenes())
def test_every_building_scene_draws_its_buildings(mi, path: Path, tmp_path: Path) -> None:
    """Frame 0 of each building scene covers what its camera sees of the buildings: every
    generated shape whose projected box lies in the picture, in front of the eye and at least
    3x3 pixels large (a polygon or triangle: whose projected outline covers 4 pixels or more,
    so that a sliver seen edge-on, which no sample need hit, does not count) has a covered
    pixel (alpha > 0) inside that box; none is left out."""
    scene, _, image, _ = _render(mi, path, 0.0, tmp_path, spp=4, size=SIZE)
    posed = pose(scene, 0.0)
    covered = image[..., 3] > 0.05
    seen = missing = 0
    for shape in posed.shapes:
        lo, hi = shape.bbox
        if "building" not in shape.path or not np.all(np.isfinite(lo)):
            continue
        corners = [_project(posed.camera, SIZE, SIZE, c) for c in np.array(np.meshgrid(*zip(lo, hi))).T.reshape(-1, 3)]
        if any(c is None for c in corners):
            continue  # reaches behind the eye
        xs, ys = [c[0] for c in corners], [c[1] for c in corners]
        x0, x1, y0, y1 = math.floor(min(xs)), math.ceil(max(xs)), math.floor(min(ys)), math.ceil(max(ys))
        if x0 < 0 or y0 < 0 or x1 > SIZE or y1 > SIZE or x1 - x0 < 3 or y1 - y0 < 3:
            continue
        if shape.type in ("polygon", "triangle") and _projected_area(posed.camera, shape) < 4:
            continue
        seen += 1
        missing += not covered[y0:y1, x0:x1].any()
    assert seen > 0, "no building shape in view: the scene's buildings were not generated"
    assert missing == 0, f"{missing} of {seen} building shapes in view are not drawn"


def test_the_gallery_renders_the_corpus_beside_the_checkout() -> None:
    from renderfarm.checks.gallery import DEFAULT_CORPUS

    assert DEFAULT_CORPUS.resolve() == CORPUS.resolve()


def test_a_frame_posed_exactly_alike_reuses_the_whole_scenery() -> None:
    """With a shared pose cache (as a worker poses), a frame whose records and matrices equal the
    last one's bit for bit (static scenery: the city of Bern) reuses its meshes, ellipsoids and
    lights without the per-shape loop; any change misses, and the result always equals a fresh
    translation."""
    from renderfarm.scene.translate import TranslationMemo, translate

    path = CORPUS / "animation" / "swing.bsdl3"
    if not path.exists():
        pytest.skip("corpus not available")
    scene = parse(path)
    settings = RenderSettings(spp=4, resolution=(32, 32))
    memo, cache = TranslationMemo(), {}
    first = translate(pose(scene, 3.0, cache=cache), settings, memo)
    again = translate(pose(scene, 3.0, cache=cache), settings, memo)
    moved = translate(pose(scene, 3.5, cache=cache), settings, memo)
    fresh = translate(pose(scene, 3.5, cache={}), settings)
    geometry = [k for k, v in first.items() if isinstance(v, dict) and "positions" in v]
    assert geometry and all(again[k] is first[k] for k in geometry)  # reused whole
    assert not all(np.array_equal(moved[k]["positions"], first[k]["positions"]) for k in geometry)
    for k in geometry:
        assert np.array_equal(moved[k]["positions"], fresh[k]["positions"])
