"""Fuzzing BSL's front end and compiler with mutated corpus programs: every mutant either fails with a
BSLError (syntax, name, type, limit) or compiles and runs on a batch of points. Any other exception
(a Python TypeError, KeyError, RecursionError, a drjit error, ...) is a bug. Deterministic (a seeded
random.Random per chunk); loops are guarded by a small iteration limit."""

from __future__ import annotations

import glob
import os
import random
import traceback

import numpy as np
import pytest
from bsl_host import TestHost, run  # noqa: I001 - activates the backend first

from materials.bsl import BSLError, compiler, load_program
from materials.bsl.builtins import BUILTINS
from materials.bsl.lexer import tokenize

CORPUS = "/work/shared/corpus/shader"
SOURCES = {os.path.basename(p): open(p, encoding="latin-1").read()  # noqa: SIM115 - read once at import
           for p in sorted(glob.glob(os.path.join(CORPUS, "*.bsl")))}
CHUNKS = 12
PER_CHUNK = 80  # 960 mutants in all (about 20 s on two cores)

INSERTS = ["+", "-", "*", "/", "%", "^", "=", "+=", "-=", "*=", "/=", "%=", "++", "--", "==", "!=", "<", ">", "<=",
           ">=", "&&", "||", "(", ")", "[", "]", "{", "}", ";", ",", ".", ":", "!", "if", "else", "while", "for",
           "shader", "surface", "real", "color", "vector", "string", "PI", "0", "1", "-1", "0.5", "1e300", "1e-300",
           "3", "22", "1e5x", '""', '"marble.bsl"', '"clouds.bsl"', '"x"', '"1.5"', "x", "Col", "WPos", "TPos", "WNorm",
           "RDir", "Eye", "LDist", "Illum", "TNorm", "ONorm", "OPos", "LDir", "[1,2,3]", "[0,0,0]", "while (1)",
           "for (x=0;x<3;x++)", "shader()", 'shader("marble.bsl")', 'shader("rgb.bsl", WPos)',
           *(f"{name}(" for name in BUILTINS), *(f"{name}(WPos)" for name in BUILTINS)]

# Replacements that keep the syntax (so that most mutants reach the compiler and run).
SAME_KIND = {
    "IDENT": ["x", "f", "Col", "WPos", "TPos", "WNorm", "RDir", "Eye", "LDist", "Illum", "TNorm", "ONorm", "OPos",
              "LDir", "undeclared", *BUILTINS],
    "NUMBER": ["0", "1", "2", "0.5", "1e-6", "1e300", "100", "21", "22", "1e5", "3.7"],
    "STRING": ['""', '"marble.bsl"', '"clouds.bsl"', '"checker3D.bsl"', '"nothere.bsl"', '"x"', '"1.5"'],
    "TYPE": ["real", "color", "vector", "string"],
    **{op: ["+", "-", "*", "/", "%", "^", "==", "!=", "<", ">", "<=", ">=", "&&", "||"]
       for op in ("PLUS", "MINUS", "STAR", "SLASH", "PERCENT", "CARET", "EQ", "NE", "LT", "GT", "LE", "GE", "ANDAND",
                  "OROR")},
    **{op: ["=", "+=", "-=", "*=", "/=", "%="] for op in ("ASSIGN", "PLUSEQ", "MINUSEQ", "STAREQ", "SLASHEQ",
                                                          "PERCENTEQ")},
}
STATEMENTS = ["Col = WPos;", "Col = [1, 0, 0] * Col;", "x = 1;", "WNorm += bump(.1, 5);", "WPos = WPos * 2;",
              "while (getx(WPos) > 0) WPos = WPos - [1, 0, 0];", "while (getx(WPos) > 0) ;", "if (1) ; else ;",
              'shader("marble.bsl", getx(WPos), WPos);', 'shader("rgb.bsl", "2");', 'shader("clouds.bsl");',
              "for (Col = Col; getz(Col) < 3; Col = Col + [0, 0, 1]) Col = trace(WPos, RDir);", "{ real q; q++; }",
              "Col = getuv(TPos, [0, 1, 1], [0, 1, 1]);", "TNorm = ONorm;", "OPos = TPos;", "Eye = WPos;",
              "RDir = WPos;", "LDist = 3;", "setx(Col, 2);", "sety(WPos, 1);", "setz(TPos, 0);", "print(Col);",
              "Col = texturemap(\"nothere.ppm\", WPos);", "Col = [rand(), chaos(WPos, 3), noise(WPos)];"]


def _tokens(text: str) -> list:
    return list(tokenize(text))


def _spans(text: str) -> list[tuple[int, int]]:
    return [(tok.start_pos, tok.end_pos) for tok in _tokens(text)]


def _same_kind(text: str, rng: random.Random) -> str:
    tokens = [tok for tok in _tokens(text) if tok.type in SAME_KIND]
    if not tokens:
        return text
    tok = rng.choice(tokens)
    return text[:tok.start_pos] + rng.choice(SAME_KIND[tok.type]) + text[tok.end_pos:]


def _statement(text: str, rng: random.Random) -> str:
    ends = [tok.end_pos for tok in _tokens(text) if tok.type in ("SEMI", "LBRACE", "RBRACE")][:-1]
    if not ends:
        return text
    at = rng.choice(ends)
    return text[:at] + " " + rng.choice(STATEMENTS) + " " + text[at:]


def mutate(text: str, rng: random.Random) -> str:
    for _ in range(rng.choice((1, 1, 2, 3))):
        how = rng.randrange(16)
        if how >= 12:  # a token replaced by one of its kind
            text = _same_kind(text, rng)
            continue
        if how >= 9:  # a statement inserted after a ';', '{' or '}'
            text = _statement(text, rng)
            continue
        spans = _spans(text)
        if not spans or how == 8:  # truncate
            text = text[:rng.randrange(len(text) + 1)]
            continue
        a, b = spans[rng.randrange(len(spans))]
        if how == 0:  # delete a token
            text = text[:a] + text[b:]
        elif how == 1:  # duplicate a token
            text = text[:b] + " " + text[a:b] + text[b:]
        elif how in (2, 3):  # swap a token with another (the next one or anywhere)
            c, d = spans[rng.randrange(len(spans))] if how == 3 else spans[min(len(spans) - 1, spans.index((a, b)) + 1)]
            if c < a:
                a, b, c, d = c, d, a, b
            if b <= c:
                text = text[:a] + text[c:d] + text[b:c] + text[a:b] + text[d:]
        elif how in (4, 5):  # insert an operator, keyword, number, name, call
            at = rng.choice((a, b))
            text = text[:at] + " " + rng.choice(INSERTS) + " " + text[at:]
        elif how == 6:  # delete a character
            i = rng.randrange(len(text))
            text = text[:i] + text[i + 1:]
        else:  # duplicate a character
            i = rng.randrange(len(text))
            text = text[:i] + text[i] + text[i:]
    return text


def _points(n: int = 16) -> dict:
    rng = np.random.default_rng(7)
    wpos = rng.uniform(-1.5, 1.5, (n, 3))
    wpos[0] = (0.0, 0.0, 0.0)  # the centre: zero vectors for normalize and getuv
    wpos[1] = (0.0, 0.0, 1.0)  # a pole
    wnorm = wpos / np.maximum(np.linalg.norm(wpos, axis=1, keepdims=True), 1e-12)
    return {"wpos": wpos, "wnorm": wnorm, "eye": (0.0, -1.0, 6.0)}


POINTS = _points()


def _host() -> TestHost:
    return TestHost([((5.0, 5.0, 5.0), (1.0, 1.0, 1.0), 1.0), ((-5.0, 0.0, 2.0), (0.5, 0.2, 0.1), 1.0)],
                    offset=(0.0, 0.5, 0.0), ambient=(0.1, 0.1, 0.1), trace_colour=(0.3, 0.6, 0.9),
                    random=np.linspace(0.0, 0.95, 16), blocked=(1,))


def _check(path: str, text: str) -> str | None:
    """None if the mutant behaved (compiled and ran, or failed with a BSLError), else the failure."""
    try:
        prog = load_program(path, (), search=[CORPUS])
        got = run(prog, _host(), **POINTS)
        assert got.shape == (16, 3)
    except BSLError as err:
        err.format()  # the message itself must not fail
    except Exception:  # noqa: BLE001 - any other exception is the finding
        return f"mutant:\n{text}\n--- raised:\n{traceback.format_exc(limit=-6)}"
    return None


@pytest.mark.parametrize("chunk", range(CHUNKS))
def test_mutated_corpus_programs(tmp_path, monkeypatch, chunk) -> None:
    monkeypatch.setattr(compiler, "MAX_LOOP_ITERATIONS", 40)
    rng = random.Random(1996 + chunk)
    names = sorted(SOURCES)
    failures = []
    for i in range(PER_CHUNK):
        name = names[(chunk * PER_CHUNK + i) % len(names)]
        text = mutate(SOURCES[name], rng)
        path = str(tmp_path / f"mutant{i}.bsl")
        with open(path, "w", encoding="latin-1") as f:
            f.write(text)
        failure = _check(path, text)
        if failure:
            failures.append(f"[{name}, chunk {chunk}, case {i}] {failure}")
    if failures:
        pytest.fail(f"{len(failures)} mutants raised non-BSL errors; the first:\n" + "\n\n".join(failures[:2]),
                    pytrace=False)


def test_unmutated_corpus_programs_run() -> None:
    for name in SOURCES:
        failure = _check(os.path.join(CORPUS, name), SOURCES[name])
        assert failure is None, failure
