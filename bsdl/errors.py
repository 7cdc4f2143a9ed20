"""The BSDL exception family and warnings, all carrying a source location and a caret snippet."""

from __future__ import annotations

from dataclasses import dataclass, field

# Long lines (generated scenes, junk) are cut around the column so a message stays readable.
_SNIPPET_WIDTH = 100


@dataclass(frozen=True, slots=True)
class Loc:
    """A position in an original source file (1-based line and column)."""

    file: str
    line: int
    column: int = 1

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


NOWHERE = Loc("<unknown>", 0, 0)


def read_source_line(file: str, line: int) -> str | None:
    """Return line `line` of `file` without its newline, or None if it cannot be read."""
    try:
        with open(file, "rb") as fh:
            for number, raw in enumerate(fh, start=1):
                if number == line:
                    return raw.decode("utf-8", "replace").rstrip("\r\n")
    except OSError:
        return None
    return None


def caret_snippet(source_line: str | None, column: int) -> str:
    """Format the source line and a caret under `column` (1-based), cutting very long lines."""
    if source_line is None:
        return ""
    text = source_line.expandtabs(1)
    col = max(1, min(column, len(text) + 1))
    start = 0
    if len(text) > _SNIPPET_WIDTH:
        start = max(0, min(col - 1 - _SNIPPET_WIDTH // 2, len(text) - _SNIPPET_WIDTH))
        text = text[start : start + _SNIPPET_WIDTH]
    printable = "".join(ch if ch.isprintable() else "?" for ch in text)
    return f"    {printable}\n    {' ' * (col - 1 - start)}^"


_MAX_MESSAGE = 300


def _shorten(text: str) -> str:
    """Keep messages readable when they quote a huge token (a 10 MB identifier, junk)."""
    if len(text) <= _MAX_MESSAGE + 50:  # +50: an already shortened message stays as it is
        return text
    half = _MAX_MESSAGE // 2
    return f"{text[:half]}...({len(text) - 2 * half} characters)...{text[-half:]}"


class BSDLError(Exception):
    """Any problem with a BSDL scene; carries where it happened and what was expected."""

    kind = "error"

    def __init__(
        self,
        message: str,
        loc: Loc = NOWHERE,
        *,
        expected: tuple[str, ...] = (),
        hint: str | None = None,
        source_line: str | None = None,
    ) -> None:
        message = _shorten(message)
        super().__init__(message)
        self.message = message
        self.loc = loc
        self.expected = expected
        self.hint = hint
        self._source_line = source_line
        self.warnings: tuple = ()

    @property
    def file(self) -> str:
        return self.loc.file

    @property
    def line(self) -> int:
        return self.loc.line

    @property
    def column(self) -> int:
        return self.loc.column

    @property
    def source_line(self) -> str | None:
        if self._source_line is None and self.loc.line > 0:
            self._source_line = read_source_line(self.loc.file, self.loc.line)
        return self._source_line

    def format(self) -> str:
        """The full user-facing message: position, message, snippet with caret, expectations."""
        head = f"{self.loc}: {self.kind}: {self.message}" if self.loc.line else f"{self.kind}: {self.message}"
        parts = [head]
        snippet = caret_snippet(self.source_line, self.loc.column) if self.loc.line else ""
        if snippet:
            parts.append(snippet)
        if self.expected:
            parts.append("    expected one of: " + ", ".join(self.expected))
        if self.hint:
            parts.append("    " + self.hint)
        return "\n".join(parts)

    def __str__(self) -> str:
        return self.format()


class BSDLSyntaxError(BSDLError):
    """The text does not follow the BSDL grammar (or the lexer met something impossible)."""

    kind = "syntax error"


class BSDLPreprocessError(BSDLError):
    """The C preprocessor stage failed (bad directive, missing include, recursion)."""

    kind = "preprocessor error"


class BSDLIncludeError(BSDLPreprocessError):
    """An #include file was not found on the search path, or includes recurse."""

    kind = "include error"


class BSDLFileNotFound(BSDLIncludeError):
    """The scene file itself does not exist."""

    kind = "error"


class BSDLNameError(BSDLError):
    """An unknown specifier, constant, function or namespace."""

    kind = "name error"


class BSDLTypeError(BSDLError):
    """Wrong parameter count or types, or incompatible operands in an expression."""

    kind = "type error"


class BSDLValueError(BSDLError):
    """A parameter has the right type but violates a constraint (degenerate sphere, negative colour)."""

    kind = "value error"


class BSDLStructureError(BSDLError):
    """A child is not accepted by its parent, or a construct is only allowed elsewhere."""

    kind = "structure error"


class BSDLLimitError(BSDLError):
    """The input exceeds a safety limit (nesting depth, size), so it is refused rather than hang."""

    kind = "limit error"


class BSDLUnsupportedError(BSDLError):
    """A construct that parses but that this version cannot turn into geometry yet."""

    kind = "unsupported"


@dataclass(frozen=True, slots=True)
class BSDLWarning:
    """A recoverable problem: the original reported it and went on (usually dropping a specifier)."""

    message: str
    loc: Loc
    category: type[BSDLError] = BSDLError
    hint: str | None = None

    def to_error(self) -> BSDLError:
        """The error that `--strict` raises instead of this warning."""
        return self.category(self.message, self.loc, hint=self.hint)

    def format(self) -> str:
        """User-facing text: position, message and caret snippet."""
        text = self.to_error().format()
        return text.replace(f": {self.category.kind}: ", ": warning: ", 1)


@dataclass(slots=True)
class Diagnostics:
    """Collects warnings during a parse; in strict mode the first warning is raised as an error."""

    strict: bool = False
    warnings: list[BSDLWarning] = field(default_factory=list)
    # Junk input can produce one warning per byte; beyond this many only the count grows.
    limit: int = 1000
    suppressed: int = 0

    def warn(
        self, message: str, loc: Loc, category: type[BSDLError] = BSDLError, hint: str | None = None
    ) -> None:
        """Record a recoverable problem (or raise it when strict)."""
        warning = BSDLWarning(_shorten(message), loc, category, hint)
        if self.strict:
            raise warning.to_error()
        if len(self.warnings) >= self.limit:
            self.suppressed += 1
            return
        self.warnings.append(warning)


def decode_source(data: bytes) -> str:
    """Scene bytes as text: scenes from 1996 are often Latin-1 (German comments); UTF-8 first,
    Latin-1 never fails."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")
