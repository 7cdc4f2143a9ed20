"""BSL's scanner (bsl-reference.md §2): flex-style, the longest match wins and on equal length the
rule listed first; characters no rule knows are skipped silently, as the original skips them (so
`!x` is `x`). The tokens feed lark's LALR parser (materials.bsl.syntax)."""

from __future__ import annotations

import re
from collections.abc import Iterator

from lark import Token

SINGLE = {"+": "PLUS", "-": "MINUS", "*": "STAR", "/": "SLASH", "%": "PERCENT", "^": "CARET", ";": "SEMI",
          ".": "DOT", ",": "COMMA", ":": "COLON", "(": "LPAR", ")": "RPAR", "[": "LSQB", "]": "RSQB",
          "{": "LBRACE", "}": "RBRACE", "=": "ASSIGN", ">": "GT", "<": "LT"}
DOUBLE = {"&&": "ANDAND", "||": "OROR", ">=": "GE", "<=": "LE", "==": "EQ", "!=": "NE", "+=": "PLUSEQ",
          "-=": "MINUSEQ", "*=": "STAREQ", "/=": "SLASHEQ", "%=": "PERCENTEQ", "++": "INC", "--": "DEC"}
KEYWORDS = {"else": "ELSE", "for": "FOR", "if": "IF", "surface": "SURFACE", "PI": "PI", "shader": "SHADER",
            "while": "WHILE", "real": "TYPE", "color": "TYPE", "vector": "TYPE", "string": "TYPE"}

_EXPONENT = r"(?:[eE][+-]?[0-9]+)?"
_NUMBER = re.compile(rf"[0-9]*\.[0-9]+{_EXPONENT}|[0-9]+\.[0-9]*{_EXPONENT}|[0-9]+{_EXPONENT}")
_WORD = re.compile(r"[A-Za-z0-9_]+")
_STRING = re.compile(r'"[A-Za-z0-9_.]*"')

# How the parser's messages name the terminals.
TERMINAL_NAMES = {
    "NUMBER": "a number", "IDENT": "a name", "STRING": "a string", "TYPE": "a type (real, color, vector, string)",
    "SURFACE": "'surface'", "SHADER": "'shader'", "IF": "'if'", "ELSE": "'else'", "FOR": "'for'",
    "WHILE": "'while'", "PI": "'PI'", "$END": "end of file",
    **{name: f"'{text}'" for text, name in {**SINGLE, **DOUBLE}.items()},
}  # fmt: skip


def tokenize(text: str) -> Iterator[Token]:
    """The tokens of a .bsl file with 1-based line and column (lark Tokens: type, value, line,
    column, start_pos). Numbers carry their float value as `value`, strings their text without
    the quotes."""
    pos, line, line_start = 0, 1, 0
    size = len(text)
    while pos < size:
        ch = text[pos]
        if ch == "\n":
            pos += 1
            line, line_start = line + 1, pos
            continue
        if text.startswith("//", pos):
            end = text.find("\n", pos)
            pos = size if end < 0 else end
            continue
        column = pos - line_start + 1
        two = text[pos:pos + 2]
        number = _NUMBER.match(text, pos)
        word = _WORD.match(text, pos)
        # Longest match; a tie between a number and a word goes to the number (listed first).
        if number and (word is None or number.end() >= word.end()):
            lexeme = number.group()
            yield _token("NUMBER", lexeme, pos, line, column, float(lexeme))
            pos = number.end()
        elif word:
            lexeme = word.group()
            yield _token(KEYWORDS.get(lexeme, "IDENT"), lexeme, pos, line, column, lexeme)
            pos = word.end()
        elif two in DOUBLE:
            yield _token(DOUBLE[two], two, pos, line, column, two)
            pos += 2
        elif ch in SINGLE:
            yield _token(SINGLE[ch], ch, pos, line, column, ch)
            pos += 1
        elif ch == '"' and (string := _STRING.match(text, pos)):
            yield _token("STRING", string.group(), pos, line, column, string.group()[1:-1])
            pos = string.end()
        else:
            pos += 1  # blanks, and everything the original's scanner skips: ! & | # @ $ ? ' \ ~ ` "


class BSLToken(Token):
    """A lark Token that also carries its value: a number's float, a string without its quotes."""

    __slots__ = ("literal",)


def _token(kind: str, lexeme: str, pos: int, line: int, column: int, value: object) -> Token:
    token = BSLToken(kind, lexeme, start_pos=pos, line=line, column=column, end_line=line,
                  end_column=column + len(lexeme), end_pos=pos + len(lexeme))
    token.literal = value
    return token
