"""BSL's syntax tree: what materials.bsl.syntax parses a .bsl file into and the compiler reads.
Every node knows where it was written (`at`: line, column) for the messages."""

from __future__ import annotations

from dataclasses import dataclass, field

At = tuple[int, int]  # (line, column), 1-based


@dataclass(frozen=True, slots=True)
class Node:
    at: At


# ------------------------------------------------------------------------------- expressions


@dataclass(frozen=True, slots=True)
class Number(Node):
    value: float


@dataclass(frozen=True, slots=True)
class String(Node):
    value: str


@dataclass(frozen=True, slots=True)
class VectorLiteral(Node):
    items: tuple[Node, Node, Node]


@dataclass(frozen=True, slots=True)
class Name(Node):
    name: str


@dataclass(frozen=True, slots=True)
class Call(Node):
    name: str
    args: tuple[Node, ...]


@dataclass(frozen=True, slots=True)
class Binary(Node):
    op: str  # the operator's text: "+", "==", "&&", ...
    left: Node
    right: Node


@dataclass(frozen=True, slots=True)
class Negate(Node):
    operand: Node


@dataclass(frozen=True, slots=True)
class Assign(Node):
    """`name op value`; op is "=", "+=", ... ("++" and "--" become += 1 and -= 1)."""

    name: str
    op: str
    value: Node
    name_at: At = (0, 0)


@dataclass(frozen=True, slots=True)
class Paren(Node):
    inner: Node


# -------------------------------------------------------------------------------- statements


@dataclass(frozen=True, slots=True)
class Declarator(Node):
    name: str
    init: Node | None


@dataclass(frozen=True, slots=True)
class Declaration(Node):
    type: str  # real, color, vector, string
    declarators: tuple[Declarator, ...]


@dataclass(frozen=True, slots=True)
class Block(Node):
    declarations: tuple[Declaration, ...]
    statements: tuple[Node, ...]


@dataclass(frozen=True, slots=True)
class ExprStatement(Node):
    expr: Node


@dataclass(frozen=True, slots=True)
class Empty(Node):
    pass


@dataclass(frozen=True, slots=True)
class If(Node):
    cond: Node
    then: Node
    otherwise: Node | None


@dataclass(frozen=True, slots=True)
class While(Node):
    cond: Node
    body: Node


@dataclass(frozen=True, slots=True)
class For(Node):
    init: Node
    cond: Node
    step: Node
    body: Node


@dataclass(frozen=True, slots=True)
class ShaderCall(Node):
    """The `shader(file, arguments...)` statement: run another program here (§6.3)."""

    args: tuple[Node, ...]


# ----------------------------------------------------------------------------------- program


@dataclass(frozen=True, slots=True)
class Param(Node):
    type: str  # real when none is written
    name: str
    default: Node | None


@dataclass(frozen=True, slots=True)
class ProgramTree:
    """A parsed .bsl file: `surface name(params) block`."""

    file: str
    name: str
    params: tuple[Param, ...]
    body: Block
    source: str = field(repr=False, default="")
