"""Quality presets: one word that sets resolution scale, samples, path depth and denoising
together (`--quality preview|draft|final`); any option given explicitly overrides its part.

Chosen from `bench/quality.py --explore` (the swing at 512x512 against 1024-spp references; one
render thread, as in a farm worker; bench/README.md has the tables):

    preview  a quarter of the resolution, 4 spp, depth 3, no denoising: 0.015 s of render per
             frame, a recognisable frame for checking framing and motion (denoising it cost
             4x the time and won nothing at this size)
    draft    half the resolution, 8 spp, depth 4, denoised: 0.25 s per frame and worker
    final    full resolution, 8 spp, depth 6, denoised: FLIP 0.024 and flicker 0.0036 against
             0.020 and 0.0083 for 16 spp undenoised, at 0.93 s per frame and worker (two
             workers: under 0.5 s per frame, what POV-Ray needs for an antialiased frame)
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class QualityPreset:
    """What one preset sets."""

    name: str
    resolution_scale: float  # of the scene camera's resolution (an explicit --resolution wins)
    spp: int
    max_depth: int
    denoise: bool


PRESETS: dict[str, QualityPreset] = {
    "preview": QualityPreset("preview", 0.25, 4, 3, False),
    "draft": QualityPreset("draft", 0.5, 8, 4, True),
    "final": QualityPreset("final", 1.0, 8, 6, True),
}
DEFAULT_PRESET = "final"


@dataclass(frozen=True, slots=True)
class ResolvedQuality:
    """The settings a render uses after the preset and the explicit options are combined."""

    preset: str
    resolution_scale: float
    spp: int
    max_depth: int
    denoise: bool


def resolve_quality(preset: str | None = None, *, spp: int | None = None, max_depth: int | None = None,
                    denoise: bool | None = None, resolution_given: bool = False) -> ResolvedQuality:
    """Combine a preset (default `final`) with explicitly given options: each given option
    replaces the preset's value; an explicit resolution replaces the preset's scale."""
    name = preset or DEFAULT_PRESET
    if name not in PRESETS:
        raise ValueError(f"unknown quality preset {name!r}; expected one of {', '.join(PRESETS)}")
    p = PRESETS[name]
    return ResolvedQuality(name, 1.0 if resolution_given else p.resolution_scale,
                           p.spp if spp is None else spp, p.max_depth if max_depth is None else max_depth,
                           p.denoise if denoise is None else denoise)
