"""The builder's machinery: the lark Transformer, the symbol table, the keyword registry.

`SceneBuilder` holds the lark callbacks for names, values, heads, blocks and top-level
definitions; a reduced specifier whose entry is a keyword is checked against the keyword's
signatures (`_check_params`), its children applied in source order (`_Children`) and handed to
the function that `builds(...)` registered for it in `BUILDERS`. Those functions live in the
family modules of this package; the helpers they share (`_common`, `_obj`, `_param_loc`, ...)
are here.
"""

from __future__ import annotations

import difflib
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

from lark import Transformer

from ..errors import (
    BSDLError,
    BSDLLimitError,
    BSDLNameError,
    BSDLStructureError,
    BSDLTypeError,
    BSDLUnsupportedError,
    BSDLValueError,
    Diagnostics,
    Loc,
)
from ..keywords import GLOBAL, KEYWORDS, THREE_D, AttrSpec, KeywordSpec
from ..lexer import SourceMap, Token, literal_separator_offset
from ..nodes import (
    IDENTITY,
    Action,
    Checker,
    Instance,
    Mat4,
    Material,
    Node,
    Object,
    PolygonMapper,
    Shader,
    TextureList,
    Vec3,
    Viewing,
)
from ..signatures import TYPE_NAMES, Signature, convert, count_message
from ..values import (
    BUILTINS,
    Builtin,
    Drand48,
    ExpressionError,
    Value,
    binary,
    format_value,
    make_vector,
    negate,
    type_name,
)
from .matrices import then

# The textures whose copy constructors in the original do not copy their base part, and so lose
# their own transforms when a `define`d one is used (booga-shading.md §5); the others' transforms
# do not matter (no texture space).
_COPIES_DROP_TRANSFORMS = (Checker, Shader, PolygonMapper, TextureList)
# Real scenes nest a few dozen levels; the limit keeps every later (recursive) pass safe.
MAX_NESTING = 256
EPS = 1e-5


@dataclass(frozen=True, slots=True)
class Definition:
    """A `define`d thing: an object (shared, instanced at each use) or a copied value."""

    name: str
    namespace: str
    role: str
    value: Any
    loc: Loc


@dataclass(frozen=True, slots=True)
class ConstantEntry:
    name: str
    value: Value
    loc: Loc


Entry = KeywordSpec | AttrSpec | Definition | ConstantEntry | Builtin


@dataclass(slots=True)
class Item:
    """What a reduced specifier hands to its parent."""

    role: str  # object, material, transform, viewing, action, name, precision, attr, using
    value: Any
    keyword: str
    loc: Loc
    values: tuple = ()
    items: list[Item] = field(default_factory=list)


@dataclass(slots=True)
class Scope:
    """An open block: its namespace and the specifier (as written) that owns it."""

    namespace: str
    owner: str | None
    owner_entry: Entry | None
    dead: bool = False  # inside a specifier that is dropped: its children are not reported again


@dataclass(slots=True)
class Head:
    """A reduced specifier name with its parameters. `loc` is the fast position (cpp squeezes
    blanks, so its column may be a little off); warnings use the exact `where`."""

    written: str
    namespace: str | None
    entry: Entry | None
    loc: Loc
    params: list[Value]
    param_tokens: list[Token]
    token: Token
    builder: SceneBuilder
    lookup_error: str | None = None
    suggestion: str | None = None

    @property
    def where(self) -> Loc:
        return self.builder.loc(self.token)


class SymbolTable:
    """BOOGA's process-wide name table: namespaces, keywords, attributes, definitions, constants."""

    def __init__(self) -> None:
        self.namespaces: set[str] = {GLOBAL, THREE_D, "2D"}
        self.entries: dict[tuple[str, str], Entry] = {}
        for name, builtin in BUILTINS.items():
            self.entries[(GLOBAL, name)] = builtin
        for name, spec in KEYWORDS.items():
            self.entries[(THREE_D, name)] = spec
            attr_ns = f"{THREE_D}::{name}"
            self.namespaces.add(attr_ns)
            for attr_name, attr in spec.attrs.items():
                self.entries[(attr_ns, attr_name)] = attr

    def names_in(self, namespace: str) -> list[str]:
        return [name for (ns, name) in self.entries if ns == namespace]


class FileLoader(Protocol):
    """Parses the scene file a `file` proxy names into the including parse's name table, reporting
    to its diagnostics, with the caller's options (the parser implements it: bsdl.parser)."""

    def __call__(self, path: str, table: SymbolTable, diagnostics: Diagnostics,
                 proxy_stack: tuple[str, ...]) -> list[Object]: ...


def _ns_label(namespace: str) -> str:
    return f"{namespace}::"


# The children an attribute's block accepts (attribute spec `block` -> item roles).
_BLOCK_ROLES = {"material": ("material",), "object": ("object",), "curve": ("object",), "nurbs": ("object",)}


class SceneBuilder(Transformer):
    """The lark callbacks. One instance per parse (it holds the scopes and the symbol table)."""

    def __init__(self) -> None:
        super().__init__(visit_tokens=False)
        self.reset(SourceMap("<none>"), Diagnostics(), "<none>")

    def reset(self, source_map: SourceMap, diagnostics: Diagnostics, scene_file: str,
              table: SymbolTable | None = None, proxy_stack: tuple[str, ...] = (),
              load_file: FileLoader | None = None) -> None:
        """Start a new parse (lark binds the callbacks once, so the builder is reused);
        `load_file` parses the files that `file` proxies name (None: they are not loaded)."""
        self.load_file = load_file
        self.source_map = source_map
        self.diagnostics = diagnostics
        self.scene_file = scene_file
        self.scene_dir = str(Path(scene_file).parent)
        self.table = table or SymbolTable()
        self.scopes: list[Scope] = [Scope(GLOBAL, None, None)]
        self.rand = Drand48()
        self.proxy_stack = proxy_stack + (os.path.abspath(scene_file),)
        self.includes: list[str] = []
        self.defined_copies: dict[int, tuple[Definition, Material]] = {}  # see _marked_copy
        # 3D keywords met in the global namespace: the scene lacks `using 3D;` (an #include fragment).
        self.missing_using: list[Loc] = []

    # ------------------------------------------------------------------ locations and reports

    def loc(self, token: Token) -> Loc:
        """Exact original position of a token (for messages)."""
        return self.source_map.exact(token.line, token.column, str(token))

    def fast_loc(self, token: Token) -> Loc:
        """Original file and line of a token, column as in the preprocessed text (for nodes)."""
        return self.source_map.locate(token.line, token.column)

    def warn(self, message: str, loc: Loc, category: type[BSDLError] = BSDLError, hint: str | None = None) -> None:
        if self.scopes[-1].dead:
            return
        self.diagnostics.warn(message, loc, category, hint)

    def warn_at(self, message: str, item: Item | Node, category: type[BSDLError] = BSDLError,
                hint: str | None = None) -> None:
        """Warn at a built item or node, finding the exact column of its keyword."""
        self.warn(message, self.source_map.refine(item.loc, item.keyword), category, hint)

    # ------------------------------------------------------------------------------ names

    def plain_name(self, children: list) -> tuple[str | None, Token]:
        return (None, children[0])

    def scoped_name(self, children: list) -> tuple[str | None, Token]:
        return (str(children[0]), children[1])

    def _lookup(self, scope_prefix: str | None, ident: str, in_block: bool) -> tuple[Entry | None, str | None, str]:
        """Resolve a specifier name (reference 4.1); returns (entry, namespace found in, searched text)."""
        current = self.scopes[-1]
        ns = current.namespace if scope_prefix is None else scope_prefix
        entries = self.table.entries
        entry = entries.get((ns, ident))
        if entry is not None:
            return entry, ns, ""
        entry = entries.get((GLOBAL, ident))
        if entry is not None:
            return entry, GLOBAL, ""
        if in_block and current.owner is not None:
            attr_ns = f"{current.namespace}::{current.owner}"
            entry = entries.get((attr_ns, ident))
            if entry is not None:
                return entry, attr_ns, ""
        return None, None, f"{_ns_label(ns)}, ::"

    def _suggest(self, ident: str, scope_prefix: str | None, include_constants: bool = False) -> str | None:
        if len(ident) > 64:
            return None  # no keyword is that long; difflib on junk would only cost time
        current = self.scopes[-1]
        ns = current.namespace if scope_prefix is None else scope_prefix
        pool = set(self.table.names_in(ns)) | set(self.table.names_in(GLOBAL))
        if current.owner is not None:
            pool |= set(self.table.names_in(f"{current.namespace}::{current.owner}"))
        if ns == GLOBAL:
            # A missing `using 3D;` is the commonest cause of unknown keywords.
            if ident in KEYWORDS:
                return f"'{ident}' is a 3D keyword: add 'using 3D;' at the top of the scene, or write 3D::{ident}"
        if not include_constants:
            # Suggest only things that can be specifiers (not constants or functions).
            pool = {p for p in pool
                    if not isinstance(self.table.entries.get((ns, p)) or self.table.entries.get((GLOBAL, p)),
                                      (ConstantEntry, Builtin))}
        close = difflib.get_close_matches(ident, sorted(pool), n=1, cutoff=0.6)
        return f"did you mean '{close[0]}'?" if close else None

    # ------------------------------------------------------------------------------ values

    def number(self, children: list) -> float:
        return float(children[0].text)

    def vector_literal(self, children: list) -> tuple:
        return children[0].value

    def string(self, children: list) -> str:
        return str(children[0])

    def vector(self, children: list) -> Value:
        items = children[1:-1:2]
        value, error = make_vector(items)
        if error:
            self.warn(error, self.loc(children[0]), BSDLTypeError)
        return value

    def paren(self, children: list) -> Value:
        return children[1]

    def _binary(self, op: str, children: list) -> Value:
        try:
            return binary(op, children[0], children[2])
        except ExpressionError as exc:
            # The original printed "Fatal Error: [Value::operator+] ..." and exited.
            raise BSDLTypeError(str(exc), self.loc(children[1]), hint="the original renderer aborts here too") from None

    def add(self, children: list) -> Value:
        return self._binary("+", children)

    def sub(self, children: list) -> Value:
        return self._binary("-", children)

    def mul(self, children: list) -> Value:
        return self._binary("*", children)

    def div(self, children: list) -> Value:
        if isinstance(children[2], float) and children[2] == 0.0 and isinstance(children[0], float):
            self.warn("division by zero", self.loc(children[1]), BSDLValueError)
        return self._binary("/", children)

    def neg(self, children: list) -> Value:
        try:
            return negate(children[1])
        except ExpressionError as exc:
            raise BSDLTypeError(str(exc), self.loc(children[0])) from None

    def constref(self, children: list) -> Value:
        scope_prefix, ident = children[0]
        current = self.scopes[-1]
        ns = current.namespace if scope_prefix is None else scope_prefix
        entry = self.table.entries.get((ns, str(ident))) or self.table.entries.get((GLOBAL, str(ident)))
        if isinstance(entry, ConstantEntry):
            return entry.value
        loc = self.loc(ident)
        if entry is None:
            if _looks_like_exponent(str(ident)):
                self.warn(f"{ident} is an identifier, not a number (the original lexer reads an exponent "
                          "without sign as a name); it counts as 0", loc, BSDLNameError,
                          hint=f"write {str(ident).replace('e', 'e+').replace('E', 'E+')}")
            else:
                self.warn(f"unknown constant {ident} in namespaces {_ns_label(ns)}, ::", loc, BSDLNameError,
                          hint=self._suggest_constant(str(ident), ns))
        else:
            self.warn(f"{ident} not a value", loc, BSDLNameError)
        return 0.0

    def _suggest_constant(self, ident: str, ns: str) -> str | None:
        pool = [name for (space, name), e in self.table.entries.items()
                if space in (ns, GLOBAL) and isinstance(e, ConstantEntry)]
        close = difflib.get_close_matches(ident, pool, n=1, cutoff=0.6)
        return f"did you mean '{close[0]}'?" if close else None

    def call_literal(self, children: list) -> Value:
        return self.call([children[0], None, *[x for v in children[1].value for x in (v, None)]])

    def call(self, children: list) -> Value:
        scope_prefix, ident = children[0]
        args = children[2:-1:2]
        current = self.scopes[-1]
        ns = current.namespace if scope_prefix is None else scope_prefix
        entry = self.table.entries.get((ns, str(ident))) or self.table.entries.get((GLOBAL, str(ident)))
        loc = self.loc(ident)
        if not isinstance(entry, Builtin):
            close = difflib.get_close_matches(str(ident), sorted(BUILTINS), n=1, cutoff=0.6)
            self.warn(f"unknown function {ident} in namespaces {_ns_label(ns)}, ::", loc, BSDLNameError,
                      hint=f"did you mean '{close[0]}'?" if close else "functions: " + ", ".join(BUILTINS))
            return 0.0
        if len(args) != entry.arity:
            self.warn(f"function {ident}: {entry.arity} parameter(s) required, {len(args)} provided", loc, BSDLTypeError)
            return 0.0
        reals = [convert(a, "R") for a in args]
        if any(r is None for r in reals):
            bad = next(i for i, r in enumerate(reals) if r is None)
            self.warn(f"function {ident}: expecting Real value as {bad + 1}. parameter, got {type_name(args[bad])}",
                      loc, BSDLTypeError)
            return 0.0
        if entry.name == "rand":
            return self.rand()
        try:
            return float(entry.fn(*reals))
        except (ValueError, OverflowError) as exc:
            self.warn(f"function {ident}: {exc}", loc, BSDLValueError)
            return 0.0

    # ------------------------------------------------------------------------------ heads

    def head(self, children: list) -> Head:
        return self._open(children[0], [], [])

    def head_value(self, children: list) -> Head:
        (_, ident) = children[0]
        return self._open(children[0], [children[1]], [ident])

    def head_list(self, children: list) -> Head:
        return self._open(children[0], children[2:-1:2], children[1:-1:2])

    def head_literal(self, children: list) -> Head:
        token = children[1]
        return self._open(children[0], list(token.value), [token] * len(token.value))

    def _open(self, name: tuple[str | None, Token], params: list[Value], param_tokens: list[Token]) -> Head:
        scope_prefix, ident = name
        written = str(ident)
        loc = self.fast_loc(ident)
        if len(self.scopes) > MAX_NESTING:
            raise BSDLLimitError(f"blocks nested more than {MAX_NESTING} deep", self.loc(ident))
        entry, found_ns, searched = self._lookup(scope_prefix, written, len(self.scopes) > 1)
        head = Head(written, found_ns, entry, loc, params, param_tokens, ident, self)
        if entry is None:
            head.lookup_error = f"unknown specifier {written} in namespaces {searched}"
            head.suggestion = self._suggest(written, scope_prefix)
        # The block's names resolve in the namespace of the specifier's own name; attributes and
        # globals keep the current namespace (so `even { phong {...} }` finds 3D::phong).
        block_ns = self.scopes[-1].namespace
        if found_ns is not None and found_ns != GLOBAL and "::" not in found_ns:
            block_ns = found_ns
        self.scopes.append(Scope(block_ns, written, entry, self.scopes[-1].dead or entry is None))
        if entry is None and scope_prefix is None and self.scopes[-2].namespace == GLOBAL and written in KEYWORDS:
            self.missing_using.append(head.where)
        return head

    # ------------------------------------------------------------------------------ bodies

    def empty_body(self, children: list) -> list[Item]:
        return []

    def block(self, children: list) -> list[Item]:
        end = -2 if isinstance(children[-1], Token) and children[-1].type == "SEMI" else -1
        return [c for c in children[1:end] if c is not None]

    def using(self, children: list) -> Item:
        self.scopes[-1].namespace = str(children[1])
        return Item("using", None, "using", self.loc(children[0]))

    def verbatim(self, children: list) -> None:
        scope_prefix, ident = children[0]
        self.warn("verbatim not yet implemented", self.loc(ident), BSDLUnsupportedError)
        return None

    def specifier(self, children: list) -> Item | None:
        head: Head = children[0]
        body: list[Item] = children[1]
        self.scopes.pop()
        if head.entry is None:
            self.warn(head.lookup_error or "unknown specifier", head.where, BSDLNameError, hint=head.suggestion)
            return None
        try:
            return self._make(head, body)
        except _Rejected as rejected:
            self.warn(rejected.message, rejected.loc or head.where, rejected.category, hint=rejected.hint)
            return None

    # ------------------------------------------------------------------------------ top level

    def define_namespace(self, children: list) -> None:
        name = str(children[1])
        if name in self.table.namespaces:
            self.warn(f"namespace {name} already exists", self.loc(children[1]), BSDLNameError)
        else:
            self.table.namespaces.add(name)
        return None

    def defname(self, children: list) -> tuple[str | None, Token]:
        return children[0]

    def definition(self, children: list) -> None:
        scope_prefix, ident = children[1]
        item: Item | None = children[2]
        loc = self.loc(ident)
        ns = self.scopes[-1].namespace if scope_prefix is None else scope_prefix
        if item is None:
            return None
        if item.role in ("using", "attr", "name", "precision"):
            self.warn(f"definition failed: {item.keyword} cannot be defined", loc, BSDLStructureError)
            return None
        self._register(ns, str(ident), Definition(str(ident), ns, item.role, item.value, loc), loc)
        return None

    def constant(self, children: list) -> None:
        scope_prefix, ident = children[1]
        loc = self.loc(ident)
        ns = self.scopes[-1].namespace if scope_prefix is None else scope_prefix
        self._register(ns, str(ident), ConstantEntry(str(ident), children[2], loc), loc, const=True)
        return None

    def _register(self, ns: str, name: str, entry: Entry, loc: Loc, const: bool = False) -> None:
        key = (ns, name)
        if key in self.table.entries or (ns != GLOBAL and (GLOBAL, name) in self.table.entries and ns == THREE_D):
            existing = self.table.entries.get(key)
            where = f" (defined at {existing.loc})" if isinstance(existing, (Definition, ConstantEntry)) else ""
            prefix = "const definition failed" if const else "definition failed"
            self.warn(f"{prefix}: specifier {ns}::{name} already exists{where}", loc, BSDLNameError)
            return
        self.table.entries[key] = entry

    def start(self, children: list) -> list[Object]:
        objects: list[Object] = []
        for item in children:
            if item is None or item.role == "using":
                continue
            if item.role == "object":
                objects.append(item.value)
            elif item.role == "name":
                continue  # a top-level `name` names the world; no rendering effect
            else:
                self.warn_at(f"{item.keyword} is not an object and is ignored at top level", item, BSDLStructureError,
                          hint="textures and transforms belong inside an object's block")
        return objects

    # ------------------------------------------------------------------------------ making

    def _make(self, head: Head, body: list[Item]) -> Item | None:
        entry = head.entry
        if isinstance(entry, KeywordSpec):
            params = _check_params(head, entry.name, entry.signatures, entry.ignore_params)
            return _build_keyword(self, head, entry, params, body)
        if isinstance(entry, AttrSpec):
            params = _check_params(head, entry.name, entry.signatures, False)
            return self._attribute(head, entry, params, body)
        if isinstance(entry, Definition):
            return self._use_definition(head, entry, body)
        if isinstance(entry, ConstantEntry):
            raise _Rejected(f"{head.written} is a constant, not a specifier", head.where, BSDLStructureError)
        if isinstance(entry, Builtin):
            raise _Rejected(f"{head.written} is a function, not a specifier", head.where, BSDLStructureError)
        raise AssertionError(entry)

    def _attribute(self, head: Head, spec: AttrSpec, params: list[Value], body: list[Item]) -> Item:
        items: list[Item] = []
        for child in body:
            if child.role == "using":
                continue
            if spec.block is not None and child.role in _BLOCK_ROLES[spec.block]:
                items.append(child)
            else:
                self.warn_at(f"{child.keyword} is not accepted inside {head.written}", child, BSDLStructureError)
        return Item("attr", spec.name, head.written, head.loc, tuple(params), items)

    def _use_definition(self, head: Head, d: Definition, body: list[Item]) -> Item | None:
        if head.params:
            raise _Rejected(f"specifier {head.written}: 0 parameter(s) required, {len(head.params)} provided",
                            head.where, BSDLTypeError, hint=f"{head.written} is defined at {d.loc}; uses take no parameters")
        if d.role == "object":
            state = _Children(self, head.written, frozenset({"material", "transform", "name"}), 0, {})
            state.take(body)
            inst = Instance(head.written, head.loc, state.transform, tuple(state.materials), state.name,
                              definition=d.name, target=d.value)
            return Item("object", inst, head.written, head.loc)
        if d.role == "material":
            state = _Children(self, head.written, frozenset({"transform"}), 0, {})
            state.take(body)
            value = d.value
            if isinstance(value, _COPIES_DROP_TRANSFORMS):
                value = self._marked_copy(d, state.transform)
            if state.transform != IDENTITY:
                value = replace(value, transform=then(value.transform, state.transform))
            return Item("material", value, head.written, head.loc)
        if body:
            self.warn(f"{head.written} takes no block here", head.where, BSDLStructureError)
        return Item(d.role, d.value, head.written, head.loc)


    def _marked_copy(self, d: Definition, transform: Mat4) -> Material:
        """A defined texture marked with what the original's copy of it keeps, the use's
        `transform` (Material.copy_transform, for --compat booga). The uses without transforms of
        their own share one object, as they shared the definition's before the mark: renderers
        key their caches on the objects."""
        if transform != IDENTITY:
            return replace(d.value, copy_transform=transform)
        cached = self.defined_copies.get(id(d))
        if cached is None or cached[0] is not d:
            cached = self.defined_copies[id(d)] = (d, replace(d.value, copy_transform=IDENTITY))
        return cached[1]


class _Rejected(Exception):
    def __init__(self, message: str, loc: Loc | None = None, category: type[BSDLError] = BSDLValueError,
                 hint: str | None = None) -> None:
        super().__init__(message)
        self.message, self.loc, self.category, self.hint = message, loc, category, hint


def _looks_like_exponent(ident: str) -> bool:
    import re

    return re.fullmatch(r"(?:[0-9]+|\.[0-9]+)[eE][0-9]+", ident) is not None


def _check_params(head: Head, keyword: str, signatures: tuple[Signature, ...], ignore: bool) -> list[Value]:
    if ignore:
        return list(head.params)
    count = len(head.params)
    fitting = [(s, s.layout(count)) for s in signatures]
    fitting = [(s, slots) for s, slots in fitting if slots is not None]
    if not fitting:
        hint = "; ".join("signature: " + s.describe(keyword) for s in signatures)
        raise _Rejected(count_message(keyword, signatures, count), head.where, BSDLTypeError, hint)
    first_error: _Rejected | None = None
    for sig, slots in fitting:
        converted: list[Value] = []
        for i, (value, slot) in enumerate(zip(head.params, slots)):
            c = convert(value, slot.code)
            if c is not None and not _finite(c):
                # 1/0, 0/0, pow(10, 400): IEEE values the original passed on undefined (and that
                # would crash int() conversions and the renderer here).
                if first_error is None:
                    first_error = _Rejected(f"specifier {keyword}: {i + 1}. parameter is not a finite number "
                                            f"({format_value(c)})", _param_loc(head, i), BSDLValueError)
                break
            if c is not None and slot.code == "C" and any(x < 0 for x in c):
                if first_error is None:
                    first_error = _Rejected(f"specifier {keyword}: negative component for color value",
                                            _param_loc(head, i), BSDLValueError)
                break
            if c is None:
                if first_error is None:
                    first_error = _Rejected(
                        f"specifier {keyword}: expecting {TYPE_NAMES[slot.code]} value as {i + 1}. parameter "
                        f"({slot.label}), got {type_name(value)}",
                        _param_loc(head, i), BSDLTypeError, "signature: " + sig.describe(keyword))
                break
            converted.append(c)
        else:
            return converted
    assert first_error is not None
    raise first_error


def _finite(value: Value) -> bool:
    """False for a real, or a vector or matrix with a component, that is inf or nan."""
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, tuple):
        return all(_finite(v) for v in value)
    return True


def _param_loc(head: Head, index: int) -> Loc:
    """Where parameter `index` starts: just after its separator ('(' or ','), or at the name for
    a single value. Found in the preprocessed line, then mapped to the original column."""
    if index >= len(head.param_tokens):
        return head.where
    token = head.param_tokens[index]
    if token.type not in ("PARAMS", "LPAR", "COMMA"):
        return head.builder.loc(token)
    column = token.column
    if token.type == "PARAMS":
        column += literal_separator_offset(str(token), index)  # the separator inside the list
    source_map = head.builder.source_map
    line = source_map._output_text(token.line) or ""
    column += 1
    while column <= len(line) and line[column - 1] in " \t":
        column += 1
    return source_map.exact(token.line, column, None)


class _Children:
    """Applies a specifier's children in source order (BOOGA's setSpecifier calls)."""

    def __init__(self, builder: SceneBuilder, keyword: str, accepts: frozenset[str], max_objects: int | None,
                 attrs: dict[str, AttrSpec]) -> None:
        self.builder = builder
        self.keyword = keyword
        self.accepts = accepts
        self.max_objects = max_objects
        self.attr_specs = attrs
        self.transform: Mat4 = IDENTITY
        self.materials: list[Material] = []
        self.objects: list[Object] = []
        self.attrs: list[Item] = []
        self.viewings: list[Viewing] = []
        self.actions: list[Action] = []
        self.name: str | None = None
        self.precision: float | None = None
        self.transform_given = False

    def take(self, body: list[Item]) -> None:
        for child in body:
            role = child.role
            if role == "using":
                continue
            if role == "attr" and (child.value in self.attr_specs or "attr" in self.accepts):
                self.attrs.append(child)
            elif role in self.accepts:
                if role == "transform":
                    self.transform = then(self.transform, child.value)
                    self.transform_given = True
                elif role == "material":
                    self.materials.append(child.value)
                elif role == "object":
                    self.objects.append(child.value)
                elif role == "name":
                    self.name = child.value
                elif role == "precision":
                    self.precision = child.value
                elif role == "viewing":
                    self.viewings.append(child.value)
                elif role == "action":
                    self.actions.append(child.value)
            else:
                what = {"attr": f"attribute {child.keyword}"}.get(role, f"{role} {child.keyword}")
                self.builder.warn_at(f"{what} is not accepted inside {self.keyword}", child, BSDLStructureError,
                                  hint=_accepts_text(self.keyword, self.accepts, self.attr_specs))
        if self.max_objects and len(self.objects) > self.max_objects:  # 0: no limit here
            for obj in self.objects[: -self.max_objects]:
                # Quirk Q13: a second object silently replaced the first in the original.
                self.builder.warn_at(f"{self.keyword} holds {self.max_objects} object(s); this one is replaced "
                                     "by a later one", obj, BSDLStructureError,
                                     hint="wrap several objects in a list { ... }")
            self.objects = self.objects[-self.max_objects:]

    def attr(self, name: str) -> Item | None:
        """The last attribute of this name (the last one written wins)."""
        for item in reversed(self.attrs):
            if item.value == name:
                return item
        return None

    def all(self, name: str) -> list[Item]:
        return [item for item in self.attrs if item.value == name]

    def flag(self, on: str, off: str, default: bool) -> bool:
        for item in reversed(self.attrs):
            if item.value == on:
                return True
            if item.value == off:
                return False
        return default


def _accepts_text(keyword: str, accepts: frozenset[str], attrs: dict[str, AttrSpec]) -> str:
    parts = sorted(a for a in accepts if a != "attr")
    if attrs:
        parts.append("attributes " + ", ".join(sorted(attrs)))
    return f"{keyword} accepts: " + ("; ".join(parts) if parts else "nothing")


# ----------------------------------------------------------------------------- keyword builders

Builder = Callable[[SceneBuilder, Head, KeywordSpec, list, _Children], Item | None]
BUILDERS: dict[str, Builder] = {}


def builds(*names: str) -> Callable[[Builder], Builder]:
    """Register the decorated function as the builder of the keywords `names` (in BUILDERS)."""

    def register(fn: Builder) -> Builder:
        for name in names:
            BUILDERS[name] = fn
        return fn

    return register


def _build_keyword(b: SceneBuilder, head: Head, spec: KeywordSpec, params: list, body: list[Item]) -> Item | None:
    state = _Children(b, head.written, spec.accepts, spec.max_objects, spec.attrs)
    state.take(body)
    return BUILDERS[spec.name](b, head, spec, params, state)


def _common(state: _Children) -> dict[str, Any]:
    return {"transform": state.transform, "materials": tuple(state.materials), "name": state.name}


def _prim(state: _Children) -> dict[str, Any]:
    d = _common(state)
    if state.precision is not None:
        d["precision"] = state.precision
    return d


def _obj(head: Head, node: Object) -> Item:
    return Item("object", node, head.written, head.loc)


def _length(v: Vec3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _cross(a: Vec3, c: Vec3) -> Vec3:
    return (a[1] * c[2] - a[2] * c[1], a[2] * c[0] - a[0] * c[2], a[0] * c[1] - a[1] * c[0])


def _attr_value(state: _Children, name: str, default: Any, index: int = 0) -> Any:
    item = state.attr(name)
    if item is None or len(item.values) <= index:
        return default
    return item.values[index]


def _resolve_file(b: SceneBuilder, filename: str) -> str | None:
    """Find a file a scene names: the scene's folder first, then the working directory (the
    original used only the working directory, which makes renders depend on where they start)."""
    for base in (b.scene_dir, os.getcwd()):
        candidate = os.path.join(base, filename)
        if os.path.isfile(candidate):
            return candidate
    return None
