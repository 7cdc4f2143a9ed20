"""Quality presets: one word that sets resolution scale, samples, path depth and denoising
together (`--quality preview|draft|final`); any option given explicitly overrides its part.

Chosen from `bench/quality.py` (the swing, 48 frames at 512x512 through the farm with two
workers, against 1024-spp references; bench/README.md has the tables and the exploration):

    preview  a quarter of the resolution, 4 spp, depth 3, no denoising: 0.029 s per frame, a
             recognisable frame for checking framing and motion (denoising cost 2.5x the time
             at this size and won nothing)
    draft    half the resolution, 8 spp, depth 4, OIDN's fast model: 0.12 s per frame
    final    full resolution, 8 spp, depth 6, fast model: 0.44 s per frame (POV-Ray needs about
             0.5 s for an antialiased frame here), FLIP 0.025 and flicker 0.0043 where 16 spp
             undenoised gives 0.020 and 0.0083 at 0.56 s per frame and worker; OIDN's high model
             costs 0.22 s more per frame and worker for FLIP 0.002 less
"""

from __future__ import annotations

from dataclasses import dataclass, replace


@dataclass(frozen=True, slots=True)
class QualityPreset:
    """What one preset sets."""

    name: str
    resolution_scale: float  # of the scene camera's resolution (an explicit --resolution wins)
    spp: int
    max_depth: int
    denoise: bool
    denoise_quality: str = "fast"


PRESETS: dict[str, QualityPreset] = {
    "preview": QualityPreset("preview", 0.25, 4, 3, False),
    "draft": QualityPreset("draft", 0.5, 8, 4, True),
    "final": QualityPreset("final", 1.0, 8, 6, True),
}
DEFAULT_PRESET = "final"
DENOISE_QUALITIES = ("fast", "balanced", "high")  # OIDN's models, fastest first


def resolve_quality(preset: str | None = None, *, spp: int | None = None, max_depth: int | None = None,
                    denoise: bool | None = None, denoise_quality: str | None = None,
                    resolution_given: bool = False) -> QualityPreset:
    """The settings a render uses: a preset (default `final`) with each explicitly given option
    replacing its value; an explicit resolution replaces the preset's scale (scale 1)."""
    name = preset or DEFAULT_PRESET
    if name not in PRESETS:
        raise ValueError(f"unknown quality preset {name!r}; expected one of {', '.join(PRESETS)}")
    given = {"spp": spp, "max_depth": max_depth, "denoise": denoise, "denoise_quality": denoise_quality,
             "resolution_scale": 1.0 if resolution_given else None}
    return replace(PRESETS[name], **{k: v for k, v in given.items() if v is not None})
