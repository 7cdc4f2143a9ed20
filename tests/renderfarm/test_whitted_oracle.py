"""The whitted integrator against the original's own pictures (shared/oracle/img): with
--compat booga and one ray per pixel, every picture of a scene without shader programs (the city
scenes' buildings included) has at least 99 % of its pixels within 3/255 of the original,
compared as the original wrote them (clamp(c) x 255, rounded, no curve). Pixels whose surface lies on a checker's cell plane
(where the original's own last bits decide the cell, booga-shading.md §7.5) are masked and counted.

More pictures like these are held back for acceptance: the test takes whatever is in the folder.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import bsdl
from bsdl.pose import pose
from renderfarm.frame import whitted
from renderfarm.frame.render import render_posed
from renderfarm.io.tonemap import to_display8
from renderfarm.scene.booga import booga_scene
from renderfarm.scene.translate import RenderSettings

SHARED = Path(__file__).resolve().parents[3] / "shared"
ORACLE = SHARED / "oracle" / "img"
CORPUS = SHARED / "corpus"
THRESHOLD = 0.99

# Scenes whose oracle picture was made from a modified scene (oracle/README.md): the clock's light
# sat at the eye, inside its own sphere, and was moved for the picture.
PICTURED_AS = {"clock": [("position [  20,   0, 0];", "position [20, 0, 0.01]; radius 0.0001;")]}
# What the project cannot render yet, with the reason (the test fails loudly once it can).
# (proxies_file3d_0 was one until bsdl.vrml added the original's four default VRML lights.)
KNOWN_GAPS: dict[str, str] = {}


def _scene_of(name: str) -> tuple[Path, float]:
    """The corpus scene and frame of an oracle picture: <base>_<frame> for corpus/animation,
    else <folder>_<base>_<frame>."""
    base, frame = name.rsplit("_", 1)
    animation = CORPUS / "animation" / f"{base}.bsdl3"
    if animation.exists():
        return animation, float(frame)
    folder, _, stem = base.partition("_")
    return CORPUS / folder / f"{stem}.bsdl3", float(frame)


def _pictures() -> list:
    params = []
    for png in sorted(ORACLE.glob("*.png")):
        marks = [pytest.mark.xfail(reason=KNOWN_GAPS[png.stem], strict=True)] if png.stem in KNOWN_GAPS else []
        params.append(pytest.param(png, id=png.stem, marks=marks))
    return params


@pytest.fixture(scope="module")
def mi(jit_mi):  # noqa: ANN001, ANN201 - the module's name for it
    return jit_mi


def _read_png(mi, path: Path) -> np.ndarray:  # noqa: ANN001
    bitmap = mi.Bitmap(str(path)).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, True)
    return np.array(bitmap).astype(np.int64)


def _scene_text(path: Path, tmp_path: Path) -> Path:
    edits = PICTURED_AS.get(path.stem)
    if not edits:
        return path
    text = path.read_text()
    for old, new in edits:
        assert old in text, f"{path.name} no longer holds {old!r}"
        text = text.replace(old, new)
    copy = tmp_path / path.name
    copy.write_text(text)
    return copy


def booga_bytes(image: np.ndarray) -> np.ndarray:
    """The original's output conversion (booga-shading.md §9: clamp, trunc(f32(255 c) + 0.5)), as
    the booga view makes it."""
    return to_display8(image[..., :3], "booga").astype(np.int64)


@pytest.mark.integration
@pytest.mark.parametrize("png", _pictures())
def test_whitted_reproduces_the_originals_picture(mi, png: Path, tmp_path: Path) -> None:  # noqa: ANN001
    path, frame = _scene_of(png.stem)
    if not path.exists():
        pytest.skip(f"no scene {path.relative_to(SHARED)} for {png.name}")
    scene = bsdl.parse(_scene_text(path, tmp_path))
    reference = _read_png(mi, png)
    height, width = reference.shape[:2]
    settings = RenderSettings(spp=1, resolution=(width, height), compat="booga", integrator="whitted")
    posed = pose(scene, frame, compat="booga")
    ours = booga_bytes(render_posed(posed, settings, mi).image)
    masked = whitted.cell_border_mask(whitted.Geometry(booga_scene(posed, settings), mi))
    close = np.abs(ours - reference).max(axis=2) <= 3
    share = close[~masked].mean()
    print(f"{png.stem}: {share:.4%} of {np.count_nonzero(~masked)} pixels within 3/255 "
          f"({np.count_nonzero(masked)} on checker cell planes masked; all pixels {close.mean():.4%})")
    assert share >= THRESHOLD, f"{png.stem}: only {share:.2%} of the pixels within 3/255 of the original"
