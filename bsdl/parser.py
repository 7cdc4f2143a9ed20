"""parse(path) -> Scene: preprocess, lex, LALR-parse and build in one pass."""

from __future__ import annotations

import os
import threading
from pathlib import Path

from lark import Lark
from lark.exceptions import UnexpectedInput, UnexpectedToken

from . import nodes as n
from .builder import SceneBuilder, SymbolTable
from .errors import BSDLError, BSDLNameError, BSDLSyntaxError, Diagnostics, Loc
from .lexer import BSDLLexer, SourceMap
from .preprocess import preprocess

GRAMMAR = Path(__file__).with_name("grammar.lark")

TERMINAL_NAMES = {
    "NUMBER": "a number", "VECTOR": "a vector", "PARAMS": "a parameter list", "STRING": "a string", "IDENT": "a name", "SCOPE": "a namespace::",
    "DEFINE": "'define'", "CONST": "'const'", "NAMESPACE": "'namespace'", "VERBATIM": "'verbatim'",
    "USING": "'using'", "COMMA": "','", "SEMI": "';'", "LPAR": "'('", "RPAR": "')'", "LBRACE": "'{'",
    "RBRACE": "'}'", "LSQB": "'['", "RSQB": "']'", "PLUS": "'+'", "MINUS": "'-'", "STAR": "'*'",
    "SLASH": "'/'", "$END": "end of input",
}  # fmt: skip


class _ParserPool:
    """One lark parser per nesting level of `file` proxies (a parse may start another)."""

    def __init__(self) -> None:
        self.local = threading.local()

    def get(self, depth: int) -> tuple[Lark, SceneBuilder, BSDLLexer]:
        pool = getattr(self.local, "pool", None)
        if pool is None:
            pool = self.local.pool = []
        while len(pool) <= depth:
            builder = SceneBuilder()
            parser = Lark(GRAMMAR.read_text(), parser="lalr", lexer=BSDLLexer, transformer=builder,
                          maybe_placeholders=False, propagate_positions=False)
            lexer = parser.parser.lexer
            lexer = getattr(lexer, "lexer", lexer)
            pool.append((parser, builder, lexer))
        return pool[depth]


_POOL = _ParserPool()


def parse(path: str | os.PathLike[str], *, strict: bool = False, preprocessor: str = "auto") -> n.Scene:
    """Parse a BSDL 3D scene file into an immutable Scene (raises BSDLError on fatal problems;
    recoverable ones are in `Scene.warnings`, or raised when `strict`)."""
    diagnostics = Diagnostics(strict=strict)
    scene_file = os.fspath(path)
    table = SymbolTable()
    try:
        objects, builder, size, engine = _parse_file(scene_file, table, diagnostics, (), preprocessor)
    except BSDLError as err:
        err.warnings = tuple(diagnostics.warnings)  # what was reported before the fatal problem
        raise
    return n.Scene(scene_file, tuple(objects), tuple(diagnostics.warnings), tuple(builder.includes), engine, size)


def parse_into(path: str, table: SymbolTable, diagnostics: Diagnostics, proxy_stack: tuple[str, ...]) -> list[n.Object]:
    """Parse another file into an existing name table (`file` proxies share the original's table)."""
    objects, _, _, _ = _parse_file(path, table, diagnostics, proxy_stack, "auto")
    return objects


def _parse_file(scene_file: str, table: SymbolTable, diagnostics: Diagnostics, proxy_stack: tuple[str, ...],
                engine: str) -> tuple[list[n.Object], SceneBuilder, int, str]:
    source = preprocess(scene_file, diagnostics, engine)
    source_map = SourceMap(scene_file)
    parser, builder, lexer = _POOL.get(len(proxy_stack))
    builder.reset(source_map, diagnostics, scene_file, table, proxy_stack)
    lexer.source_map, lexer.diagnostics = source_map, diagnostics
    try:
        objects = parser.parse(source.text)
    except UnexpectedInput as exc:
        raise _syntax_error(exc, source_map, source.text) from None
    except RecursionError:
        raise BSDLError("scene too deeply nested to process", Loc(scene_file, 0, 0)) from None
    if builder.missing_using and not proxy_stack:
        first = builder.missing_using[0]
        raise BSDLNameError(
            f"3D keywords used without 'using 3D;' ({len(builder.missing_using)} times): this file looks like a "
            "fragment meant to be #included by a scene that says 'using 3D;'",
            first,
            hint="render the scene that includes it, or add 'using 3D;' at the top",
        )
    return objects, builder, len(source.text), source.engine


def _syntax_error(exc: UnexpectedInput, source_map: SourceMap, text: str) -> BSDLError:
    if isinstance(exc, UnexpectedToken):
        token = exc.token
        expected = sorted({TERMINAL_NAMES.get(t, t) for t in (exc.accepts or exc.expected)})
        if token.type == "$END":
            loc = source_map.locate(max(1, text.count("\n")), 1)
            return BSDLSyntaxError("unexpected end of input (a block or specifier is not finished)", loc,
                                   expected=tuple(expected), hint=_hint(None, expected))
        shown = str(token.value) if token.type != "VECTOR" else "[...]"
        loc = source_map.exact(token.line, token.column, str(token) if token.type != "VECTOR" else "[")
        return BSDLSyntaxError(f"unexpected {TERMINAL_NAMES.get(token.type, token.type)} {shown!r}"
                               if token.type in ("IDENT", "NUMBER", "STRING") else
                               f"unexpected {TERMINAL_NAMES.get(token.type, shown)}", loc,
                               expected=tuple(expected), hint=_hint(token, expected))
    line = getattr(exc, "line", 0) or 0
    return BSDLSyntaxError(str(exc).splitlines()[0], source_map.locate(line, getattr(exc, "column", 1) or 1))


def _hint(token, expected: list[str]) -> str | None:  # noqa: ANN001
    if token is None:
        return "check for a missing '}' or ';'"
    if token.type == "RBRACE" and "a name" in expected:
        return "an empty block {} is not allowed: write ';' instead, or put a specifier inside"
    if token.type == "SEMI" and "a name" in expected:
        return "a stray ';': after '}' at most one ';' may follow"
    if token.type == "COMMA":
        return "a list of two or more parameters needs parentheses: name (a, b);"
    if token.type == "DEFINE" or token.type == "CONST":
        return "define and const are only allowed at top level"
    return None
