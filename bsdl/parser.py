"""parse(path) -> Scene: preprocess, lex, LALR-parse and build in one pass (or, where nothing
it depends on changed, the scene from the persistent cache, bsdl.cache).

The parser owns loading other files: `#include` goes through the preprocessor, and a `file`
proxy's scene is parsed here too, through the loader handed to the builder at reset, with the
caller's options (preprocessor; strictness through the shared diagnostics)."""

from __future__ import annotations

import functools
import itertools
import os
import threading
from pathlib import Path
from typing import TYPE_CHECKING

from . import cache as scene_cache
from .errors import BSDLError, BSDLNameError, BSDLSyntaxError, Diagnostics, Loc
from .nodes import Object, Scene
from .preprocess import PreprocessedSource, preprocess

# lark, the lexer and the builder are imported where a parse needs them, not here: a scene
# found in the cache is returned without them (they are most of `import bsdl`'s 0.2 s).
if TYPE_CHECKING:
    from lark import Lark

    from .builder import SceneBuilder, SymbolTable
    from .lexer import SourceMap, Token

GRAMMAR = Path(__file__).with_name("grammar.lark")

TERMINAL_NAMES = {
    "NUMBER": "a number", "VECTOR": "a vector", "PARAMS": "a parameter list", "STRING": "a string", "IDENT": "a name", "SCOPE": "a namespace::",
    "DEFINE": "'define'", "CONST": "'const'", "NAMESPACE": "'namespace'", "VERBATIM": "'verbatim'",
    "USING": "'using'", "COMMA": "','", "SEMI": "';'", "LPAR": "'('", "RPAR": "')'", "LBRACE": "'{'",
    "RBRACE": "'}'", "LSQB": "'['", "RSQB": "']'", "PLUS": "'+'", "MINUS": "'-'", "STAR": "'*'",
    "SLASH": "'/'", "$END": "end of input",
}  # fmt: skip


class UnexpectedToken(Exception):
    """The LALR loop met a token the grammar does not allow here."""

    def __init__(self, token: Token, accepts: set[str]) -> None:
        super().__init__(token.type)
        self.token = token
        self.accepts = accepts


class _LALRDriver:
    """Runs lark's LALR(1) tables and tree-builder callbacks with a specialised loop.

    lark compiles grammar.lark into the parse table and the callbacks (with its child filters
    for `?rule` inlining and aliases); this loop is the same shift/reduce machine as lark's
    `ParserState.feed_token`, minus the per-token generality we do not use (token callbacks,
    interactive parsing), which makes the parse about twice as fast."""

    def __init__(self, lark_parser: Lark) -> None:
        from lark.parsers.lalr_analysis import Shift

        inner = lark_parser.parser.parser.parser
        table = inner.parse_table
        callbacks = inner.callbacks
        self.start = table.start_states["start"]
        self.end = table.end_states["start"]
        reduce_info: dict = {}
        self.states: dict[int, dict[str, tuple]] = {}
        for state, row in table.states.items():
            compiled = {}
            for symbol, (action, arg) in row.items():
                if action is Shift:
                    compiled[symbol] = (True, arg)
                else:
                    info = reduce_info.get(arg)
                    if info is None:
                        info = reduce_info[arg] = (len(arg.expansion), callbacks[arg], arg.origin.name)
                    compiled[symbol] = (False, info)
            self.states[state] = compiled

    def accepts(self, state_stack: list[int]) -> set[str]:
        """Terminals that can really come next (LALR rows also hold merged lookaheads that a
        reduction would reject; each candidate is checked by simulating its reductions)."""
        result = set()
        for terminal in self.states[state_stack[-1]]:
            if not terminal.isupper():
                continue
            stack = list(state_stack)
            while True:
                act = self.states[stack[-1]].get(terminal)
                if act is None:
                    break
                if act[0] or terminal == "$END" and stack[-1] == self.end:
                    result.add(terminal)
                    break
                size, _, origin = act[1]
                if size:
                    del stack[-size:]
                stack.append(self.states[stack[-1]][origin][1])
                if terminal == "$END" and stack[-1] == self.end:
                    result.add(terminal)
                    break
        return result

    def parse(self, tokens):  # noqa: ANN001, ANN201 - lark tokens in, the start rule's value out
        from .lexer import Token

        states = self.states
        state_stack = [self.start]
        value_stack: list = []
        end = self.end
        for token in itertools.chain(tokens, (Token("$END", "", 0, 1, 1),)):
            ttype = token.type
            while True:
                row = states[state_stack[-1]]
                act = row.get(ttype)
                if act is None:
                    raise UnexpectedToken(token, self.accepts(state_stack))
                if act[0]:
                    state_stack.append(act[1])
                    value_stack.append(token)
                    break
                size, callback, origin = act[1]
                if size:
                    children = value_stack[-size:]
                    del state_stack[-size:]
                    del value_stack[-size:]
                else:
                    children = []
                value_stack.append(callback(children))
                state_stack.append(states[state_stack[-1]][origin][1])
                if ttype == "$END" and state_stack[-1] == end:
                    return value_stack[-1]
        raise AssertionError("the LALR loop ended without accepting")


class _ParserPool:
    """One lark parser per nesting level of `file` proxies (a parse may start another)."""

    def __init__(self) -> None:
        self.local = threading.local()

    def get(self, depth: int) -> tuple[_LALRDriver, SceneBuilder]:
        from lark import Lark

        from .builder import SceneBuilder
        from .lexer import BSDLLexer

        pool = getattr(self.local, "pool", None)
        if pool is None:
            pool = self.local.pool = []
        while len(pool) <= depth:
            builder = SceneBuilder()
            parser = Lark(GRAMMAR.read_text(), parser="lalr", lexer=BSDLLexer, transformer=builder,
                          maybe_placeholders=False, propagate_positions=False)
            pool.append((_LALRDriver(parser), builder))
        return pool[depth]


_POOL = _ParserPool()


def parse(path: str | os.PathLike[str], *, strict: bool = False, preprocessor: str = "auto",
          cache: bool | None = None, expand: bool = True) -> Scene:
    """Parse a BSDL 3D scene file into an immutable Scene (raises BSDLError on fatal problems;
    recoverable ones are in `Scene.warnings`, or raised when `strict`).

    `cache`: reuse the scene from the persistent cache (bsdl.cache) when nothing it depends on
    changed; None means on unless RENDER_ANIM_NO_CACHE=1, False never touches the cache folder.
    `expand=False` stops after the language: the building system's parts stay BuildingPart
    nodes (for tests and tools of the language itself; such scenes are not cached)."""
    diagnostics = Diagnostics(strict=strict)
    scene_file = os.fspath(path)
    store = scene_cache.open_cache(cache) if expand else None
    try:
        # Preprocessed once: the text is part of the cache key and, on a miss, what is parsed.
        source = preprocess(scene_file, diagnostics, preprocessor)
        key = None
        if store is not None:
            key = store.key(scene_file, source, strict=strict, preprocessor=preprocessor)
            cached = store.load(key) if key is not None else None
            if cached is not None:
                return cached
        from .builder import SymbolTable

        units: list[scene_cache.ParsedUnit] = []
        objects, builder, size, engine = _parse_file(scene_file, SymbolTable(), diagnostics, (), preprocessor,
                                                     source=source, record=units)
    except BSDLError as err:
        err.warnings = tuple(diagnostics.warnings)  # what was reported before the fatal problem
        raise
    scene = Scene(scene_file, tuple(objects), tuple(diagnostics.warnings), tuple(builder.includes), engine, size)
    if not expand:
        return scene
    try:
        scene = model(scene, strict=strict)
    except BSDLError as err:
        err.warnings = tuple(diagnostics.warnings)
        raise
    if store is not None and key is not None:
        store.save(key, scene, units)
    return scene


def model(scene: Scene, *, strict: bool = False) -> Scene:
    """The frame-independent modelling steps after the parse (the building system's expansion),
    done once per scene; a scene without such constructs comes back as the same object."""
    from .building import expand_buildings

    return expand_buildings(scene, strict=strict)


def _parse_proxy(path: str, table: SymbolTable, diagnostics: Diagnostics, proxy_stack: tuple[str, ...], *,
                 engine: str, record: list[scene_cache.ParsedUnit] | None = None) -> list[Object]:
    """The builder's FileLoader: parse a `file` proxy's scene into the including file's name table
    (as in the original), with its diagnostics and the preprocessor the caller chose."""
    objects, _, _, _ = _parse_file(path, table, diagnostics, proxy_stack, engine, record=record)
    return objects


def _parse_file(scene_file: str, table: SymbolTable, diagnostics: Diagnostics, proxy_stack: tuple[str, ...],
                engine: str, *, source: PreprocessedSource | None = None,
                record: list[scene_cache.ParsedUnit] | None = None) -> tuple[list[Object], SceneBuilder, int, str]:
    """Parse one file (preprocessing it unless `source` is given); `record` collects what each
    parsed file read, for the cache's dependency check."""
    from lark.exceptions import UnexpectedInput

    from .lexer import SourceMap, tokenize

    if source is None:
        source = preprocess(scene_file, diagnostics, engine)
    source_map = SourceMap(scene_file)
    source_map.text = source.text
    parser, builder = _POOL.get(len(proxy_stack))
    loader = functools.partial(_parse_proxy, engine=engine, record=record)
    builder.reset(source_map, diagnostics, scene_file, table, proxy_stack, loader)
    try:
        objects = parser.parse(tokenize(source.text, source_map, diagnostics))
    except (UnexpectedToken, UnexpectedInput) as exc:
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
    if record is not None:
        record.append(scene_cache.ParsedUnit(scene_file, source.text, tuple(source_map.files)))
    return objects, builder, len(source.text), source.engine


def _syntax_error(exc: Exception, source_map: SourceMap, text: str) -> BSDLError:
    if isinstance(exc, UnexpectedToken):
        token = exc.token
        expected = sorted({TERMINAL_NAMES.get(t, t) for t in exc.accepts})
        if token.type == "$END":
            loc = source_map.locate(max(1, text.count("\n")), 1)
            return BSDLSyntaxError("unexpected end of input (a block or specifier is not finished)", loc,
                                   expected=tuple(expected), hint=_hint(None, expected))
        shown = str(token.value) if token.type != "VECTOR" else "[...]"
        loc = source_map.exact(token.line, token.column, str(token) if token.type != "VECTOR" else "[")
        return BSDLSyntaxError(f"unexpected {TERMINAL_NAMES.get(token.type, token.type)} {shown!r}"
                               if token.type in ("IDENT", "NUMBER", "STRING") else
                               f"unexpected {TERMINAL_NAMES.get(token.type, shown)}", loc,
                               expected=tuple(expected), hint=_hint(token, expected, _previous_char(text, token)))
    line = getattr(exc, "line", 0) or 0
    return BSDLSyntaxError(str(exc).splitlines()[0], source_map.locate(line, getattr(exc, "column", 1) or 1))


def _previous_char(text: str, token) -> str:  # noqa: ANN001
    i = getattr(token, "start_pos", 0) or 0
    while i > 0 and text[i - 1].isspace():
        i -= 1
    return text[i - 1] if i > 0 else ""


def _hint(token, expected: list[str], before: str = "") -> str | None:  # noqa: ANN001
    if token is None:
        return "check for a missing '}' or ';'"
    if token.type == "RBRACE" and before == "{":
        return "an empty block {} is not allowed: write ';' instead, or put a specifier inside"
    if token.type == "RBRACE":
        return "this '}' closes no block: check the braces above"
    if token.type == "SEMI" and before in (";", "}"):
        return "a stray ';': after '}' at most one ';' may follow"
    if token.type == "COMMA":
        return "a list of two or more parameters needs parentheses: name (a, b);"
    if token.type == "DEFINE" or token.type == "CONST":
        return "define and const are only allowed at top level"
    return None
