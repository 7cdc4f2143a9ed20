"""The rendering side's one exception family (bsdl.BSDLError is the language's)."""


class RenderError(Exception):
    """A problem while rendering or writing output (bad options, missing backend, I/O)."""
