"""BSL's errors: BSDL's error family (position, message, the source line with a caret), so the CLI
reports a .bsl file's problems exactly like a scene's. Each names the scene line whose `shader`
texture loaded the program (`used_at`)."""

from __future__ import annotations

from bsdl.errors import BSDLError, BSDLWarning, Loc


class BSLError(BSDLError):
    """A problem in a BSL program."""

    kind = "shader error"


class BSLSyntaxError(BSLError):
    kind = "shader syntax error"


class BSLNameError(BSLError):
    """An unknown variable or function, or a wrong number of arguments."""

    kind = "shader name error"


class BSLTypeError(BSLError):
    """Operands or arguments of the wrong type (the original stopped the whole program here)."""

    kind = "shader type error"


class BSLLimitError(BSLError):
    """A loop that does not end, or nesting beyond what the renderer allows."""

    kind = "shader limit error"


def used_by(loc: Loc | None) -> str | None:
    """The hint naming the scene position whose shader texture uses the program."""
    return f"used by the shader texture at {loc}" if loc is not None else None


def warning(message: str, loc: Loc, category: type[BSLError], used_at: Loc | None) -> BSDLWarning:
    """A recoverable problem of a program (the original reported it and ran the rest)."""
    return BSDLWarning(message, loc, category, used_by(used_at))
