"""Quality presets: one word that sets resolution scale, samples, path depth and denoising
together (`--quality preview|draft|final`); any option given explicitly overrides its part.

Chosen from `bench/quality.py` (the swing, 48 frames at 512x512 through the farm with two
workers, against 1024-spp references) and, for `final`, `bench/povray.py` (the same frames in
POV-Ray 3.7 and render-anim side by side in one run; bench/README.md has the tables):

    preview  a quarter of the resolution, 4 spp, depth 3, no denoising: 0.027 s per frame, a
             recognisable frame for checking framing and motion (denoising cost 2.5x the time
             at this size and won nothing)
    draft    half the resolution, 8 spp, depth 4, OIDN's fast model: 0.12 s per frame
    final    full resolution, 8 spp, depth 6, no denoising. The promise (issue 15): a clean frame
             (FLIP < 0.05 against a converged render of the same integrator) in less time per
             frame than POV-Ray's in the same run. Measured (medians of 3 interleaved runs of
             48 frames): POV-Ray 0.408 s per frame, final 0.191 s (0.47x), FLIP 0.0254, flicker
             0.0028 on a quiet machine; 0.521 against 0.339 s (0.65x) under other engineers'
             load; on the bike (300x300, mirror floor) FLIP 0.031. The denoised 8 spp it
             replaces took 0.97x POV-Ray's time quiet and 1.28-1.54x loaded, for FLIP 0.0279
             and flicker 0.0019: in a worker the albedo/normal pass, OIDN's fast model (its
             cheapest) and the three extra EXR layers cost 0.42 s per frame on top of a 0.36 s
             frame, and at 8 spp the denoiser no longer wins on FLIP. `--denoise` still buys the
             lower flicker at that price. Depth 3 saved nothing measurable on the swing and
             loses the bike's mirror chains (FLIP 0.039); 4 spp (0.44x, FLIP 0.033, bike 0.045)
             is too close to 0.05; 16 spp was slower than POV-Ray under load.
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
    "final": QualityPreset("final", 1.0, 8, 6, False),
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
