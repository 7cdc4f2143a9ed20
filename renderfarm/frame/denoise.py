"""Denoising frames with Intel Open Image Denoise (the `pyoidn` package), CPU only.

OIDN's `RT` filter takes the noisy HDR colour and two auxiliary images of the first hit: albedo
(Mitsuba's `aov` integrator evaluates `BSDF::eval_diffuse_reflectance`) and the shading normal
(world space; OIDN accepts world or camera space, any length, components in [-1, 1]). Both are
averaged over the pixel's samples with the same box filter as the colour.

How they are rendered (measured, llvm 256x256): the aov integrator wrapping the path one as the
scene's integrator gives R G B A | albedo | normal in one (H, W, 10) render, but costs ~2.2x the path render; a second
pass over the same loaded scene, `mi.render(scene, integrator=<aux_integrator()>, seed, spp)`,
gives (H, W, 6) albedo | normal for 33-46 % of the path render, bit-identical to the one-pass
AOVs. The renderer uses the second pass. In scalar_rgb the aov integrator costs ~10x a path
render, so the aux pass's samples are capped (`aux_spp`).

The background is composited after the render (renderfarm.frame.compositing) and after denoising:
exact, noise-free, lighting nothing. The denoiser sees uncovered pixels as black with zero
albedo and normal (OIDN's "no surface"); edge pixels carry their coverage in all three.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from renderfarm.errors import RenderError

AOVS = "albedo:albedo,nn:sh_normal"
AUX_CHANNELS = 6  # albedo R, G, B, normal X, Y, Z


def aux_integrator() -> dict[str, Any]:
    """The integrator dict that renders only the albedo and normal AOVs (a cheap second pass)."""
    return {"type": "aov", "aovs": AOVS}


AUX_SPP = 4


def aux_spp(spp: int) -> int:
    """Samples for the aux pass: at most AUX_SPP. The albedo and normal need only the edges'
    coverage; 4 samples under an 8-spp colour changed nothing measurable (FLIP 0.0225 against
    0.0224 at 512x512) and save 10 % of a denoised frame in llvm, and in scalar_rgb, where the
    aov integrator costs ~10x a path render, most of the denoising's cost. 1 sample saves
    another ~5 % of a denoised frame for 0.4 dB of PSNR at the edges (bench/README.md, POV-Ray):
    too little to matter against OIDN's own cost, so 4 stay."""
    return min(spp, AUX_SPP)


def aux_layers(aovs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(albedo, normal) float32 of an `aux_integrator` render (H, W, 6). Uncovered pixels are zero
    in both, matching the colour before the background is composited; the albedo is clipped to
    OIDN's [0, 1] (a BSDF without its own diffuse reflectance is evaluated at normal incidence,
    which exceeds 1 where it has a specular lobe)."""
    data = np.asarray(aovs, dtype=np.float32)
    if data.ndim != 3 or data.shape[2] != AUX_CHANNELS:
        raise RenderError(f"expected an (H, W, {AUX_CHANNELS}) albedo/normal render, got shape {data.shape}")
    return np.clip(data[..., 0:3], 0.0, 1.0), np.array(data[..., 3:6])


def denoise_frame(denoiser: Denoiser, rgba: np.ndarray, albedo: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The denoised copy of a render before its background (premultiplied RGBA): the colour is
    denoised, the coverage kept, and pixels no camera ray hit stay exactly black (the network
    leaves residues of up to ~1e-4 there, which the composited background would show)."""
    out = np.array(rgba, dtype=np.float32)
    out[..., :3] = denoiser.denoise(out[..., :3], albedo, normal)
    out[out[..., 3] == 0.0, :3] = 0.0
    return out


def check_available() -> Any:
    """The pyoidn module; a RenderError naming the fix when it is missing or does not load
    (importing it loads the OIDN library). The CLI calls it to fail before any frame renders."""
    try:
        import pyoidn
    except Exception as exc:  # noqa: BLE001 - missing, or a library that does not load
        raise RenderError("denoising needs Intel Open Image Denoise: install the pyoidn package "
                          f"(pip install pyoidn), or render with --no-denoise ({exc})") from None
    return pyoidn


class Denoiser:
    """OIDN's RT filter on an HDR colour with albedo and normal images, for a run of frames.

    The device and the filter are created on first use and kept: frames of one size reuse one
    committed filter bound to buffers owned here (each frame is copied in, filtered, copied out),
    and a new size rebuilds the filter. `close()` (or a `with` block) releases them.

    clean_aux: tell OIDN the aux images are noise-free. Ours are, except for the sampled coverage
    of edges and textures at low spp; on the repository's scenes clean_aux=True (with "high" OIDN's
    large model) was not better by FLIP, about equal by PSNR and flicker, and 2-2.4x slower.
    quality: "high" (OIDN's default), "balanced" or "fast". On the CPU "balanced" gives the same
    result as "high" unless clean_aux is set.
    input_scale: multiplies the colour before filtering only. OIDN's automatic scale (None) derives
    it from each frame's own brightness, so static pixels could change when something bright
    enters the frame; a fixed 1.0 (our linear units, a fully lit white diffuse surface is ~1) does
    not, and measured about the same quality.
    num_threads: OIDN's threads (None: all cores). With a number, threads are not pinned to cores:
    several worker processes would otherwise pin theirs to the same first cores.
    """

    _QUALITIES = {"high": 6, "balanced": 5, "fast": 4}  # OIDN_QUALITY_*

    def __init__(self, *, quality: str = "high", clean_aux: bool = False, input_scale: float | None = 1.0,
                 num_threads: int | None = None) -> None:
        if quality not in self._QUALITIES:
            raise RenderError(f"unknown denoise quality {quality!r}; expected one of {', '.join(self._QUALITIES)}")
        self.quality = quality
        self.clean_aux = clean_aux
        self.input_scale = input_scale
        self.num_threads = num_threads
        self._oidn: Any = None
        self._device: Any = None
        self._filter: Any = None
        self._size: tuple[int, int] | None = None
        self._buffers: dict[str, np.ndarray] = {}
        self.filters_built = 0  # filters committed so far: one per change of frame size

    def denoise(self, color: np.ndarray, albedo: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """The denoised (H, W, 3) float32 colour of a linear HDR (H, W, 3) colour and its albedo and normal."""
        shape = np.shape(color)
        if len(shape) != 3 or shape[2] != 3 or shape[0] == 0 or shape[1] == 0:
            raise RenderError(f"expected an (H, W, 3) colour image to denoise, got shape {shape}")
        for name, aux in (("albedo", albedo), ("normal", normal)):
            if np.shape(aux) != shape:
                raise RenderError(f"the {name} image has shape {np.shape(aux)}, the colour {shape}: they must match")
        self._prepare((shape[0], shape[1]))
        buffers = self._buffers
        np.copyto(buffers["color"], color, casting="same_kind")
        np.copyto(buffers["albedo"], albedo, casting="same_kind")
        np.copyto(buffers["normal"], normal, casting="same_kind")
        # OIDN expects HDR colour in [0, inf): one NaN or negative value would spread over its
        # neighbourhood in the network's output.
        np.nan_to_num(buffers["color"], copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        np.maximum(buffers["color"], 0.0, out=buffers["color"])
        self._filter.execute()
        try:
            self._check("denoising a frame")
        except RenderError:
            self._drop_filter()  # not reused after a failure: the next frame builds a new one
            raise
        return buffers["output"].copy()

    def close(self) -> None:
        """Release the filter and the device (a later `denoise` creates them again)."""
        self._drop_filter()
        if self._device is not None:
            self._device.release()
            self._device = None

    def __enter__(self) -> Denoiser:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _prepare(self, size: tuple[int, int]) -> None:
        if self._device is None:
            self._open_device()
        if self._size == size:
            return
        self._drop_filter()
        oidn = self._oidn
        flt = oidn.Filter(self._device, oidn.OIDN_FILTER_TYPE_RT)
        self._check("creating the RT filter")
        # The filter keeps raw pointers to these arrays: they live as long as it does.
        buffers = {name: np.zeros((*size, 3), dtype=np.float32) for name in ("color", "albedo", "normal", "output")}
        for name, array in buffers.items():
            flt.set_image(name, array, oidn.OIDN_FORMAT_FLOAT3)
        flt.set_bool("hdr", True)
        flt.set_bool("cleanAux", self.clean_aux)
        flt.set_int("quality", self._QUALITIES[self.quality])
        flt.set_float("inputScale", math.nan if self.input_scale is None else float(self.input_scale))
        flt.commit()
        try:
            self._check("setting up the RT filter")
        except RenderError:
            flt.release()
            raise
        self._filter, self._buffers, self._size = flt, buffers, size
        self.filters_built += 1

    def _drop_filter(self) -> None:
        if self._filter is not None:
            self._filter.release()
        self._filter = self._size = None
        self._buffers = {}

    def _open_device(self) -> None:
        pyoidn = check_available()
        try:
            supported = pyoidn.Device.is_cpu_available()
        except Exception as exc:  # the shared library itself failed to load
            raise RenderError(f"Open Image Denoise could not be loaded: {exc}") from exc
        if not supported:
            raise RenderError("Open Image Denoise does not support this CPU (it needs at least SSE4.1)")
        self._oidn = pyoidn
        self._device = pyoidn.Device(pyoidn.OIDN_DEVICE_TYPE_CPU)
        if self.num_threads is not None:
            self._device.set_int("numThreads", int(self.num_threads))
            self._device.set_bool("setAffinity", False)
        self._device.commit()
        try:
            self._check("creating the CPU device")
        except RenderError:
            self._device.release()
            self._device = None
            raise

    def _check(self, what: str) -> None:
        message = self._device.get_error()
        if message is not None:
            raise RenderError(f"Open Image Denoise failed while {what}: {message}")


def redenoise_exr(path: str | Path, denoisers: dict[str, Denoiser], quality: str | None = None) -> None:
    """Denoise a frame again from the raw, albedo and normal layers it keeps (after an OIDN
    upgrade, say) and rewrite it atomically; everything else in the file stays as it was.
    `quality` defaults to the model the frame was denoised with; `denoisers` caches one
    Denoiser per model across calls."""
    from renderfarm.io.exr import background_of, metadata_of, read_exr_layers, write_exr
    from renderfarm.versions import versions

    from .compositing import composite_background

    try:
        (raw, albedo, normal), header = read_exr_layers(path, ["raw", "albedo", "normal"])
    except RenderError as err:
        raise RenderError(f"{err}: only frames rendered with --denoise can be denoised again") from None
    background = background_of(header, path)
    quality = quality or str(header.get("denoise_quality", "high"))
    if quality not in denoisers:
        denoisers[quality] = Denoiser(quality=quality)
    image = denoise_frame(denoisers[quality], raw, albedo, normal)
    composite_background(image, background)
    kept = metadata_of(header)
    kept["pyoidn_version"] = versions()["pyoidn"]
    kept["denoise_quality"] = quality
    write_exr(path, image, kept, layers={"raw": raw, "albedo": albedo, "normal": normal})

