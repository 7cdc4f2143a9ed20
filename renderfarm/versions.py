"""The versions that determine a frame's pixels (recorded in fingerprints, EXR headers and goldens)."""

import functools

from bsdl.cache import dist_info_version as _dist_info_version

__version__ = "0.2.0"  # 0.2: the whitted integrator, the original's text, sRGB-decoded colours in the path tracer


@functools.cache  # installed versions do not change while a process runs
def _versions() -> tuple[tuple[str, str], ...]:
    out = {"render-anim": __version__}
    for package in ("mitsuba", "drjit", "pyoidn"):
        found = _dist_info_version(package)
        if found is None:  # an egg or another layout: ask importlib.metadata
            from importlib.metadata import PackageNotFoundError, version

            try:
                found = version(package)
            except PackageNotFoundError:
                found = "missing"
        out[package] = found
    return tuple(out.items())


def versions() -> dict[str, str]:
    """The versions that determine a frame's pixels: render-anim, Mitsuba, drjit and the denoiser
    (pyoidn), read from the installed metadata (no import)."""
    return dict(_versions())
