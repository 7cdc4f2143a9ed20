"""Builds the scene graph during the LALR parse (a lark Transformer applied inline).

Like the original (objects are made *during* parsing), each specifier is resolved by name when
its head is reduced, its parameters converted against the keyword's signature, its children
applied in source order, and the node made when the specifier is reduced. Problems that the
original reported and skipped become warnings (errors under --strict); fatal ones raise.
"""

from __future__ import annotations

import difflib
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from lark import Transformer

from . import nodes as n
from .errors import (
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
from .functions import FUNCTION_NAMES
from .keywords import GLOBAL, KEYWORDS, THREE_D, AttrSpec, KeywordSpec
from .lexer import SourceMap, Token, literal_separator_offset
from .signatures import TYPE_NAMES, Signature, convert, count_message
from .transforms_parse import from_rows, rotation, rotation_x, rotation_y_booga, rotation_z, scaling, then, translation
from .values import (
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
              table: SymbolTable | None = None, proxy_stack: tuple[str, ...] = ()) -> None:
        """Start a new parse (lark binds the callbacks once, so the builder is reused)."""
        self.source_map = source_map
        self.diagnostics = diagnostics
        self.scene_file = scene_file
        self.scene_dir = str(Path(scene_file).parent)
        self.table = table or SymbolTable()
        self.scopes: list[Scope] = [Scope(GLOBAL, None, None)]
        self.rand = Drand48()
        self.proxy_stack = proxy_stack + (os.path.abspath(scene_file),)
        self.includes: list[str] = []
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

    def warn_at(self, message: str, item: Item | n.Node, category: type[BSDLError] = BSDLError,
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

    def start(self, children: list) -> list[n.Object]:
        objects: list[n.Object] = []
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
            inst = n.Instance(head.written, head.loc, state.transform, tuple(state.materials), state.name,
                              definition=d.name, target=d.value)
            return Item("object", inst, head.written, head.loc)
        if d.role == "material":
            state = _Children(self, head.written, frozenset({"transform"}), 0, {})
            state.take(body)
            value = d.value
            if state.transform != n.IDENTITY:
                value = replace(value, transform=then(value.transform, state.transform))
            return Item("material", value, head.written, head.loc)
        if body:
            self.warn(f"{head.written} takes no block here", head.where, BSDLStructureError)
        return Item(d.role, d.value, head.written, head.loc)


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
        self.transform: n.Mat4 = n.IDENTITY
        self.materials: list[n.Material] = []
        self.objects: list[n.Object] = []
        self.attrs: list[Item] = []
        self.viewings: list[n.Viewing] = []
        self.actions: list[n.Action] = []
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


def _obj(head: Head, node: n.Object) -> Item:
    return Item("object", node, head.written, head.loc)


def _length(v: n.Vec3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _sub(a: n.Vec3, b: n.Vec3) -> n.Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _attr_value(state: _Children, name: str, default: Any, index: int = 0) -> Any:
    item = state.attr(name)
    if item is None or len(item.values) <= index:
        return default
    return item.values[index]


# transforms


@builds("translate", "scale", "rotate", "rotateX", "rotateY", "rotateZ", "matrix", "transform")
def _transform(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    name = spec.name
    if name == "translate":
        m = translation(p[0])
    elif name == "scale":
        if any(abs(x) < 1e-12 for x in p[0]):
            b.warn("scale with a zero component makes the object flat (singular transform)", head.where, BSDLValueError)
        m = scaling(p[0])
    elif name == "rotate":
        r = rotation(p[0], p[1])
        if r is None:
            raise _Rejected("specifier rotate: zero rotation axis", _param_loc(head, 1))
        m = r
    elif name == "rotateX":
        m = rotation_x(p[0])
    elif name == "rotateY":
        m = rotation_y_booga(p[0])
    elif name == "rotateZ":
        m = rotation_z(p[0])
    elif name == "matrix":
        r = from_rows(p[0])
        if r is None:
            raise _Rejected("specifier matrix: singular transformation matrix", head.where)
        m = r
    else:
        m = state.transform
    return Item("transform", m, head.written, head.loc)


# materials


def _material_base(state: _Children) -> dict[str, Any]:
    return {"transform": state.transform, "name": state.name}


def _unit_interval(b: SceneBuilder, state: _Children, name: str, default: float) -> float:
    item = state.attr(name)
    if item is None:
        return default
    value = item.values[0]
    if not 0.0 <= value <= 1.0:
        b.warn(f"set {name} within [0..1]", b.source_map.refine(item.loc, item.keyword), BSDLValueError)
        return default
    return value


def _specpow(b: SceneBuilder, state: _Children, default: int) -> int:
    item = state.attr("specpow")
    if item is None:
        return default
    value = item.values[0]
    if value < 1 or value != int(value):
        b.warn(f'failed constraint "integer >= 1" for 1. argument of specpow (got {value:g})', b.source_map.refine(item.loc, item.keyword), BSDLValueError)
        return default
    return int(value)


@builds("constant")
def _constant(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    color = p[0] if p else (0.0, 0.0, 0.0)
    return Item("material", n.Constant(head.written, head.loc, color=color, **_material_base(state)), head.written, head.loc)


@builds("matte")
def _matte(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    node = n.Matte(head.written, head.loc, ambient=_attr_value(state, "ambient", (0.0, 0.0, 0.0)),
                   diffuse=_attr_value(state, "diffuse", (1.0, 0.0, 0.0)), **_material_base(state))
    return Item("material", node, head.written, head.loc)


@builds("phong")
def _phong(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    node = n.Phong(head.written, head.loc, ambient=_attr_value(state, "ambient", (0.0, 0.0, 0.0)),
                   diffuse=_attr_value(state, "diffuse", (0.0, 0.0, 0.0)),
                   specular=_attr_value(state, "specular", (0.0, 0.0, 0.0)),
                   specpow=_specpow(b, state, 0), **_material_base(state))
    return Item("material", node, head.written, head.loc)


@builds("whitted")
def _whitted(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    node = n.Whitted(head.written, head.loc, ambient=_attr_value(state, "ambient", (0.0, 0.0, 0.0)),
                     diffuse=_attr_value(state, "diffuse", (0.0, 0.0, 0.0)),
                     reflectivity=_unit_interval(b, state, "reflectivity", 0.0),
                     transparency=_unit_interval(b, state, "transparency", 0.0),
                     refraction_index=_attr_value(state, "refractionIndex", 1.0))
    return Item("material", node, head.written, head.loc)


@builds("checker")
def _checker(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    def side(name: str) -> n.Material | None:
        item = state.attr(name)
        if item is None or not item.items:
            b.warn(f"checker without {name} texture (the original crashes when a ray hits such a cell)",
                   head.where, BSDLStructureError)
            return None
        if len(item.items) > 1:
            b.warn(f"{name} takes one texture; the last one is used", b.source_map.refine(item.loc, item.keyword), BSDLStructureError)
        return item.items[-1].value

    node = n.Checker(head.written, head.loc, even=side("even"), odd=side("odd"), **_material_base(state))
    return Item("material", node, head.written, head.loc)


@builds("texture")
def _texture(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    node = n.TextureList(head.written, head.loc, items=tuple(state.materials), **_material_base(state))
    return Item("material", node, head.written, head.loc)


def _resolve_file(b: SceneBuilder, filename: str) -> str | None:
    """Find a file a scene names: the scene's folder first, then the working directory (the
    original used only the working directory, which makes renders depend on where they start)."""
    for base in (b.scene_dir, os.getcwd()):
        candidate = os.path.join(base, filename)
        if os.path.isfile(candidate):
            return candidate
    return None


@builds("shader")
def _shader(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    program = p[0]
    path = _resolve_file(b, program)
    if path is None:
        b.warn(f"shader program {program} not found (looked in {b.scene_dir} and the working directory)",
               _param_loc(head, 0), BSDLValueError)
    node = n.Shader(head.written, head.loc, program=program, program_path=path, arguments=tuple(p[1:]),
                    **_material_base(state))
    return Item("material", node, head.written, head.loc)


@builds("polygonmapper")
def _polygonmapper(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    image = p[0] if p else None
    path = _resolve_file(b, image) if image else None
    if image and path is None:
        b.warn(f"image {image} not found (looked in {b.scene_dir} and the working directory)", _param_loc(head, 0),
               BSDLValueError)
    fields = dict(zip(("xratio", "yratio", "beta", "displacement", "normal"), p[1:]))
    if state.attr("ambient") is None:
        b.warn("polygonmapper without ambient: the original left it uninitialised; using [0,0,0]", head.where)
    node = n.PolygonMapper(head.written, head.loc, image=image, image_path=path,
                           ambient=_attr_value(state, "ambient", (0.0, 0.0, 0.0)),
                           specular=_attr_value(state, "specular", (0.0, 0.0, 0.0)),
                           specpow=_specpow(b, state, 1), reflectivity=_unit_interval(b, state, "reflectivity", 0.0),
                           **fields, **_material_base(state))
    return Item("material", node, head.written, head.loc)


# camera, viewings, lights


@builds("perspective", "orthographic")
def _viewing(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    fov_item = state.attr("fov")
    fov: tuple[float, ...] = (45.0,)
    if fov_item is not None:
        if any(v <= 0 for v in fov_item.values):
            b.warn("fov must be > 0 degrees", b.source_map.refine(fov_item.loc, fov_item.keyword), BSDLValueError)
        else:
            fov = tuple(fov_item.values)
    resolution = (512, 512)
    res_item = state.attr("resolution")
    if res_item is not None:
        w, h = res_item.values
        if w != int(w) or h != int(h):
            b.warn("non-integer resolution, rounded", b.source_map.refine(res_item.loc, res_item.keyword), BSDLValueError)
        if round(w) < 1 or round(h) < 1:
            b.warn("resolution must be at least 1x1", b.source_map.refine(res_item.loc, res_item.keyword), BSDLValueError)
        else:
            resolution = (int(round(w)), int(round(h)))
    eye = _attr_value(state, "eye", (0.0, -8.0, 0.0))
    lookat = _attr_value(state, "lookat", (0.0, 0.0, 0.0))
    up = _attr_value(state, "up", (0.0, 0.0, 1.0))
    view = _sub(lookat, eye)
    if _length(view) < EPS:
        b.warn("eye and lookat coincide: no view direction", head.where, BSDLValueError)
    elif _length(up) < EPS or _length(_cross(view, up)) < EPS * _length(view) * _length(up):
        b.warn("up is parallel to the view direction", head.where, BSDLValueError)
    node = n.Viewing(head.written, head.loc, eye=eye, lookat=lookat, up=up, fov=fov, resolution=resolution,
                     eyesep=_attr_value(state, "eyesep", 1.0), name=state.name)
    return Item("viewing", node, head.written, head.loc)


def _cross(a: n.Vec3, c: n.Vec3) -> n.Vec3:
    return (a[1] * c[2] - a[2] * c[1], a[2] * c[0] - a[0] * c[2], a[0] * c[1] - a[1] * c[0])


@builds("camera")
def _camera(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    viewing = state.viewings[-1] if state.viewings else n.Viewing("perspective", head.loc)
    if state.transform_given:
        b.warn("transforms on a camera have no effect in the original (it reads only eye, lookat and up); "
               "render-anim applies them unless --compat booga", head.where)
    node = n.Camera(head.written, head.loc, viewing=viewing, background=_attr_value(state, "background", (0.0, 0.0, 0.0)),
                    on=state.flag("on", "off", True), **_common(state))
    return _obj(head, node)


@builds("pointLight", "ambientLight", "light")
def _light(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    luminance, color = p
    if luminance < 0:
        raise _Rejected(f"specifier {spec.name}: luminance must be >= 0", _param_loc(head, 0))
    common = dict(luminance=luminance, color=color, on=state.flag("on", "off", True), **_common(state))
    if spec.name == "pointLight":
        radius = 1.0
        item = state.attr("radius")
        if item is not None:
            if item.values[0] < EPS:
                b.warn("pointLight radius below 1e-5 ignored", b.source_map.refine(item.loc, item.keyword), BSDLValueError)
            else:
                radius = item.values[0]
        node: n.Light = n.PointLight(head.written, head.loc, position=_attr_value(state, "position", (0.0, 0.0, 0.0)),
                                     radius=radius, **common)
    elif spec.name == "ambientLight":
        node = n.AmbientLight(head.written, head.loc, **common)
    else:
        node = n.GeneralLight(head.written, head.loc, items=tuple(state.objects), **common)
    return _obj(head, node)


# primitives


@builds("sphere")
def _sphere(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if p[0] < EPS:
        raise _Rejected("specifier sphere: degenerate sphere (radius < 1e-5)", _param_loc(head, 0))
    return _obj(head, n.Sphere(head.written, head.loc, radius=p[0], center=p[1], **_prim(state)))


@builds("box")
def _box(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    return _obj(head, n.Box(head.written, head.loc, corner1=p[0], corner2=p[1], **_prim(state)))


@builds("cylinder")
def _cylinder(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if p[0] < EPS:
        raise _Rejected("specifier cylinder: degenerate cylinder (radius < 1e-5)", _param_loc(head, 0))
    if _length(_sub(p[1], p[2])) < EPS:
        b.warn("degenerate cylinder: start and end coincide", head.where, BSDLValueError)
    node = n.Cylinder(head.written, head.loc, radius=p[0], start=p[1], end=p[2],
                      closed=state.flag("close", "open", False), **_prim(state))
    return _obj(head, node)


@builds("cone")
def _cone(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    r0, start, r1, end = p
    closed = state.flag("close", "open", False)
    if abs(r0 - r1) < EPS:
        b.warn("cone with equal radii: a cylinder is made instead", head.where, BSDLValueError)
        node: n.Object = n.Cylinder("cylinder", head.loc, radius=r0, start=start, end=end, closed=closed, **_prim(state))
        return _obj(head, node)
    if max(r0, r1) < EPS or r0 < 0 or r1 < 0:
        raise _Rejected("specifier cone: degenerate cone", head.where)
    node = n.Cone(head.written, head.loc, start_radius=r0, start=start, end_radius=r1, end=end, closed=closed,
                  **_prim(state))
    return _obj(head, node)


@builds("disc")
def _disc(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if p[0] < EPS:
        raise _Rejected("specifier disc: zero radius", _param_loc(head, 0))
    if _length(p[2]) < EPS:
        raise _Rejected("specifier disc: zero normal", _param_loc(head, 2))
    return _obj(head, n.Disc(head.written, head.loc, radius=p[0], center=p[1], normal=p[2], **_prim(state)))


@builds("torus")
def _torus(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if p[0] < EPS:
        raise _Rejected("specifier torus: degenerate torus (swept radius < 1e-5)", _param_loc(head, 0))
    if _length(p[3]) < EPS:
        raise _Rejected("specifier torus: zero normal", _param_loc(head, 3))
    node = n.Torus(head.written, head.loc, swept_radius=p[0], tube_radius=p[1], center=p[2], normal=p[3], **_prim(state))
    return _obj(head, node)


@builds("triangle")
def _triangle(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if len(p) == 6:
        verts, normals = (p[0], p[2], p[4]), (p[1], p[3], p[5])
    else:
        verts, normals = (p[0], p[1], p[2]), None
    face = _cross(_sub(verts[1], verts[0]), _sub(verts[2], verts[0]))
    if _length(face) < EPS * EPS:
        raise _Rejected("specifier triangle: degenerate triangle", head.where)
    if normals is not None:
        avg = tuple(sum(nrm[i] for nrm in normals) for i in range(3))
        if sum(a * f for a, f in zip(avg, face)) < 0:
            # The original swaps the vertex order when the given normals face the other way.
            verts, normals = (verts[0], verts[2], verts[1]), (normals[0], normals[2], normals[1])
    return _obj(head, n.Triangle(head.written, head.loc, vertices=verts, normals=normals, **_prim(state)))


def _clean_ring(b: SceneBuilder, head: Head, ring: list, what: str, loc: Loc) -> tuple:
    out: list = []
    for i, v in enumerate(ring):
        if out and _length(_sub(v, out[-1])) < EPS:
            b.warn(f"{what}: vertex {i + 1} equals the previous one and is dropped", loc, BSDLValueError)
            continue
        out.append(v)
    return tuple(out)


def _holes(b: SceneBuilder, head: Head, state: _Children) -> tuple:
    return tuple(_clean_ring(b, head, list(item.values), "hole", item.loc) for item in state.all("hole"))


@builds("polygon")
def _polygon(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    verts = _clean_ring(b, head, p, "specifier polygon", head.loc)
    if len(verts) < 3:
        raise _Rejected("specifier polygon: fewer than 3 distinct vertices", head.where)
    return _obj(head, n.Polygon(head.written, head.loc, vertices=verts, holes=_holes(b, head, state), **_prim(state)))


@builds("polyextrude")
def _polyextrude(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    verts = _clean_ring(b, head, p[1:], "specifier polyextrude", head.loc)
    if len(verts) < 3:
        raise _Rejected("specifier polyextrude: fewer than 3 distinct vertices", head.where)
    node = n.PolyExtrude(head.written, head.loc, height=p[0], vertices=verts, holes=_holes(b, head, state),
                         **_prim(state))
    return _obj(head, node)


FONTS = ("ROMAN", "MONO_ROMAN")


@builds("text")
def _text(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    font = "ROMAN"
    for item in state.all("font"):
        if item.values[0] in FONTS:
            font = item.values[0]
        else:
            b.warn(f"unknown font {item.values[0]!r}, font unchanged", b.source_map.refine(item.loc, item.keyword), BSDLValueError,
                   hint="fonts: " + ", ".join(FONTS))
    node = n.Text(head.written, head.loc, height=p[0], radius=p[1], text=p[2], font=font, **_prim(state))
    return _obj(head, node)


@builds("beziercurve")
def _beziercurve(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    return _obj(head, n.BezierCurve(head.written, head.loc, radius=p[0], points=tuple(p[1:]), **_prim(state)))


@builds("interpolationcurve")
def _interpolationcurve(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if len(p) < 3:
        raise _Rejected("specifier interpolationcurve: at least 2 points required", head.where, BSDLTypeError)
    return _obj(head, n.InterpolationCurve(head.written, head.loc, radius=p[0], points=tuple(p[1:]), **_prim(state)))


@builds("bezierpatch")
def _bezierpatch(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if not p or len(p) > 16:
        raise _Rejected(f"specifier bezierpatch: between 1 and 16 parameter(s) required, {len(p)} provided",
                        head.loc, BSDLTypeError)
    return _obj(head, n.BezierPatch(head.written, head.loc, points=tuple(p), **_prim(state)))


@builds("nullobject")
def _nullobject(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    return _obj(head, n.NullObject(head.written, head.loc, **_prim(state)))


# NURBS


def _nurbs_eval(b: SceneBuilder, state: _Children) -> dict[str, Any]:
    method = _attr_value(state, "evaluation", "basisfuns")
    if method not in ("basisfuns", "cornercut", "deboor"):
        b.warn(f"unknown NURBS evaluation {method!r}, using basisfuns", state.attr("evaluation").loc, BSDLValueError)
        method = "basisfuns"
    return {"evaluation": method, "diameter": _attr_value(state, "diameter", 1.0)}


@builds("nurbs")
def _nurbs(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    kind = p[0]
    if kind not in ("curve", "surface"):
        raise _Rejected(f'specifier nurbs: type must be "curve" or "surface", got {kind!r}', _param_loc(head, 0))
    uk, vk = state.attr("uknots"), state.attr("vknots")
    vectors, weights = state.attr("vectors"), state.attr("weights")
    node = n.Nurbs(head.written, head.loc, kind=kind,
                   uknots=tuple(uk.values) if uk else (), vknots=tuple(vk.values) if vk else (),
                   vectors=tuple(vectors.values) if vectors else (), weights=tuple(weights.values) if weights else (),
                   **_nurbs_eval(b, state), **_prim(state))
    if not node.uknots or not node.vectors:
        b.warn("nurbs without uknots or vectors: the NURBS is invalid", head.where, BSDLValueError)
    return _obj(head, node)


@builds("nurbscircle", "nurbsline", "nurbspolyline", "nurbssquare", "nurbssphere", "nurbstorus",
        "nurbsinterpolation", "nurbsrevolution", "nurbssweeping", "nurbsswinging")
def _nurbs_shape(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    def curve(name: str) -> n.Nurbs | None:
        item = state.attr(name)
        if item is None:
            if name in spec.attrs:
                b.warn(f"{spec.name} without {name} curve", head.where, BSDLStructureError)
            return None
        found = [c.value for c in item.items if isinstance(c.value, n.Nurbs)]
        if not found:
            b.warn(f"{name} needs a nurbs curve", b.source_map.refine(item.loc, item.keyword), BSDLStructureError)
            return None
        return found[-1]

    extra: dict[str, Any] = {}
    if "evaluation" in spec.attrs:
        extra.update(_nurbs_eval(b, state))
    data = state.attr("datapoints")
    node = n.NurbsShape(head.written, head.loc, params=tuple(p), datapoints=tuple(data.values) if data else (),
                        section=curve("section") if "section" in spec.attrs else None,
                        path=curve("path") if "path" in spec.attrs else None, **extra, **_prim(state))
    return _obj(head, node)


# aggregates, proxies, structure


@builds("list")
def _list(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    return _obj(head, n.List(head.written, head.loc, items=tuple(state.objects), **_common(state)))


@builds("grid", "triangleList")
def _grid(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    res = p[0] if p else (1.0, 1.0, 1.0)
    if any(round(x) < 1 for x in res):
        raise _Rejected(f"specifier {spec.name}: resolution components must be >= 1", _param_loc(head, 0))
    res = tuple(float(round(x)) for x in res)
    if spec.name == "triangleList":
        bad = [o for o in state.objects if not isinstance(o, n.Triangle)]
        for o in bad:
            b.warn_at(f"triangleList accepts only triangle objects, not {o.keyword}", o, BSDLStructureError)
        objs = tuple(o for o in state.objects if isinstance(o, n.Triangle))
        return _obj(head, n.TriangleList(head.written, head.loc, items=objs, resolution=res, **_common(state)))
    return _obj(head, n.Grid(head.written, head.loc, items=tuple(state.objects), resolution=res, **_common(state)))


@builds("levelOfDetail")
def _lod(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    return _obj(head, n.LevelOfDetail(head.written, head.loc, items=tuple(state.objects), distances=tuple(p),
                                      **_common(state)))


@builds("multiobject")
def _multiobject(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if len(p) % 2:
        raise _Rejected("specifier multiobject: parameters come in (count, offset) pairs", head.where, BSDLTypeError,
                        hint="signature: multiobject (Real n1, Vector3D d1 [, Real n2, Vector3D d2 ...])")
    replicas: list[tuple[int, n.Vec3]] = []
    for i in range(0, len(p), 2):
        count, offset = convert(p[i], "R"), convert(p[i + 1], "V")
        loc = _param_loc(head, i)
        if count is None or offset is None:
            b.warn(f"multiobject: pair {i // 2 + 1} needs a Real count and a Vector3D offset", loc, BSDLTypeError)
        elif count <= 1 or _length(offset) < EPS:
            b.warn(f"multiobject: pair {i // 2 + 1} rejected (count must be > 1 and the offset non-zero)", loc,
                   BSDLValueError)
        else:
            replicas.append((int(count), offset))
    child = state.objects[-1] if state.objects else None
    return _obj(head, n.MultiObject(head.written, head.loc, replicas=tuple(replicas), child=child, **_common(state)))


@builds("switch")
def _switch(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    def pick(name: str) -> n.Object | None:
        item = state.attr(name)
        return item.items[-1].value if item is not None and item.items else None

    return _obj(head, n.Switch(head.written, head.loc, on_object=pick("on"), off_object=pick("off"), **_common(state)))


@builds("file")
def _file(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    filename = p[0]
    path = _resolve_file(b, filename)
    content: n.Object | None = None
    if path is None:
        b.warn(f"file {filename} not found (looked in {b.scene_dir} and the working directory)", _param_loc(head, 0),
               BSDLValueError)
    elif ".wrl" in filename:
        b.warn(f"file {filename}: VRML proxies are not supported yet; it renders nothing", _param_loc(head, 0),
               BSDLUnsupportedError)
    elif os.path.abspath(path) in b.proxy_stack:
        raise _Rejected(f"file {filename} includes itself (recursive file proxy)", _param_loc(head, 0), BSDLLimitError)
    else:
        from .parser import parse_into  # the proxy shares our name table, as in the original

        objects = parse_into(path, b.table, b.diagnostics, b.proxy_stack)
        b.includes.append(path)
        content = n.List("list", head.loc, items=tuple(objects))
    node = n.FileProxy(head.written, head.loc, filename=filename, path=path, content=content, **_common(state))
    return _obj(head, node)


@builds("url")
def _url(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    b.warn(f"url {p[0]}: network proxies are not fetched; it renders nothing", head.where, BSDLUnsupportedError)
    return _obj(head, n.UrlProxy(head.written, head.loc, url=p[0], **_common(state)))


@builds("name")
def _name(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    return Item("name", p[0], head.written, head.loc)


@builds("precision")
def _precision(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if p[0] < 0:
        raise _Rejected("specifier precision: must be >= 0", _param_loc(head, 0))
    return Item("precision", p[0], head.written, head.loc)


# animation

MODELLING = ("scalefactor", "shearfactor", "direction", "alpha", "morphing", "cycling", "tumblepath")
_FN_OFFSET = {"scalefactor": 1, "shearfactor": 1, "direction": 1, "alpha": 1, "morphing": 1, "cycling": 0,
              "tumblepath": 0}


@builds("action")
def _action(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    fields: dict[str, Any] = {}
    kinds: list[str] = []
    function = n.FunctionSpec(loc=head.loc)
    for item in state.attrs:
        name = item.value
        if name in MODELLING:
            if kinds and name not in kinds:
                # Quirk Q14: the last function wins but every kind flag stays set.
                b.warn(f"action has several modelling attributes ({', '.join(kinds + [name])}); the last "
                       "function wins", item.loc, BSDLStructureError)
            if name not in kinds:
                kinds.append(name)
            offset = _FN_OFFSET[name]
            fn = item.values[offset:]
            defaults = ("id", 0.0, 1.0, 0.0)
            values = list(fn) + list(defaults[len(fn):])
            function = n.FunctionSpec(values[0], values[1], values[2], values[3], loc=item.loc)
            if values[0] not in FUNCTION_NAMES:
                # Reported while parsing, as the original did; posing falls back to `id`.
                b.warn_at(f"unknown modelling function {values[0]!r}: id is used", item, BSDLValueError,
                          hint="functions: " + ", ".join(FUNCTION_NAMES))
            if offset:
                fields[name] = item.values[0]
            if name == "tumblepath":
                fields[name] = _curve(b, item)
        elif name in ("center", "axis"):
            fields[name] = item.values[0]
        elif name in ("tumblecenter", "tumbledirection"):
            fields[name] = _curve(b, item)
    times = p[2] if len(p) > 2 else 1.0
    wait = p[3] if len(p) > 3 else 0.0
    node = n.Action(head.written, head.loc, startframe=p[0], endframe=p[1], times=times, wait=wait, kinds=tuple(kinds),
                    function=function, **fields)
    return Item("action", node, head.written, head.loc)


def _curve(b: SceneBuilder, item: Item) -> n.CurveRef | None:
    curves = [c.value for c in item.items if isinstance(c.value, (n.Nurbs, n.InterpolationCurve))]
    if not curves:
        b.warn(f"{item.keyword} needs one nurbs \"curve\" or interpolationcurve in its block", b.source_map.refine(item.loc, item.keyword),
               BSDLStructureError)
        return None
    curve = curves[-1]
    if isinstance(curve, n.Nurbs) and curve.kind != "curve":
        b.warn(f'{item.keyword}: nurbs must be of type "curve"', b.source_map.refine(item.loc, item.keyword), BSDLStructureError)
        return None
    return n.CurveRef(curve)


@builds("grow", "move", "shear", "turn", "tumble", "cycle", "morph")
def _animation(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    objects = tuple(state.objects)
    if spec.name == "morph" and len(objects) > 2:
        for o in objects[2:]:
            b.warn_at("morph takes two objects (FROM and TO); this one is ignored", o, BSDLStructureError)
        objects = objects[:2]
    if not objects:
        b.warn(f"{spec.name} without an object animates nothing", head.where, BSDLStructureError)
    if state.transform_given and spec.name not in ("cycle", "morph"):
        # Quirk Q7: the animation matrix replaces the node's own transform (kept only when off).
        b.warn(f"a transform on {spec.name} is replaced by the animation (wrap the {spec.name} in a list to keep it)",
               head.loc, BSDLStructureError)
    actions = tuple(sorted(state.actions, key=lambda a: a.startframe))  # stable: ties keep input order
    node = n.Animation(head.written, head.loc, on=state.flag("on", "off", True), actions=actions, items=objects,
                       **_common(state))
    return _obj(head, node)


# building system


@builds(*[k for k, s in KEYWORDS.items() if s.family == "building"])
def _building(b: SceneBuilder, head: Head, spec: KeywordSpec, p: list, state: _Children) -> Item:
    if spec.role == "attr":  # `depth`, a 3D-level keyword used inside face keywords
        return Item("attr", spec.name, head.written, head.loc, tuple(p))
    attrs = tuple((item.value, item.values) for item in state.attrs)
    node = n.BuildingPart(head.written, head.loc, params=tuple(p), attributes=attrs, items=tuple(state.objects),
                          **_common(state))
    return _obj(head, node)


missing = [k for k in KEYWORDS if k not in BUILDERS]
assert not missing, missing
