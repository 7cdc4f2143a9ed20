"""The BSDL lexer: flex's rules from BSDLLex.l (longest match, then rule order) for lark.

One compiled regex whose alternatives are ordered so that the first alternative that matches
is also the longest flex match (see the comments at each alternative). Positions refer to the
preprocessed text; `SourceMap` turns them into original file, line and column using the
preprocessor's line markers.
"""

from __future__ import annotations

import bisect
import re
from collections.abc import Iterator

from lark.lexer import Lexer

from .errors import BSDLSyntaxError, Diagnostics, Loc, decode_source, read_source_line

KEYWORDS = {"define": "DEFINE", "const": "CONST", "namespace": "NAMESPACE", "verbatim": "VERBATIM", "using": "USING"}
PUNCTUATION = {
    ",": "COMMA", ";": "SEMI", "(": "LPAR", ")": "RPAR", "{": "LBRACE", "}": "RBRACE",
    "[": "LSQB", "]": "RSQB", "+": "PLUS", "-": "MINUS", "*": "STAR", "/": "SLASH",
}  # fmt: skip

_IDENT = r"[.:]?[0-9]*[A-Za-z_][A-Za-z0-9_]*(?:[.:][A-Za-z0-9_]+)*"
_NUM = r"(?:[0-9]+\.[0-9]*(?:[eE][+-]?[0-9]+)?|\.[0-9]+(?:[eE][+-][0-9]+)?|[0-9]+(?:[eE][+-][0-9]+)?)"
_ELEM = rf"(-?)[ \t]*({_NUM})"
_VEC_TEXT = rf"\[[ \t]*-?[ \t]*{_NUM}[ \t]*(?:,[ \t]*-?[ \t]*{_NUM}[ \t]*){{1,2}}\]"
_LIT_ELEM = rf'(?:-?[ \t]*{_NUM}|{_VEC_TEXT}|"[^"\n]*")'
_LIT_ITEM = re.compile(rf'[ \t]*(?:(-?)[ \t]*({_NUM})|(\[[^\]]*\])|"([^"\n]*)")[ \t]*(?:,|\))')
_TOKEN_RE = re.compile(
    "|".join(
        [
            r"(?P<NL>\n)",
            r"(?P<WS>[ \t\r\f\v]+)",
            # A line marker exists only at the start of a line (checked in the loop).
            r"(?P<HASH>\#[^\n]*)",
            r"(?P<COMMENT>//[^\n]*)",
            # Fast path: a literal vector of plain numbers is one token (most tokens of big scenes
            # are vector components). Its value is exactly what the grammar would compute.
            # Fast path: `(a, b, ...)` of two or more literal numbers, vectors or strings: the whole
            # parameter list of most specifiers in big scenes, as one token.
            # Each element is an atomic group: blanks can be split between the adjacent `[ \t]*` in
            # many ways, and without it an unclosed list backtracks exponentially (a hang).
            rf"(?P<PARAMS>\((?>[ \t]*{_LIT_ELEM}[ \t]*)(?:,(?>[ \t]*{_LIT_ELEM}[ \t]*))+\))",
            rf"(?P<VEC3>\[[ \t]*{_ELEM}[ \t]*,[ \t]*{_ELEM}[ \t]*,[ \t]*{_ELEM}[ \t]*\])",
            r"(?P<PUNCT>[,;(){}\[\]+\-*/])",
            # A signed exponent is always longer than the identifier prefix (`1e` of `1e-5`).
            r"(?P<NUMEXP>(?:[0-9]+\.[0-9]*|\.[0-9]+|[0-9]+)[eE][+-][0-9]+)",
            # `X::` is longer than the identifier `X:`, so the scope prefix goes first.
            rf"(?P<SCOPE>(?:{_IDENT})?::)",
            # Identifiers before numbers: on equal length (`1e5`, `.5e3`) flex picks the identifier.
            rf"(?P<IDENT>{_IDENT}[.:]?)",
            r"(?P<NUMBER>(?:[0-9]+\.[0-9]*|\.[0-9]+|[0-9]+)(?:[eE][0-9]+)?)",
            r'(?P<STRING>"[^"\n]*")',
            # A run of characters that cannot start a token is skipped as flex skips each one.
            r'(?P<OTHER>[^\sA-Za-z0-9_.:"\#,;(){}\[\]+\-*/]+|.)',
        ]
    )
)
_VEC3_GROUP = _TOKEN_RE.groupindex["VEC3"]  # 1-based index of VEC3; its inner groups follow
_MARKER_RE = re.compile(r'#\s*(?:line\s+)?(\d+)(?:\s+"((?:[^"\\]|\\.)*)")?')


class Token:
    """A lexed token: its terminal type, its text, its value (the text, or the parsed literal
    for VECTOR and PARAMS) and where it starts in the preprocessed text. Lighter than lark's
    Token (a str subclass), which matters at a million tokens."""

    __slots__ = ("type", "text", "value", "start_pos", "line", "column")

    def __init__(self, type: str, text: str, start_pos: int, line: int, column: int, value: object = None) -> None:
        self.type = type
        self.text = text
        self.value = text if value is None else value
        self.start_pos = start_pos
        self.line = line
        self.column = column

    def __str__(self) -> str:
        return self.text

    def __repr__(self) -> str:
        return f"Token({self.type!r}, {self.text!r}, line={self.line}, column={self.column})"


class SourceMap:
    """Maps lines of the preprocessed text back to (file, line) through the line markers."""

    def __init__(self, main_file: str) -> None:
        # Parallel arrays: from preprocessed line `starts[i]` on, line k is `files[i]`:`bases[i] + k - starts[i]`.
        self.starts: list[int] = [1]
        self.files: list[str] = [main_file]
        self.bases: list[int] = [1]
        self._lines: dict[str, list[str] | None] = {}
        self.text = ""  # the preprocessed text (set by the parser; used to map columns exactly)
        self._out_starts: list[int] | None = None
        self._aligned: dict[tuple, list[int] | bool] = {}

    def add_marker(self, out_line: int, file: str | None, line: int) -> None:
        """Record a marker: the preprocessed line after `out_line` is `line` of `file`."""
        self.starts.append(out_line + 1)
        self.files.append(file if file is not None else self.files[-1])
        self.bases.append(line)

    def locate(self, out_line: int, column: int = 1) -> Loc:
        """The original position of a preprocessed line/column (column as in the output)."""
        i = bisect.bisect_right(self.starts, out_line) - 1
        return Loc(self.files[i], self.bases[i] + out_line - self.starts[i], column)

    def exact(self, out_line: int, column: int, text: str | None) -> Loc:
        """Like `locate`, but with the column in the original line: cpp removes comments and
        squeezes blanks, so the preprocessed line is aligned with the original one."""
        loc = self.locate(out_line, column)
        aligned = self._align(out_line, column, loc)
        if aligned is not None:
            return Loc(loc.file, loc.line, aligned)
        return self._nearest(loc, text or "")

    def refine(self, loc: Loc, text: str) -> Loc:
        """The exact column of a position whose column is still the preprocessed one."""
        out_line = self._output_line(loc)
        if out_line is not None:
            aligned = self._align(out_line, loc.column, loc)
            if aligned is not None:
                return Loc(loc.file, loc.line, aligned)
        return self._nearest(loc, text)

    def _output_line(self, loc: Loc) -> int | None:
        for i in range(len(self.starts) - 1, -1, -1):
            if self.files[i] == loc.file and self.bases[i] <= loc.line:
                out = self.starts[i] + loc.line - self.bases[i]
                if i + 1 >= len(self.starts) or out < self.starts[i + 1]:
                    return out
        return None

    def _output_text(self, out_line: int) -> str | None:
        """Line `out_line` of the preprocessed text."""
        if not self.text:
            return None
        if self._out_starts is None:
            starts = [0]
            find = self.text.find
            pos = find("\n")
            while pos >= 0:
                starts.append(pos + 1)
                pos = find("\n", pos + 1)
            self._out_starts = starts
        if not 1 <= out_line <= len(self._out_starts):
            return None
        start = self._out_starts[out_line - 1]
        end = self.text.find("\n", start)
        return self.text[start:] if end < 0 else self.text[start:end]

    def _align(self, out_line: int, column: int, loc: Loc) -> int | None:
        """The original column of preprocessed column `column` (see `_alignment`)."""
        key = (out_line, loc.file, loc.line)
        cached = self._aligned.get(key)
        if cached is None:
            cached = self._alignment(out_line, loc)
            if len(self._aligned) > 64:
                self._aligned.clear()
            self._aligned[key] = cached
        if cached is False or not 1 <= column <= len(cached):
            return None
        mapped = cached[column - 1]
        return None if mapped < 0 else mapped + 1

    def _alignment(self, out_line: int, loc: Loc) -> list[int] | bool:
        """For each preprocessed column the original one (-1 for blanks), by walking both lines:
        blanks are skipped on both sides and comments in the original; every other character
        must agree (strings verbatim). False if they do not (a macro expansion, a comment that
        spans lines): then the nearest occurrence is used instead."""
        out = self._output_text(out_line)
        orig = self.source_line(loc.file, loc.line)
        if out is None or orig is None:
            return False
        mapping = [-1] * (len(out) + 1)
        i = j = 0
        n_out, n_orig = len(out), len(orig)
        blanks = " \t\r\f\v"
        while True:
            while i < n_out and out[i] in blanks:
                i += 1
            while True:
                while j < n_orig and orig[j] in blanks:
                    j += 1
                if orig.startswith("/*", j):
                    close = orig.find("*/", j + 2)
                    if close < 0:
                        return False
                    j = close + 2
                else:
                    break
            mapping[i] = j
            if i >= n_out:
                return mapping
            if j >= n_orig or out[i] != orig[j]:
                return False
            if out[i] == '"':
                close_out, close_orig = out.find('"', i + 1), orig.find('"', j + 1)
                if close_out < 0 or close_orig < 0 or out[i:close_out] != orig[j:close_orig]:
                    return False
                for k in range(close_out - i + 1):
                    mapping[i + k] = j + k
                i, j = close_out + 1, close_orig + 1
                continue
            i += 1
            j += 1

    def _nearest(self, loc: Loc, text: str) -> Loc:
        """Fallback: the occurrence of `text` nearest the column in the original line."""
        line = self.source_line(loc.file, loc.line)
        if line is None or not text:
            return loc
        # The occurrences nearest the column on either side (earlier one on a tie); searching
        # outwards keeps this cheap on long generated lines with many equal tokens.
        pos = max(loc.column - 1, 0)
        before = line.rfind(text, 0, pos - 1 + len(text)) if pos > 0 else -1
        after = line.find(text, pos)
        if before < 0 and after < 0:
            return loc
        best = before if before >= 0 and (after < 0 or pos - before <= after - pos) else after
        return Loc(loc.file, loc.line, best + 1)

    def source_line(self, file: str, line: int) -> str | None:
        """Line `line` of original file `file` (cached)."""
        if file not in self._lines:
            try:
                with open(file, "rb") as fh:
                    self._lines[file] = decode_source(fh.read()).split("\n")
            except OSError:
                self._lines[file] = None
        lines = self._lines[file]
        if lines is None or not 1 <= line <= len(lines):
            return read_source_line(file, line)
        return lines[line - 1].rstrip("\r")


def literal_values(text: str) -> tuple:
    """The values of a PARAMS token's text `(a, [x, y, z], "s", ...)`."""
    values: list = []
    for m in _LIT_ITEM.finditer(text, 1):
        sign, number, vector, string = m.groups()
        if number is not None:
            values.append(-float(number) if sign else float(number))
        elif vector is not None:
            values.append(tuple(_signed(x) for x in vector[1:-1].split(",")))
        else:
            values.append(string)
    return tuple(values)


def _signed(text: str) -> float:
    text = text.strip()
    if text.startswith("-"):
        return -float(text[1:].strip())
    return float(text)


def literal_separator_offset(text: str, index: int) -> int:
    """Column offset, within a PARAMS token, of the separator before element `index`
    (the opening parenthesis for element 0)."""
    depth, seen, in_string = 0, 0, False
    for i, ch in enumerate(text):
        if ch == '"':
            in_string = not in_string
        elif in_string:
            continue
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        if i == 0 or (ch == "," and depth == 0 and not in_string):
            if seen == index:
                return i
            seen += 1
    return 0


def _unescape_marker_name(name: str) -> str:
    # cpp escapes backslashes and quotes in marker file names.
    return re.sub(r"\\(.)", r"\1", name)


def tokenize(text: str, source_map: SourceMap, diagnostics: Diagnostics) -> Iterator[Token]:
    """Yield lark Tokens for the preprocessed `text`; line numbers are those of `text`."""
    line = 1
    line_start = 0
    keywords = KEYWORDS
    punctuation = PUNCTUATION
    skipped: dict[str, int] = {}
    for m in _TOKEN_RE.finditer(text):
        kind = m.lastgroup
        if kind == "WS" or kind == "COMMENT":
            continue
        if kind == "NL":
            line += 1
            line_start = m.end()
            continue
        start = m.start()
        value = m.group()
        if kind == "PARAMS":
            yield Token("PARAMS", value, start, line, start - line_start + 1, literal_values(value))
        elif kind == "VEC3":
            g = m.groups()
            # groups: per element (sign, number); offset of the VEC3 group's inner groups
            base = _VEC3_GROUP
            vector = (
                -float(g[base + 1]) if g[base] else float(g[base + 1]),
                -float(g[base + 3]) if g[base + 2] else float(g[base + 3]),
                -float(g[base + 5]) if g[base + 4] else float(g[base + 5]),
            )
            yield Token("VECTOR", value, start, line, start - line_start + 1, vector)
        elif kind == "PUNCT":
            yield Token(punctuation[value], value, start, line, start - line_start + 1)
        elif kind == "IDENT":
            yield Token(keywords.get(value, "IDENT"), value, start, line, start - line_start + 1)
        elif kind == "NUMBER" or kind == "NUMEXP":
            yield Token("NUMBER", value, start, line, start - line_start + 1)
        elif kind == "SCOPE":
            yield Token("SCOPE", value[:-2], start, line, start - line_start + 1)
        elif kind == "STRING":
            yield Token("STRING", value[1:-1], start, line, start - line_start + 1)
        elif kind == "HASH" and start == line_start:
            marker = _MARKER_RE.match(value)
            if marker:
                name = marker.group(2)
                source_map.add_marker(line, _unescape_marker_name(name) if name is not None else None, int(marker.group(1)))
            # Other `#` lines (#pragma, #ident) carry nothing for us.
        else:
            # flex's catch-all rule: the original skipped these silently (`fov = 60;` is `fov 60;`).
            char = value[0]
            count = skipped.get(char, 0)
            skipped[char] = count + 1
            if count < 3:
                loc = source_map.exact(line, start - line_start + 1, char)
                diagnostics.warn(f"character {char!r} ignored (the original lexer skips it)", loc, BSDLSyntaxError)


class BSDLLexer(Lexer):
    """The lexer class lark needs to build its LALR tables. Parsing never goes through it: the
    parser's own driver (parser._LALRDriver) feeds the tables with `tokenize` directly."""

    __future_interface__ = 1

    def __init__(self, lexer_conf) -> None:  # noqa: ANN001 - lark's signature
        pass

    def lex(self, lexer_state, parser_state) -> Iterator[Token]:  # noqa: ANN001
        raise RuntimeError("BSDL scenes are tokenized by bsdl.lexer.tokenize and parsed by bsdl.parser.parse")
