"""Views: the original's bytes (booga) and the sRGB curve, recorded in each frame's EXR header and
honoured by the movie, the PNG stills and thumbnails; real Mitsuba renders, real ffmpeg (which
also decodes the PNGs, independently of our writer)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bsdl.parser import parse
from renderfarm.errors import RenderError
from renderfarm.farm.frames import frame_filename, frame_stem
from renderfarm.frame.render import render_frame
from renderfarm.io import movie
from renderfarm.io.exr import metadata_of, read_exr, write_exr
from renderfarm.io.movie import MovieError, MovieSettings, assemble, choose_view
from renderfarm.io.stills import write_still
from renderfarm.io.tonemap import shrink, to_display8, to_srgb8
from renderfarm.io.views import VIEWS, header_view, view_for
from renderfarm.scene import backend
from renderfarm.scene.translate import RenderSettings

# Large flat areas of mid-tones, where booga's bytes and sRGB's differ most (0.2: 51 against 124).
SCENE = """using 3D;
camera { perspective { eye [0,-12,4]; lookat [0,0,1]; resolution (64, 48); } background [.2,.3,.45]; }
pointLight (1, [1,1,1]) { position [5,-10,10]; }
polygon ([-6,-6,0],[6,-6,0],[6,6,0],[-6,6,0]) { matte { diffuse [.3,.6,.3]; } }
sphere (2, [0,0,2]) { matte { diffuse [.8,.3,.2]; } }
"""


def booga_bytes(rgb: np.ndarray) -> np.ndarray:
    """The original's conversion written out value by value: clamp, (unsigned char)(f32(255 c) + 0.5)."""
    flat = [int(float(np.float32(255.0) * np.float32(min(max(float(c), 0.0), 1.0))) + 0.5)
            for c in np.asarray(rgb, np.float32).ravel()]
    return np.array(flat, np.uint8).reshape(np.shape(rgb))


def decode(path: Path, width: int, height: int) -> np.ndarray:
    """Every frame of a movie (or the one of a PNG) as (N, H, W, 3) uint8, decoded by ffmpeg."""
    r = subprocess.run([movie.ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-i", str(path),
                        "-f", "rawvideo", "-pix_fmt", "rgb24", "-"], capture_output=True, check=True)
    return np.frombuffer(r.stdout, np.uint8).reshape(-1, height, width, 3)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[float, Path]]:
    """Two frames of a real render at 64x48, recorded with view booga."""
    choice = backend.choose("auto")
    mi = backend.activate(choice)
    folder = tmp_path_factory.mktemp("booga")
    (folder / "scene.bsdl3").write_text(SCENE)
    scene = parse(folder / "scene.bsdl3")
    out = []
    for f in (0.0, 1.0):
        result = render_frame(scene, f, RenderSettings(spp=8, view="booga"), folder / frame_filename(f), mi,
                              variant=choice.variant)
        out.append((f, result.path))
    return out


def test_booga_is_the_originals_bytes_exactly() -> None:
    # Every float32 around each rounding boundary k + 0.5 (the ties round up), the ends, out of range.
    boundaries = np.float32((np.arange(256) + 0.5) / 255.0)
    near = np.concatenate([np.nextafter(boundaries, np.float32(0)), boundaries, np.nextafter(boundaries, np.float32(1))])
    values = np.concatenate([near, np.float32([0.0, 1.0, -0.5, 1.5, 1e30, -1e30, 0.2, 0.5, 0.7])])
    rgb = np.resize(values, (1, len(values) // 3 * 3)).reshape(1, -1, 3)
    assert np.array_equal(to_display8(rgb, "booga"), booga_bytes(rgb))
    assert to_display8(np.float32([[[0.2, 0.5, 1.0]]]), "booga").tolist() == [[[51, 128, 255]]]
    # No curve: mid-grey stays mid, where sRGB lifts it.
    assert to_display8(np.float32([[[0.2] * 3]]), "srgb").tolist() == [[[124] * 3]]
    # NaN shows black and infinity white in both views.
    odd = np.float32([[[np.nan, np.inf, -np.inf]]])
    for view in VIEWS:
        assert to_display8(odd, view).tolist() == [[[0, 255, 0]]]
    # Exposure applies before the clamp; to_srgb8 is the srgb view.
    assert to_display8(np.float32([[[0.1] * 3]]), "booga", 1.0).tolist() == [[[51] * 3]]
    grey = np.linspace(0, 1.2, 30, dtype=np.float32).reshape(1, 10, 3)
    assert np.array_equal(to_srgb8(grey, 0.5), to_display8(grey, "srgb", 0.5))
    with pytest.raises(RenderError, match="unknown view 'gamma'"):
        to_display8(grey, "gamma")


def test_the_default_view_follows_the_integrator_and_old_frames_are_srgb() -> None:
    assert (view_for("whitted"), view_for("path")) == ("booga", "srgb")
    assert RenderSettings().view == "srgb"
    # A view changes no pixel: frames rendered for another view stay current.
    assert RenderSettings(view="booga").fingerprint() == RenderSettings().fingerprint()
    assert header_view({}) == "srgb" and header_view({"view": "booga"}) == "booga"
    with pytest.raises(RenderError, match="does not know"):
        header_view({"view": "aces"}, "x.exr")


def test_shrink_averages_blocks_in_linear_light() -> None:
    image = np.arange(5 * 7 * 3, dtype=np.float32).reshape(5, 7, 3)
    small = shrink(image, 3)  # k = 3: 2 x 3 blocks, the last row and column ragged
    assert small.shape == (2, 3, 3)
    np.testing.assert_allclose(small[0, 0], image[:3, :3].mean(axis=(0, 1)))
    np.testing.assert_allclose(small[1, 2], image[3:, 6:].mean(axis=(0, 1)))
    assert shrink(image, 7) is image


def test_a_real_booga_frame_records_its_view_and_its_still_has_the_exact_bytes(
        rendered: list[tuple[float, Path]], tmp_path: Path) -> None:
    _, exr = rendered[0]
    rgba, header = read_exr(exr)
    assert header["view"] == "booga"
    expected = booga_bytes(rgba[..., :3])
    assert write_still(exr, tmp_path / "still.png") == "booga"
    assert np.array_equal(decode(tmp_path / "still.png", 64, 48)[0], expected)
    # Told otherwise, the still is sRGB; a thumbnail averages first, then applies the view.
    assert write_still(exr, tmp_path / "srgb.png", view="srgb") == "srgb"
    assert np.array_equal(decode(tmp_path / "srgb.png", 64, 48)[0], to_srgb8(rgba[..., :3]))
    write_still(exr, tmp_path / "thumb.png", max_size=16)
    assert np.array_equal(decode(tmp_path / "thumb.png", 16, 12)[0], booga_bytes(shrink(rgba[..., :3], 16)))


@pytest.mark.integration
def test_the_movie_of_booga_frames_shows_the_originals_bytes(rendered: list[tuple[float, Path]],
                                                            tmp_path: Path) -> None:
    out = tmp_path / "booga.mp4"
    report = assemble(rendered, out, MovieSettings())
    assert report.view == "booga" and report.notes == []
    got = decode(out, 64, 48).astype(int)
    assert len(got) == 2
    for (_, exr), frame in zip(rendered, got):
        rgb = read_exr(exr)[0][..., :3]
        booga, srgb = booga_bytes(rgb).astype(int), to_srgb8(rgb).astype(int)
        # H.264 at crf 18 in limited-range 4:2:0 YUV is lossy (measured: 2.5 on average, dark
        # colours 2 off): close to the original's bytes, far from the sRGB ones.
        assert np.abs(frame - booga).mean() < 4, np.abs(frame - booga).mean()
        assert np.abs(frame - srgb).mean() > 20, np.abs(frame - srgb).mean()
    # Told otherwise, the same frames make an sRGB movie.
    report = assemble(rendered, tmp_path / "srgb.mp4", MovieSettings(view="srgb"))
    assert report.view == "srgb"
    rgb = read_exr(rendered[0][1])[0][..., :3]
    assert np.abs(decode(tmp_path / "srgb.mp4", 64, 48)[0].astype(int) - to_srgb8(rgb)).mean() < 4


def _relabel(path: Path, view: str, folder: Path) -> Path:
    """A copy of a frame whose header records `view` (same pixels)."""
    rgba, header = read_exr(path)
    copy = folder / path.name
    write_exr(copy, rgba, {**metadata_of(header), "view": view})
    return copy


def test_frames_of_mixed_views_make_one_look_with_a_note(rendered: list[tuple[float, Path]], tmp_path: Path) -> None:
    notes: list[str] = []
    assert choose_view(["srgb", "booga", "booga"], None, notes) == "booga"
    assert "1 srgb" in notes[0] and "2 booga" in notes[0] and "--view" in notes[0]
    notes = []
    assert choose_view(["srgb", "booga"], None, notes) == "srgb"  # a tie: the first frame's
    assert choose_view(["booga", "booga"], "srgb", []) == "srgb"
    assert choose_view(["booga"], None, notes := []) == "booga" and notes == []
    # A view this version does not know is an error unless the movie is told which to use.
    frames = [(0.0, _relabel(rendered[0][1], "aces", tmp_path)), (1.0, rendered[1][1])]
    with pytest.raises(MovieError, match="frame 0: .*view 'aces'.*--view"):
        assemble(frames, tmp_path / "m.mpg", MovieSettings(format="mpg"))
    assert not (tmp_path / "m.mpg").exists()
    assert assemble(frames, tmp_path / "m.mpg", MovieSettings(format="mpg", view="booga")).view == "booga"
    with pytest.raises(MovieError, match="unknown view"):
        MovieSettings(view="aces")


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "renderfarm.cli", *args], capture_output=True, text=True, timeout=300)


@pytest.mark.integration
def test_render_view_movie_override_and_stills_from_the_command_line(tmp_path: Path) -> None:
    scene = tmp_path / "scene.bsdl3"
    scene.write_text(SCENE)
    out = tmp_path / "out"
    r = cli(str(scene), "--frames", "0:2", "--spp", "4", "--no-denoise", "--resolution", "32x24", "--view", "booga",
            "--workers", "1", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "view booga" in r.stdout
    assert read_exr(out / "scene.0001.exr")[1]["view"] == "booga"
    # The movie command follows the headers unless --view says otherwise.
    r = cli("movie", str(out))
    assert r.returncode == 0 and "view booga" in r.stdout, r.stderr
    r = cli("movie", str(out), "--view", "srgb", "--output", str(tmp_path / "srgb.mp4"))
    assert r.returncode == 0 and "view srgb" in r.stdout, r.stderr
    # Stills: the exact bytes; thumbnails fit the size asked for.
    r = cli("stills", str(out), "--frames", "1")
    assert r.returncode == 0 and "1 still(s)" in r.stdout and "view booga" in r.stdout, r.stderr
    rgb = read_exr(out / "scene.0001.exr")[0][..., :3]
    still = tmp_path / "out-stills" / "scene.0001.png"
    assert np.array_equal(decode(still, 32, 24)[0], booga_bytes(rgb))
    r = cli("stills", str(out), "--thumbnail", "8", "--view", "srgb")
    assert r.returncode == 0 and "2 still(s)" in r.stdout and "view srgb" in r.stdout, r.stderr
    assert decode(tmp_path / "out-thumbnails" / "scene.0000.png", 8, 6).shape == (1, 6, 8, 3)
    # Without --view a path-traced render is sRGB; bad input is a message, not a traceback.
    r = cli(str(scene), "--frames", "0", "--spp", "1", "--no-denoise", "--resolution", "8x8", "--workers", "1",
            "--out", str(tmp_path / "plain"), "--no-movie", "--quiet")
    assert r.returncode == 0, r.stderr
    assert read_exr(tmp_path / "plain" / "scene.0000.exr")[1]["view"] == "srgb"
    # ... and the original's shading is shown the original's way.
    r = cli(str(scene), "--frames", "0", "--integrator", "whitted", "--spp", "1", "--resolution", "8x8",
            "--workers", "1", "--out", str(tmp_path / "whitted"), "--no-movie", "--quiet")
    assert r.returncode == 0, r.stderr
    assert read_exr(tmp_path / "whitted" / "scene.0000.exr")[1]["view"] == "booga"
    r = cli("stills", str(out), "--frames", "7")
    assert r.returncode == 2 and "no finished frames" in r.stderr and "Traceback" not in r.stderr
    r = cli("movie", str(out), "--view", "aces")
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_the_gallery_shows_each_tile_through_its_view(rendered: list[tuple[float, Path]], tmp_path: Path) -> None:
    from renderfarm.checks.gallery import main as gallery

    scene = rendered[0][1].parent / "scene.bsdl3"
    background = read_exr(rendered[0][1])[0][0, 0, :3]  # a corner no object covers
    sheets = {}
    for view in (None, "booga"):
        out = tmp_path / f"{view}.png"
        assert gallery([str(scene), "--size", "16", "--spp", "1", "--out", str(out)]
                       + ([] if view is None else ["--view", view])) == 0
        sheets[view] = decode(out, 18, 18)[0]  # one 16x16 tile and its 2-pixel gap
    assert np.array_equal(sheets[None][0, 0], to_srgb8(background[None, None])[0, 0])  # the render's own: srgb
    assert np.array_equal(sheets["booga"][0, 0], booga_bytes(background))


def test_a_golden_report_shows_reference_and_result_through_the_frames_view(
        rendered: list[tuple[float, Path]], tmp_path: Path) -> None:
    from renderfarm.checks.golden import CheckResult, FrameCheck, compare_images, write_report

    image = read_exr(rendered[0][1])[0]
    fc = FrameCheck(0.0, golden_rgba=image, result_rgba=image * np.float32(1.1))
    fc.image = compare_images(fc.golden_rgba, fc.result_rgba)
    for view in VIEWS:
        out = tmp_path / view
        write_report(CheckResult("scene", "golden", "fail", [fc], view=view), out)
        # The report shows 64x48 frames 4x enlarged (nearest neighbour).
        reference = decode(out / f"{frame_stem(0.0)}_reference.png", 256, 192)[0][::4, ::4]
        assert np.array_equal(reference, to_display8(image[..., :3], view))
        assert f"view {view}" in (out / "index.html").read_text()
