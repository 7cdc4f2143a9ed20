"""Image reading through Pillow and BOOGA's .pixi reader, and BSL texturemap sampling (§9.6, §9.7)."""

from __future__ import annotations

import os

import numpy as np
import pytest
from PIL import Image

from materials.bsl.images import bsl_texel, bsl_texel_np, texturemap_xy, texturemap_xy_np
from materials.images import decode_rgb, load_rgb, read_pixi

CORPUS = "/work/shared/corpus"
SUNNIVA = os.path.join(CORPUS, "primitives3D", "sunniva.ppm")
CITY_TEXTURES = os.path.join(CORPUS, "city", "texture")


def booga_8bit(codes) -> np.ndarray:
    """BOOGA's f32(f32(1/255)·b)."""
    return np.float32(1.0) / np.float32(255.0) * np.asarray(codes).astype(np.float32)


def bits_equal(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a.view(np.uint8), b.view(np.uint8))


# -- Pillow-decoded formats ----------------------------------------------------------------------------------------

def test_ppm_with_xv_comment_lines(tmp_path) -> None:
    path = tmp_path / "xv.ppm"
    raster = bytes([255, 0, 0, 0, 128, 255, 1, 2, 3, 51, 102, 204])
    path.write_bytes(b"P6\n# CREATOR: XV Version 3.10a\n# more\n2 2\n# and one here\n255\n" + raster)
    image = load_rgb(str(path))
    assert image.shape == (2, 2, 3) and image.dtype == np.float32 and not image.flags.writeable
    assert bits_equal(image, booga_8bit(np.frombuffer(raster, np.uint8).reshape(2, 2, 3)))
    assert image[1, 1, 0] == np.float32(np.float32(1 / 255) * np.float32(51))  # not 51/255 rounded once


def test_netpbm_with_other_maxvals(tmp_path) -> None:
    plain = tmp_path / "plain.ppm"
    plain.write_bytes(b"P3 2 1 # c\n 4 4 2 0 1 3 4\n")
    got = load_rgb(str(plain))
    quarter = np.float32(1.0) / np.float32(4.0)
    assert bits_equal(got, quarter * np.float32([[[4, 2, 0], [1, 3, 4]]]))
    grey16 = tmp_path / "grey16.pgm"
    grey16.write_bytes(b"P5\n2 1\n1000\n" + np.array([3, 999], ">u2").tobytes())
    step = np.float32(1.0) / np.float32(1000.0)
    assert bits_equal(load_rgb(str(grey16)), np.repeat(step * np.float32([[[3], [999]]]), 3, axis=2))
    rgb16 = tmp_path / "rgb16.ppm"
    codes = np.array([[[1, 256, 65535], [300, 40000, 7]]], ">u2")
    rgb16.write_bytes(b"P6\n2 1\n65535\n" + codes.tobytes())
    assert bits_equal(load_rgb(str(rgb16)), np.float32(1.0) / np.float32(65535.0) * codes.astype(np.float32))


def test_jpeg_png_gif_written_by_pillow(tmp_path) -> None:
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, size=(5, 7, 3), dtype=np.uint8)
    for name in ("a.jpg", "a.png", "a.gif"):
        path = tmp_path / name
        Image.fromarray(rgb).save(path)
        with Image.open(path) as im:
            expected = booga_8bit(np.asarray(im.convert("RGB")))
        got = load_rgb(str(path))
        assert got.shape == (5, 7, 3) and bits_equal(got, expected), name
    assert bits_equal(load_rgb(str(tmp_path / "a.png")), booga_8bit(rgb))  # lossless: the codes themselves


def test_grey_palette_alpha_and_16bit_png_become_rgb(tmp_path) -> None:
    grey = np.array([[0, 17, 255]], np.uint8)
    Image.fromarray(grey, "L").save(tmp_path / "l.png")
    assert bits_equal(load_rgb(str(tmp_path / "l.png")), np.repeat(booga_8bit(grey)[..., None], 3, axis=2))
    rgba = np.array([[[10, 20, 30, 0], [40, 50, 60, 255]]], np.uint8)
    Image.fromarray(rgba, "RGBA").save(tmp_path / "rgba.png")
    assert bits_equal(load_rgb(str(tmp_path / "rgba.png")), booga_8bit(rgba[..., :3]))  # alpha dropped
    palette = Image.new("P", (2, 1))
    palette.putpalette([200, 100, 0, 5, 6, 7])
    palette.putdata([1, 0])
    palette.save(tmp_path / "p.png")
    assert bits_equal(load_rgb(str(tmp_path / "p.png")), booga_8bit([[[5, 6, 7], [200, 100, 0]]]))
    grey16 = np.array([[1, 65535, 300]], np.uint16)
    Image.fromarray(grey16).save(tmp_path / "g16.png")
    expected = np.float32(1.0) / np.float32(65535.0) * grey16.astype(np.float32)
    assert bits_equal(load_rgb(str(tmp_path / "g16.png")), np.repeat(expected[..., None], 3, axis=2))


def test_corpus_sunniva_ppm() -> None:
    if not os.path.isfile(SUNNIVA):
        pytest.skip("corpus not present")
    with open(SUNNIVA, "rb") as f:
        assert b"#" in f.read(200)  # it does carry XV comment lines
    with Image.open(SUNNIVA) as im:
        codes = np.asarray(im.convert("RGB"))
    got = load_rgb(SUNNIVA)
    assert got.shape == codes.shape and bits_equal(got, booga_8bit(codes))
    assert load_rgb(SUNNIVA) is got  # cached per file version


def test_corpus_city_jpeg() -> None:
    if not os.path.isdir(CITY_TEXTURES):
        pytest.skip("corpus not present")
    jpegs = sorted(n for n in os.listdir(CITY_TEXTURES) if n.lower().endswith((".jpg", ".jpeg")))
    if not jpegs:
        pytest.skip("no JPEG in the city textures")
    path = os.path.join(CITY_TEXTURES, jpegs[0])
    with Image.open(path) as im:
        codes = np.asarray(im.convert("RGB"))
    assert bits_equal(load_rgb(path), booga_8bit(codes))


def test_unreadable_images_raise_value_error_naming_the_file(tmp_path) -> None:
    garbage = tmp_path / "garbage.png"
    garbage.write_bytes(b"this is not an image at all")
    with pytest.raises(ValueError, match="garbage.png"):
        load_rgb(str(garbage))
    truncated = tmp_path / "short.ppm"
    truncated.write_bytes(b"P6\n4 4\n255\n" + bytes(10))
    with pytest.raises(ValueError, match="short.ppm"):
        load_rgb(str(truncated))
    noise = np.random.default_rng(0).integers(0, 256, size=(20, 20, 3), dtype=np.uint8)
    Image.fromarray(noise).save(tmp_path / "cut.png")
    (tmp_path / "cut.png").write_bytes((tmp_path / "cut.png").read_bytes()[:400])  # mid-IDAT
    with pytest.raises(ValueError, match="cut.png"):
        load_rgb(str(tmp_path / "cut.png"))
    with pytest.raises(OSError):
        load_rgb(str(tmp_path / "missing.ppm"))


# -- BOOGA's .pixi ---------------------------------------------------------------------------------------------------

def pixi_bytes(rgb_bottom_first: np.ndarray, channels: str = "", extra_planes: int = 0, comment: bool = True) -> bytes:
    height, width = rgb_bottom_first.shape[:2]
    header = b"BOOGA Pixmap Format\n"
    if comment:
        header += b"# This file contains an image in the BOOGA Format\n"
    header += b"%d %d\n0 1\n%s\n" % (width, height, channels.encode())
    data = rgb_bottom_first.astype(">f4").tobytes()
    data += np.zeros(extra_planes * width * height, ">f4").tobytes()
    return header + data


def test_pixi_reads_big_endian_bottom_row_first(tmp_path) -> None:
    bottom_first = np.arange(2 * 3 * 3, dtype=np.float32).reshape(2, 3, 3) / 4 - 1.5  # not rescaled: <0 and >1 kept
    path = tmp_path / "img.pixi"
    path.write_bytes(pixi_bytes(bottom_first))
    assert bits_equal(read_pixi(path.read_bytes()), bottom_first)
    got = load_rgb(str(path))
    assert bits_equal(got, bottom_first[::-1])  # top row first, like the other formats
    assert got[1, 0].tolist() == [-1.5, -1.25, -1.0]  # pixel (0, 0): the first three floats, the bottom-left pixel
    # Extra (alpha/depth/user) channels follow as planes and are ignored.
    path2 = tmp_path / "extra.pixi"
    path2.write_bytes(pixi_bytes(bottom_first, channels="1 7 ", extra_planes=2, comment=False))
    assert bits_equal(decode_rgb(str(path2)), bottom_first[::-1])


@pytest.mark.parametrize("header, why", [
    (b"BOOGA Pixmap Format\n# c\nthree 2\n0 1\n\n", "resolution"),
    (b"BOOGA Pixmap Format\n2 0\n0 1\n\n", "resolution"),
    (b"BOOGA Pixmap Format\n2 1\n0\n\n", "range"),
    (b"BOOGA Pixmap Format\n2 1\n0 1\nalpha\n", "channel"),
    (b"BOOGA Pixmap Format\n2 1\n0 1\n99\n", "channel"),
    (b"BOOGA Pixmap Format\n2 1\n0 1", "header"),
])
def test_pixi_malformed_header(tmp_path, header, why) -> None:
    path = tmp_path / "bad.pixi"
    path.write_bytes(header + bytes(24))
    with pytest.raises(ValueError, match=f"bad.pixi.*{why}"):
        load_rgb(str(path))


def test_pixi_short_data(tmp_path) -> None:
    path = tmp_path / "short.pixi"
    path.write_bytes(pixi_bytes(np.zeros((2, 2, 3), np.float32))[:-4])
    with pytest.raises(ValueError, match="short.pixi.*bytes of pixel data"):
        load_rgb(str(path))
    path.write_bytes(pixi_bytes(np.zeros((2, 2, 3), np.float32), channels="3"))  # the channel-3 plane is missing
    with pytest.raises(ValueError, match="short.pixi"):
        load_rgb(str(path))


# -- texturemap sampling -------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def m():
    """drjit's LLVM AD namespace, with Mitsuba activated the project's way."""
    from renderfarm.scene import backend

    choice = backend.choose("auto")
    if choice.variant == "scalar_rgb":
        pytest.skip("needs llvm")
    backend.activate(choice)
    import drjit as dr

    return dr.llvm.ad


def sample(m, image_bottom_first: np.ndarray, x, y, before: int = 0):
    """bsl_texel on `image_bottom_first`, packed after `before` dummy texels, as float64 (n, 3)."""
    height, width = image_bottom_first.shape[:2]
    flat = np.concatenate([np.full(3 * before, 7.0, np.float32), image_bottom_first.reshape(-1)])
    out = bsl_texel(m, m.Float(flat), before, width, height, m.Float64(np.atleast_1d(x)), m.Float64(np.atleast_1d(y)))
    return np.stack([np.asarray(out[c]) for c in range(3)], axis=-1)


def test_bsl_texel_matches_numpy_bit_for_bit(m) -> None:
    rng = np.random.default_rng(7)
    image = rng.random((5, 7, 3), dtype=np.float32)
    n = 4000
    x = rng.random(n) * 7
    y = rng.random(n) * 5
    # Points on and next to the class boundaries 0.49 / 0.51 and the edges.
    edges = np.array([0.0, 0.49, 0.5 - 0.01, np.nextafter(0.49, 0), np.nextafter(0.49, 1), 0.5, 0.51, 0.999999])
    ex, ey = np.meshgrid(edges, edges)
    cols, rows = rng.integers(0, 7, ex.size), rng.integers(0, 5, ex.size)
    x = np.concatenate([x, cols + ex.ravel(), [6.75, 0.25, 6.75, 0.25]])
    y = np.concatenate([y, rows + ey.ravel(), [4.75, 0.25, 0.25, 4.75]])
    got = sample(m, image, x, y, before=11)
    assert bits_equal(got, bsl_texel_np(image, x, y))
    # Per-lane resolution and offset (as an image table would pass them) give the same bits.
    flat = np.concatenate([np.zeros(3 * 11, np.float32), image.reshape(-1)])
    lanes = x.size
    out = bsl_texel(m, m.Float(flat), m.UInt32(np.full(lanes, 11)), m.Float64(np.full(lanes, 7.0)),
                    m.Float64(np.full(lanes, 5.0)), m.Float64(x), m.Float64(y))
    assert bits_equal(np.stack([np.asarray(out[c]) for c in range(3)], -1), got)


def P(i: int, j: int) -> np.ndarray:
    """The handcrafted image's pixel (i, j): dyadic values, so every expected sum below is exact."""
    q = i + 3 * j
    return np.array([q / 8, q / 16, 1 - q / 8])


# 3x3 image, bottom row first: row j, column i holds P(i, j).
HAND = np.array([[P(i, j) for i in range(3)] for j in range(3)], np.float32)
# |0.5 - 0.75| = |0.5 - 0.25| = 0.25: s(0.25) = 0.0625 * 2.5 = 0.15625, 1 - s = 0.84375.
W, W1 = 0.15625, 0.84375


@pytest.mark.parametrize("x, y, expected", [
    # both middle: p(i, j)
    (1.5, 1.5, P(1, 1)),
    (2.505, 0.495, P(2, 0)),
    # only fx not middle: (1-wx) p(i,j) + wx p(i',j); right -> i' = i+1, left -> i' = i-1, clamped at the edges
    (1.75, 0.5, W1 * P(1, 0) + W * P(2, 0)),
    (1.25, 2.5, W1 * P(1, 2) + W * P(0, 2)),
    (2.75, 1.5, W1 * P(2, 1) + W * P(2, 1)),
    # only fy not middle: (1-wy) p(i,j) + wy p(i,j'); above -> j' = j+1 (clamped)
    (0.5, 0.75, W1 * P(0, 0) + W * P(0, 1)),
    (1.5, 2.75, W1 * P(1, 2) + W * P(1, 2)),
    # the quirk: fx middle, fy below -> j' = Y-1 = 2, not j-1 = 0
    (0.5, 1.25, W1 * P(0, 1) + W * P(0, 2)),
    (1.5, 0.25, W1 * P(1, 0) + W * P(1, 2)),
    # both not middle: (1-wy)(1-wx) p(i,j) + wy(1-wx) p(i,j') + (1-wy)wx p(i',j) + wy wx p(i',j'); below is normal
    (1.25, 1.75, (W1 * W1) * P(1, 1) + (W * W1) * P(1, 2) + (W1 * W) * P(0, 1) + (W * W) * P(0, 2)),
    (1.75, 1.25, (W1 * W1) * P(1, 1) + (W * W1) * P(1, 0) + (W1 * W) * P(2, 1) + (W * W) * P(2, 0)),
])
def test_bsl_texel_hand_computed_cases(m, x, y, expected) -> None:
    assert sample(m, HAND, x, y)[0].tolist() == expected.tolist()
    assert bsl_texel_np(HAND, x, y).tolist() == expected.tolist()


def test_quirk_row_for_a_single_row_image(m) -> None:
    row = HAND[:1]  # Y = 1: max(0, Y-1, j-1) = 0 = j
    assert sample(m, row, 0.5, 0.25)[0].tolist() == (W1 * P(0, 0) + W * P(0, 0)).tolist()


def test_texturemap_xy_is_c_fmod(m) -> None:
    rng = np.random.default_rng(3)
    u = np.concatenate([rng.random(2000) * 3, [0.0, 1.0, 2.0, 1 - 2**-53, 0.10241638234956671]])
    v = np.concatenate([rng.random(2000), [1.0, 0.5, 0.0, 1 - 2**-53, 0.72106566388642901]])
    x, y = texturemap_xy(m, m.Float64(u), m.Float64(v), 1113, 525)
    ex, ey = texturemap_xy_np(u, v, 1113, 525)
    assert bits_equal(np.asarray(x), ex) and bits_equal(np.asarray(y), ey)
    assert ex[-1] == 113.98943355506775 and ey[-4] == 262.5 and ey[-5] == 0.0  # §13.3's first row; v = 1 wraps
