"""One frame: pose, translate, path-trace, composite the background, write the EXR."""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

import bsdl
from bsdl.pose import PosedScene, pose

from . import RenderError, versions
from .exr import write_exr
from .translate import RenderSettings, load, resample_rows, translate


def frame_seed(scene_name: str, frame: float, base_seed: int = 0) -> int:
    """A per-frame seed from the scene and the frame value: re-rendering a range gives the same
    images as the full run, and the noise does not stick to the screen between frames."""
    digest = hashlib.sha256(f"{scene_name}\0{frame!r}\0{base_seed}".encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


def frame_filename(frame: float) -> str:
    """A stable, sortable, collision-free file name for a real frame value: the integer part
    zero-padded (sign first), the fraction kept exactly, e.g. 0012.5 -> frame_+0012.500000.exr."""
    sign = "-" if frame < 0 else "+"
    whole = int(abs(frame))
    frac = f"{abs(frame) - whole:.6f}"[1:]  # ".500000"
    return f"frame_{sign}{whole:06d}{frac}.exr"


def composite(rgba: np.ndarray, background: tuple[float, float, float]) -> np.ndarray:
    """Rays that hit nothing show the background colour; it lights nothing (alpha is kept)."""
    out = rgba.copy()
    alpha = out[..., 3:4]
    out[..., :3] = out[..., :3] + (1.0 - alpha) * np.asarray(background, dtype=out.dtype)
    return out


@dataclass(frozen=True, slots=True)
class FrameResult:
    frame: float
    path: Path
    seed: int
    seconds: float
    scene_hash: str


def render_posed(posed: PosedScene, settings: RenderSettings, mi, motion_blur: int = 1,  # noqa: ANN001
                 shutter: float = 0.5, pose_at=None) -> np.ndarray:  # noqa: ANN001
    """Path-trace a posed frame into a composited (H, W, 4) float32 image. With motion blur, K
    time samples across the shutter are averaged at the same total sample count."""
    # One time sample is the sharp frame; K samples spread over the shutter share the spp.
    samples = max(1, motion_blur)
    spp_each = settings.spp if samples == 1 else max(1, settings.spp // samples)
    acc = None
    resample = None
    for k in range(samples):
        sub = posed if samples == 1 else pose_at(posed.frame + shutter * ((k + 0.5) / samples - 0.5))
        sub_settings = replace(settings, spp=spp_each, seed=settings.seed + k)
        desc = translate(sub, sub_settings)
        resample = desc["sensor"].get("__resample__")
        img = np.array(mi.render(load(desc, mi), seed=sub_settings.seed, spp=spp_each), dtype=np.float64)
        acc = img if acc is None else acc + img
    image = (acc / samples).astype(np.float32)
    if resample is not None:
        image = resample_rows(image, resample[1])
    return composite(image, posed.camera.background)


def render_frame(scene: bsdl.Scene, frame: float, settings: RenderSettings, out_dir: Path, mi, *,  # noqa: ANN001
                 variant: str, cache: dict | None = None, motion_blur: int = 1, shutter: float = 0.5,
                 base_seed: int = 0) -> FrameResult:
    """Render one frame of a parsed scene into `out_dir` (atomically)."""
    started = time.perf_counter()
    cache = cache if cache is not None else {}
    posed = pose(scene, frame, compat=settings.compat, cache=cache)
    if posed.camera is None:
        raise RenderError("the scene has no camera that is on (the original: 'camera declaration missing')")
    seed = frame_seed(Path(scene.path).stem, frame, base_seed)
    settings = replace(settings, seed=seed, python_plugins=variant != "scalar_rgb")
    image = render_posed(posed, settings, mi, motion_blur, shutter,
                         lambda t: pose(scene, t, compat=settings.compat, cache=cache))
    path = out_dir / frame_filename(frame)
    installed = versions()
    metadata: dict[str, Any] = {
        "frame": float(frame), "scene_hash": posed.hash, "scene": str(scene.path), "spp": settings.spp,
        "seed": seed, "variant": variant, "max_depth": settings.max_depth, "motion_blur": motion_blur,
        "render_anim_version": installed["render-anim"], "mitsuba_version": installed["mitsuba"],
        "drjit_version": installed["drjit"],
    }
    write_exr(path, image, metadata)
    return FrameResult(frame, path, seed, time.perf_counter() - started, posed.hash)
