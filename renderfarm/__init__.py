"""render-anim's rendering side: frames, translation to Mitsuba, workers, files, movie, CLI."""

__version__ = "0.1.0"


def versions() -> dict[str, str]:
    """The versions that determine a frame's pixels: render-anim, Mitsuba, drjit (no import)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"render-anim": __version__}
    for package in ("mitsuba", "drjit"):
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = "missing"
    return out


class RenderError(Exception):
    """A problem while rendering or writing output (bad options, missing backend, I/O)."""
