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
from renderfarm.io.exr import write_exr
from renderfarm.scene.translate import (
    RenderSettings,
    TranslationMemo,
    background_radiance,
    load,
    resample_rows,
    translate,
)
from renderfarm.versions import versions

from . import whitted as whitted_integrator
from .compositing import composite_background
from .denoise import Denoiser, aux_integrator, aux_layers, aux_spp, denoise_frame


def frame_seed(scene_name: str, frame: float, base_seed: int = 0) -> int:
    """A per-frame seed from the scene and the frame value: re-rendering a range gives the same
    images as the full run, and the noise does not stick to the screen between frames."""
    digest = hashlib.sha256(f"{scene_name}\0{frame!r}\0{base_seed}".encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


@dataclass(frozen=True, slots=True)
class FrameResult:
    frame: float
    path: Path
    seed: int
    seconds: float
    scene_hash: str
    spp: int = 0  # samples per pixel taken (more than asked when --time-limit added passes)
    time_limit: float | None = None

    def record(self, pid: int, rss: int) -> dict[str, Any]:
        """The frame's result as the farm reports it (and the manifest keeps it)."""
        return {"frame": self.frame, "file": self.path.name, "seed": self.seed, "seconds": self.seconds,
                "scene_hash": self.scene_hash, "spp": self.spp, "time_limit": self.time_limit, "pid": pid, "rss": rss}


@dataclass(slots=True)
class RenderedFrame:
    """A path-traced frame: `image` is what the EXR's RGBA holds (denoised if asked, background
    composited); `layers` the extra EXR layers (with denoising: the raw render before the
    background, its albedo and normal)."""

    image: np.ndarray
    layers: dict[str, np.ndarray]
    spp: int
    passes: int


class _Accumulator:
    """The sample-weighted mean of renders (each the mean of `weight` samples per pixel). One
    render stays float32 untouched (bit-identical to a plain render); several are summed in
    double precision."""

    def __init__(self) -> None:
        self.total: np.ndarray | None = None  # float32 while one render, float64 sums after
        self.weight = 0

    def add(self, image: Any, weight: int) -> None:
        if self.total is None:
            self.total = np.array(image, dtype=np.float32)  # alone, its weight does not matter
        else:
            if self.total.dtype != np.float64:
                self.total = self.total.astype(np.float64) * self.weight
            self.total += np.asarray(image, dtype=np.float64) * weight
        self.weight += weight

    def mean(self) -> np.ndarray:
        return self.total if self.total.dtype == np.float32 else (self.total / self.weight).astype(np.float32)


def render_posed(posed: PosedScene, settings: RenderSettings, mi, motion_blur: int = 1,  # noqa: ANN001
                 shutter: float = 0.5, pose_at=None, denoiser: Denoiser | None = None,  # noqa: ANN001
                 clock=time.perf_counter, memo: TranslationMemo | None = None) -> RenderedFrame:  # noqa: ANN001
    """Path-trace a posed frame. With motion blur, K time samples across the shutter are averaged
    at the same total sample count; with a time limit, passes of that many samples (new seeds)
    are added while the next one is expected to fit; with denoising, the albedo and normal AOVs
    are rendered over the same loaded scenes and the colour is denoised before the background
    is composited. `memo` lets translation reuse unchanged geometry of the previous frame."""
    started = clock()
    samples = max(1, motion_blur)
    # The frame's samples split over the time samples (the first ones take the remainder), so a
    # blurred frame costs what a sharp one does; at least one sample per time sample.
    spp_of = [max(1, settings.spp // samples + (k < settings.spp % samples)) for k in range(samples)]
    loaded: list[Any] = []  # with a time limit: per time sample, loaded once for all passes
    resample = None
    colour, aux = _Accumulator(), _Accumulator()
    passes = 0
    whitted = settings.integrator == "whitted"
    while True:
        for k in range(samples):
            if k < len(loaded):
                scene = loaded[k]
            else:
                sub = posed if samples == 1 else pose_at(posed.frame + shutter * ((k + 0.5) / samples - 0.5))
                sub_settings = replace(settings, spp=spp_of[k])
                if whitted:
                    state = {} if memo is None else memo.integrator_state
                    geometry = state.setdefault("whitted", whitted_integrator.GeometryMemo())
                    scene = geometry.geometry(sub, sub_settings, mi)
                else:
                    desc = translate(sub, sub_settings, memo)
                    resample = desc["sensor"].get("__resample__")
                    scene = load(desc, mi)
                if settings.time_limit is not None:
                    loaded.append(scene)
            seed = settings.seed + passes * samples + k
            if whitted:
                colour.add(whitted_integrator.render(scene, seed, spp_of[k]), spp_of[k])
            else:
                colour.add(mi.render(scene, seed=seed, spp=spp_of[k]), spp_of[k])
            if settings.denoise:  # never with the whitted integrator (RenderSettings)
                samples_aux = aux_spp(spp_of[k])
                aux.add(mi.render(scene, integrator=_aux_integrator(mi), seed=seed, spp=samples_aux), samples_aux)
            del scene  # one loaded scene at a time unless the passes reuse them
        passes += 1
        elapsed = clock() - started
        if settings.time_limit is None or elapsed + elapsed / passes > settings.time_limit:
            break
    image = colour.mean()
    if resample is not None:
        image = resample_rows(image, resample[1])
    layers: dict[str, np.ndarray] = {}
    if settings.denoise:
        # Denoised before the background is composited: the flat background stays exact (the
        # network would otherwise tint it by a few thousandths) and nothing of it bleeds into
        # the objects; uncovered pixels are black with zero albedo and normal, consistently.
        aovs = aux.mean()
        if resample is not None:
            aovs = resample_rows(aovs, resample[1])
        albedo, normal = aux_layers(aovs)
        layers = {"raw": image, "albedo": albedo, "normal": normal}
        image = denoise_frame(denoiser or _default_denoiser(settings.denoise_quality), image, albedo, normal)
    composite_background(image, background_radiance(posed, settings))
    return RenderedFrame(image, layers, passes * sum(spp_of), passes)


_PER_PROCESS: dict[str, Any] = {}


def _aux_integrator(mi):  # noqa: ANN001, ANN202 - a loaded mitsuba integrator
    key = f"aux:{mi.variant()}"
    if key not in _PER_PROCESS:
        _PER_PROCESS[key] = mi.load_dict(aux_integrator())
    return _PER_PROCESS[key]


def _default_denoiser(quality: str) -> Denoiser:
    """One denoiser per process and quality, with as many threads as the renderer has: a farm
    worker renders on one thread, and N workers' denoisers must not each claim every core."""
    key = f"denoiser:{quality}"
    if key not in _PER_PROCESS:
        import drjit as dr

        _PER_PROCESS[key] = Denoiser(quality=quality, num_threads=max(1, dr.thread_count()))
    return _PER_PROCESS[key]


def frame_settings(scene: bsdl.Scene, frame: float, settings: RenderSettings, variant: str,
                   base_seed: int = 0) -> RenderSettings:
    """The settings one frame renders with: its own seed and the variant's choice of BSDFs.
    render_frame and the farm's fingerprints both derive them here, so they cannot drift apart."""
    return replace(settings, seed=frame_seed(Path(scene.path).stem, frame, base_seed),
                   python_plugins=variant != "scalar_rgb")


def render_frame(scene: bsdl.Scene, frame: float, settings: RenderSettings, path: Path, mi, *,  # noqa: ANN001
                 variant: str, cache: dict | None = None, motion_blur: int = 1, shutter: float = 0.5,
                 base_seed: int = 0) -> FrameResult:
    """Render one frame of a parsed scene into the EXR file `path` (atomically; the farm names
    it, farm.frames.frame_filename)."""
    started = time.perf_counter()
    cache = cache if cache is not None else {}
    posed = pose(scene, frame, compat=settings.compat, cache=cache)  # translate() checks the camera
    settings = frame_settings(scene, frame, settings, variant, base_seed)
    seed = settings.seed
    memo = cache.setdefault("translation-memo", TranslationMemo())
    rendered = render_posed(posed, settings, mi, motion_blur, shutter,
                            lambda t: pose(scene, t, compat=settings.compat, cache=cache), memo=memo)
    installed = versions()
    metadata: dict[str, Any] = {
        "frame": float(frame), "integrator": settings.integrator, "scene_hash": posed.hash, "scene": str(scene.path), "spp": settings.spp,
        "seed": seed, "variant": variant, "max_depth": settings.max_depth, "motion_blur": motion_blur,
        "spp_taken": rendered.spp, "passes": rendered.passes, "denoised": settings.denoise,
        "time_limit": settings.time_limit or 0.0,
        # How the frame is meant to be seen (renderfarm.io.tonemap.VIEWS): the movie and stills
        # show it so unless told otherwise.
        "view": settings.view,
        "render_anim_version": installed["render-anim"], "mitsuba_version": installed["mitsuba"],
        "drjit_version": installed["drjit"],
        # The background as composited (the path tracer's is decoded): what re-denoising composites.
        "background": " ".join(f"{c:.9g}" for c in background_radiance(posed, settings)),
    }
    if settings.denoise:
        metadata["pyoidn_version"] = installed["pyoidn"]
        metadata["denoise_quality"] = settings.denoise_quality
    write_exr(path, rendered.image, metadata, layers=rendered.layers)
    return FrameResult(frame, path, seed, time.perf_counter() - started, posed.hash, rendered.spp,
                       settings.time_limit)
