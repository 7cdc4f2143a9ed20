"""parse_program(text, file) -> ProgramTree: BSL's grammar (grammar.lark, LALR(1) like the
original's bison parser) over the tokens of materials.bsl.lexer.

A syntax error is an error here, with the file, line, column, a caret and what the grammar
expected: the original recovered by dropping statements (§3.4), which renders a program other
than the one written, and no corpus program has a syntax error."""

from __future__ import annotations

import functools
from collections.abc import Iterator
from pathlib import Path

from bsdl.errors import Loc

from . import tree as t
from .errors import BSLLimitError, BSLSyntaxError
from .lexer import TERMINAL_NAMES, tokenize

GRAMMAR = Path(__file__).with_name("grammar.lark")
MAX_NESTING = 200  # blocks and parentheses: deeper is refused before Python's recursion limit is


@functools.cache
def _parser():  # noqa: ANN202 - a lark.Lark
    from lark import Lark
    from lark.lexer import Lexer

    class _Tokens(Lexer):
        """lark needs a lexer class to build its tables; the tokens come from `tokenize`."""

        def __init__(self, lexer_conf) -> None:  # noqa: ANN001 - lark's signature
            pass

        def lex(self, tokens: list) -> Iterator:
            return iter(tokens)

    return Lark(GRAMMAR.read_text(), parser="lalr", lexer=_Tokens, maybe_placeholders=True,
                propagate_positions=False)


def parse_program(text: str, file: str) -> t.ProgramTree:
    """The syntax tree of a .bsl file's text (`file` names it in messages)."""
    from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

    tokens = list(tokenize(text))
    _check_nesting(tokens, file, text)
    try:
        lark_tree = _parser().parse(tokens)
    except UnexpectedToken as err:
        token = err.token
        if token.type == "$END":
            last = tokens[-1] if tokens else None
            loc = Loc(file, last.end_line, last.end_column) if last else Loc(file, 1, 1)
            found = "the end of the file"
        else:
            loc, found = Loc(file, token.line, token.column), f"'{token}'"
        expected = tuple(sorted({TERMINAL_NAMES.get(name, name) for name in err.expected}))
        raise BSLSyntaxError(f"unexpected {found}", loc, expected=expected, source_line=_line(text, loc.line)) from None
    except (UnexpectedEOF, UnexpectedCharacters, UnexpectedInput) as err:  # not raised with our tokens, kept safe
        raise BSLSyntaxError(f"cannot parse the program: {err}", Loc(file, 1, 1)) from None
    try:
        return _Build(file, text).program(lark_tree)
    except RecursionError:  # a long chain of operators or statements: the tree walk is recursive
        raise BSLLimitError("the program's expressions or statements nest too deeply (a very long chain of "
                            "operators or nested statements)", Loc(file, 1, 1), source_line=_line(text, 1)) from None


def _line(text: str, line: int) -> str | None:
    lines = text.splitlines()
    return lines[line - 1] if 0 < line <= len(lines) else None


def _check_nesting(tokens: list, file: str, text: str) -> None:
    depth = 0
    for token in tokens:
        if token.type in ("LBRACE", "LPAR", "LSQB"):
            depth += 1
            if depth > MAX_NESTING:
                loc = Loc(file, token.line, token.column)
                raise BSLSyntaxError(f"blocks and brackets nested deeper than {MAX_NESTING}", loc,
                                     source_line=_line(text, loc.line))
        elif token.type in ("RBRACE", "RPAR", "RSQB"):
            depth = max(0, depth - 1)


class _Build:
    """lark's parse tree -> materials.bsl.tree (an explicit walk: the shapes are few and fixed)."""

    def __init__(self, file: str, text: str) -> None:
        self.file, self.text = file, text

    def program(self, root) -> t.ProgramTree:  # noqa: ANN001 - lark Tree
        _surface, name, _lpar, *rest = root.children
        params = [self.param(c) for c in rest[:-2] if c is not None and getattr(c, "data", None) == "param"]
        return t.ProgramTree(self.file, str(name), tuple(params), self.block(rest[-1]), self.text)

    def param(self, node) -> t.Param:  # noqa: ANN001
        type_, name, _assign, default = node.children
        return t.Param(_at(name), str(type_) if type_ is not None else "real", str(name),
                       self.expr(default) if default is not None else None)

    def block(self, node) -> t.Block:  # noqa: ANN001
        lbrace = node.children[0]
        decls = tuple(self.declaration(c) for c in node.children if getattr(c, "data", None) == "decl")
        stmts = tuple(self.stmt(c) for c in node.children[1:-1] if getattr(c, "data", None) != "decl")
        return t.Block(_at(lbrace), decls, stmts)

    def declaration(self, node) -> t.Declaration:  # noqa: ANN001
        type_ = node.children[0]
        declarators = []
        for c in node.children[1:]:
            if getattr(c, "data", None) == "declarator":
                name, _assign, init = c.children
                declarators.append(t.Declarator(_at(name), str(name), self.expr(init) if init is not None else None))
        return t.Declaration(_at(type_), str(type_), tuple(declarators))

    def stmt(self, node) -> t.Node:  # noqa: ANN001
        kind, c = node.data, node.children
        if kind == "block":
            return self.block(node)
        if kind == "expr_stmt":
            return t.ExprStatement(self.expr_at(c[0]), self.expr(c[0]))
        if kind == "empty_stmt":
            return t.Empty(_at(c[0]))
        if kind == "if_stmt":
            return t.If(_at(c[0]), self.expr(c[2]), self.stmt(c[4]), self.stmt(c[6]) if c[6] is not None else None)
        if kind == "while_stmt":
            return t.While(_at(c[0]), self.expr(c[2]), self.stmt(c[4]))
        if kind == "for_stmt":
            return t.For(_at(c[0]), self.expr(c[2]), self.expr(c[4]), self.expr(c[6]), self.stmt(c[8]))
        if kind == "shader_stmt":
            return t.ShaderCall(_at(c[0]), self._args(c[2:-2]))
        raise AssertionError(f"unknown statement {kind}")

    def _args(self, children: list) -> tuple[t.Node, ...]:
        return tuple(self.expr(c) for c in children if c is not None and not _is_token(c, "COMMA"))

    def expr_at(self, node) -> t.At:  # noqa: ANN001
        while not _is_token(node):
            node = node.children[0]
        return _at(node)

    def expr(self, node) -> t.Node:  # noqa: ANN001
        if _is_token(node):  # a lone terminal (inlined ?rules never leave one, kept safe)
            raise AssertionError(f"unexpected token {node.type}")
        kind, c = node.data, node.children
        if kind == "number":
            return t.Number(_at(c[0]), c[0].literal)
        if kind == "pi":
            return t.Number(_at(c[0]), 3.141592653589793)  # M_PI
        if kind == "string":
            return t.String(_at(c[0]), c[0].literal)
        if kind == "vector":
            return t.VectorLiteral(_at(c[0]), (self.expr(c[1]), self.expr(c[3]), self.expr(c[5])))
        if kind == "call":
            return t.Call(_at(c[0]), str(c[0]), self._args(c[2:-1]))
        if kind == "name":
            return t.Name(_at(c[0]), str(c[0]))
        if kind == "paren":
            return t.Paren(_at(c[0]), self.expr(c[1]))
        if kind == "negate":
            return t.Negate(_at(c[0]), self.expr(c[1]))
        if kind == "assign":
            return t.Assign(_at(c[1]), str(c[0]), str(c[1]), self.expr(c[2]), _at(c[0]))
        if kind == "increment":
            one = t.Number(_at(c[1]), 1.0)
            return t.Assign(_at(c[1]), str(c[0]), "+=" if c[1].type == "INC" else "-=", one, _at(c[0]))
        if kind == "binary":
            return t.Binary(_at(c[1]), str(c[1]), self.expr(c[0]), self.expr(c[2]))
        raise AssertionError(f"unknown expression {kind}")


def _is_token(node, kind: str | None = None) -> bool:  # noqa: ANN001
    from lark import Token

    return isinstance(node, Token) and (kind is None or node.type == kind)


def _at(token) -> t.At:  # noqa: ANN001 - a lark Token
    return (token.line, token.column)
