"""render-anim's rendering side: frames, translation to Mitsuba, workers, files, movie, CLI."""

import functools

__version__ = "0.1.0"


@functools.cache  # installed versions do not change while a process runs
def _versions() -> tuple[tuple[str, str], ...]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"render-anim": __version__}
    for package in ("mitsuba", "drjit", "pyoidn"):
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = "missing"
    return tuple(out.items())


def versions() -> dict[str, str]:
    """The versions that determine a frame's pixels: render-anim, Mitsuba, drjit and the denoiser
    (pyoidn), read from the installed metadata (no import)."""
    return dict(_versions())


class RenderError(Exception):
    """A problem while rendering or writing output (bad options, missing backend, I/O)."""
