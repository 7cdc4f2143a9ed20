"""render-anim's rendering side: frames, translation to Mitsuba, workers, files, movie, CLI."""

__version__ = "0.1.0"


class RenderError(Exception):
    """A problem while rendering or writing output (bad options, missing backend, I/O)."""
