"""Robustness: whatever the input, bsdl.parse returns a Scene or raises a BSDLError, quickly.

Mutated corpus scenes and random token soups (hypothesis), plus explicit pathological inputs:
binary junk, truncation, deep nesting, huge lines, macro bombs, recursive includes."""

from __future__ import annotations

import contextlib
import os
import random
import shutil
import signal
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bsdl
import bsdl.preprocess
from bsdl.info import summarize
from bsdl.keywords import KEYWORDS
from bsdl.lexer import SourceMap

CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus"
HAVE_CPP = shutil.which("cpp") is not None
TEXT_SUFFIXES = {".bsdl3", ".inc", ".bsl", ".wrl"}
FUZZ = settings(max_examples=150, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
# One parse of a small scene takes milliseconds; this only catches hangs (e.g. regex backtracking),
# so it is generous: a loaded machine must not trip it. Speed is measured in bench/parse.py.
PARSE_LIMIT_S = 120


class Timeout(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: int, what: str = "parse") -> Iterator[None]:
    """Fail (cleanly: a traceback through the interrupted frame can upset pytest) when the
    block runs longer than `seconds`."""

    def expired(signum, frame):  # noqa: ANN001
        raise Timeout

    previous = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    except Timeout:
        pytest.fail(f"{what} did not finish within {seconds} s", pytrace=False)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def check_parse(path: Path, **options: object) -> bsdl.Scene | bsdl.BSDLError:
    """Parse; only a Scene or a BSDLError may come out, and both must be printable."""
    try:
        with time_limit(PARSE_LIMIT_S):
            scene = bsdl.parse(path, **options)
    except bsdl.BSDLError as err:
        text = err.format()
        assert isinstance(text, str) and err.message
        assert str(err) == text
        return err
    assert isinstance(scene, bsdl.Scene)
    for warning in scene.warnings:
        assert isinstance(warning.format(), str)
    with time_limit(PARSE_LIMIT_S, "summarize (render-anim info)"):
        summarize(scene)
    return scene


@pytest.fixture(scope="session")
def corpus_copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The corpus's text files in a scratch folder, so mutants sit next to their includes."""
    if not CORPUS.is_dir():
        pytest.skip(f"no corpus at {CORPUS}")
    root = tmp_path_factory.mktemp("corpus")
    for src in CORPUS.rglob("*"):
        if src.is_file() and src.suffix in TEXT_SUFFIXES:
            dst = root / src.relative_to(CORPUS)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
    return root


def corpus_sources() -> list[str]:
    if not CORPUS.is_dir():
        return ["missing"]
    return sorted(str(p.relative_to(CORPUS)) for p in [*CORPUS.rglob("*.bsdl3"), *CORPUS.rglob("*.inc")]
                  if p.stat().st_size > 100)


INTERESTING = [
    b"{", b"}", b";", b";;", b"{}", b"(", b")", b"[", b"]", b",", b'"', b"-", b"*", b"/", b"+", b"::", b"3D::",
    b"1e5", b".5e3", b"1e-5", b"define ", b"const ", b"using 3D;", b"using X;", b"namespace", b"verbatim ",
    b"#include \"nothere.inc\"\n", b"#include \"viewing.bsdl3\"\n", b"#define sphere box\n", b"#if 0\n", b"#endif\n",
    b"/*", b"*/", b"//", b"\n", b"\x00", b"\xff\xfe", b"\xc3\x28", b"\r\n", b"\t", b"=", b"@",
    b"list {", b"sphere(1,[0,0,0]);", b"define x list { ", b'file "x.bsdl3";', b"[[1,0,0],[0,1,0],[0,0,1]]",
    b"\"a\"+", b"sqrt(-1)", b"rand()", b"0", b"-0", b"1/0", b"99999999999999999999999999",
]


@st.composite
def mutated(draw: st.DrawFn, original: bytes) -> bytes:
    data = bytearray(original)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["delete", "insert", "replace", "duplicate_line", "swap_lines", "truncate",
                                   "token"]))
        pos = draw(st.integers(0, len(data)))
        if op == "delete":
            del data[pos:pos + draw(st.integers(1, 64))]
        elif op == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=16))
        elif op == "replace":
            end = pos + draw(st.integers(1, 32))
            data[pos:end] = draw(st.binary(min_size=1, max_size=32))
        elif op == "token":
            data[pos:pos] = draw(st.sampled_from(INTERESTING))
        elif op == "truncate":
            del data[pos:]
        else:
            lines = bytes(data).split(b"\n")
            i = draw(st.integers(0, len(lines) - 1))
            j = draw(st.integers(0, len(lines) - 1))
            if op == "duplicate_line":
                lines.insert(i, lines[i])
            else:
                lines[i], lines[j] = lines[j], lines[i]
            data = bytearray(b"\n".join(lines))
    return bytes(data)


@pytest.mark.integration
@FUZZ
@given(data=st.data())
def test_mutated_corpus_scenes(corpus_copy: Path, data: st.DataObject) -> None:
    source = corpus_copy / data.draw(st.sampled_from(corpus_sources()), label="source")
    mutant = data.draw(mutated(source.read_bytes()), label="mutant")
    path = source.with_name(f"fuzz-{os.getpid()}.bsdl3")
    path.write_bytes(mutant)
    check_parse(path)


# ------------------------------------------------------------------------------ token soups

WORDS = sorted({*KEYWORDS, *(a for spec in KEYWORDS.values() for a in spec.attrs)})
TOKENS = [
    *WORDS, "define", "const", "namespace", "using", "verbatim", "3D", "3D::", "::", "X", "X::", "{", "}", ";", "(",
    ")", "[", "]", ",", "+", "-", "*", "/", "1", "0", "-1", "2.5", "1e5", "1e-5", ".5", '"s"', '"curve"', '"id"',
    '"3"', "[0,0,0]", "[1,2,3]", "[1,2]", "(1, [0,0,0])", "sin", "sqrt", "rand", "=", "\n",
]


@pytest.mark.integration
@FUZZ
@given(tokens=st.lists(st.sampled_from(TOKENS), max_size=80))
def test_token_soup(tmp_path_factory: pytest.TempPathFactory, tokens: list[str]) -> None:
    path = tmp_path_factory.getbasetemp() / f"soup-{os.getpid()}.bsdl3"
    path.write_text("using 3D;\n" + " ".join(tokens) + "\n")
    check_parse(path)


NUMBERS = st.one_of(st.integers(-3, 3).map(str), st.sampled_from(["0.5", "1e-6", "100", "1e5", "-0", "2.5"]))
VECTORS = st.lists(NUMBERS, min_size=1, max_size=5).map(lambda xs: "[" + ", ".join(xs) + "]")
ATOMS = st.one_of(NUMBERS, VECTORS, st.sampled_from(['"curve"', '"sin"', '"x.bsl"', '"3"', "sin(30)", "rand()",
                                                      "[[1,0,0],[0,1,0],[0,0,1]]", "[[1,0],[0,1]]"]))
VALUES = st.recursive(ATOMS, lambda inner: st.tuples(inner, st.sampled_from(["+", "-", "*", "/"]), inner).map(
    lambda t: f"{t[0]} {t[1]} {t[2]}"), max_leaves=4)


def _spec(children: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    params = st.lists(VALUES, max_size=6).map(
        lambda vs: "" if not vs else (f" {vs[0]}" if len(vs) == 1 else " (" + ", ".join(vs) + ")"))
    block = st.lists(children, min_size=1, max_size=4).map(lambda cs: " { " + " ".join(cs) + " };")
    return st.tuples(st.sampled_from(WORDS), params, st.one_of(st.just(";"), block)).map("".join)


SPECIFIERS = st.recursive(_spec(st.nothing()) | st.sampled_from(["nullobject;"]), _spec, max_leaves=12)


@pytest.mark.integration
@FUZZ
@given(specs=st.lists(SPECIFIERS, min_size=1, max_size=5))
def test_random_specifier_trees(tmp_path_factory: pytest.TempPathFactory, specs: list[str]) -> None:
    """Well-formed syntax with random keywords, parameters and children: exercises every
    builder with wrong counts, types and children."""
    path = tmp_path_factory.getbasetemp() / f"tree-{os.getpid()}.bsdl3"
    path.write_text("using 3D;\n" + "\n".join(specs) + "\n")
    result = check_parse(path)
    # the syntax is valid, so only semantic errors may be fatal (incompatible operands, nesting)
    if isinstance(result, bsdl.BSDLError):
        assert isinstance(result, (bsdl.BSDLTypeError, bsdl.BSDLLimitError)), result.format()


# ------------------------------------------------------------------------------ explicit inputs


def test_binary_junk(tmp_path: Path) -> None:
    rng = random.Random(1996)
    for i in range(5):
        path = tmp_path / f"junk{i}.bsdl3"
        path.write_bytes(rng.randbytes(16_384))
        check_parse(path)
    path = tmp_path / "junk-after-using.bsdl3"
    path.write_bytes(b"using 3D;\n" + rng.randbytes(16_384))
    check_parse(path)


@pytest.mark.parametrize(
    "data",
    [
        b"using 3D;\x00sphere(1,[0,0,0]);\n",
        b'using 3D;\ntext(1, 0.1, "\xff\xfe\x00");\n',
        b"using 3D;\nsphere(1,[0,0,0]) { name \"\xc3\x28\"; };\n",
        b"\xef\xbb\xbfusing 3D;\nsphere(1,[0,0,0]);\n",  # a UTF-8 byte order mark
        b"using 3D;\r\nsphere(1,[0,0,0]);\r\n",
        b"using 3D;\rsphere(1,[0,0,0]);\r",
        b"\x0c\x0b using 3D;",
        b"",
        b"using 3D;",
        b";",
        b"}",
        b"#",
        b"# 1 \"other\"\n",
        b"#line 99999999999999999999\nusing 3D;\n",
        b"\\\n\\\n",
    ],
)
def test_odd_bytes(data: bytes, tmp_path: Path) -> None:
    path = tmp_path / "odd.bsdl3"
    path.write_bytes(data)
    check_parse(path)


@pytest.mark.parametrize("engine", [pytest.param("cpp", marks=pytest.mark.skipif(not HAVE_CPP, reason="no cpp")),
                                    "pcpp"])
def test_nul_and_latin1_are_read_with_both_preprocessors(engine: str, tmp_path: Path) -> None:
    path = tmp_path / "latin1.bsdl3"
    path.write_bytes('using 3D;\n// Würfel\ntext(1, 0.1, "Größe");\n'.encode("latin-1"))
    scene = check_parse(path, preprocessor=engine)
    assert isinstance(scene, bsdl.Scene)
    assert scene.objects[0].text == "Größe"


@pytest.mark.integration
@pytest.mark.parametrize("fraction", [0.2, 0.5, 0.8])
def test_truncated_corpus_files(fraction: float, corpus_copy: Path) -> None:
    for name in corpus_sources():
        source = corpus_copy / name
        data = source.read_bytes()
        path = source.with_name(f"truncated-{os.getpid()}.bsdl3")
        path.write_bytes(data[: int(len(data) * fraction)])
        check_parse(path)


def test_ten_thousand_nested_braces(tmp_path: Path) -> None:
    path = tmp_path / "braces.bsdl3"
    path.write_text("using 3D;\n" + "list {" * 10_000)
    err = check_parse(path)
    assert isinstance(err, bsdl.BSDLLimitError)
    path.write_text("using 3D;\n" + "list {\n" * 10_000 + "sphere(1, [0,0,0]);\n" + "}\n" * 10_000)
    err = check_parse(path)
    assert isinstance(err, bsdl.BSDLLimitError)
    assert err.line == 2 + 256


@pytest.mark.parametrize(
    "expr",
    ["(" * 10_000 + "1" + ")" * 10_000, "-" * 10_000 + "1", "+".join(["1"] * 50_000), "*".join(["1"] * 50_000),
     "[" * 3_000 + "1" + "]" * 3_000, "sin(" * 2_000 + "1" + ")" * 2_000],
)
def test_deep_expressions(expr: str, tmp_path: Path) -> None:
    path = tmp_path / "expr.bsdl3"
    path.write_text(f"using 3D;\nconst x {expr};\nsphere(1, [0,0,0]);\n")
    result = check_parse(path)
    assert isinstance(result, bsdl.Scene)


@pytest.mark.integration
def test_five_megabyte_single_lines(tmp_path: Path) -> None:
    path = tmp_path / "long.bsdl3"
    size = 5 * 1024 * 1024
    path.write_text('using 3D; text(1, 0.1, "' + "x" * size + '");')
    scene = check_parse(path)
    assert len(scene.objects[0].text) == size
    path.write_text("using 3D; // " + "x" * size + "\nsphere(1, [0,0,0]);\n")
    assert len(check_parse(path).objects) == 1
    path.write_text("using 3D; " + "=" * size + " sphere(1, [0,0,0]);")
    scene = check_parse(path)
    assert len(scene.objects) == 1 and len(scene.warnings) <= 5
    path.write_text("using 3D; " + "a" * size + ";")
    check_parse(path)


@pytest.mark.integration
def test_one_megabyte_line_of_specifiers(tmp_path: Path) -> None:
    """Within check_parse's hang limit; its speed is in bench/parse.py (one-line scene)."""
    path = tmp_path / "wide.bsdl3"
    path.write_text("using 3D; list { " + "sphere(1, [0,0,0]); " * 50_000 + "};")
    scene = check_parse(path)
    assert len(scene.objects[0].items) == 50_000


def test_many_warnings_on_one_line_align_it_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Locating each warning in a long line must not be quadratic: the line is aligned with its
    original once, not once per warning (counted, not timed)."""
    alignments = []
    real = SourceMap._alignment

    def counting(self: SourceMap, out_line: int, loc: bsdl.Loc) -> list[int] | bool:
        alignments.append(out_line)
        return real(self, out_line, loc)

    monkeypatch.setattr(SourceMap, "_alignment", counting)
    path = tmp_path / "warnings.bsdl3"
    path.write_text("using 3D; " + "sphere(1e5, [0,0,0]); " * 500)  # two warnings each
    scene = check_parse(path)
    assert len(scene.warnings) >= 1000
    assert len(alignments) <= 2


def test_unclosed_literal_parameter_list_does_not_backtrack(tmp_path: Path) -> None:
    """Exponential backtracking over 200 vectors would never end: check_parse's limit catches it."""
    path = tmp_path / "unclosed.bsdl3"
    path.write_text("using 3D;\npolygon(" + ", ".join(["[0, 0, 0]"] * 200) + ";\n")
    assert isinstance(check_parse(path), bsdl.BSDLSyntaxError)


@pytest.mark.integration
@pytest.mark.skipif(not HAVE_CPP, reason="the bomb test needs GNU cpp (pcpp is far too slow for it)")
def test_exponential_define_bomb(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(bsdl.preprocess, "MAX_OUTPUT_BYTES", 1 << 20)
    lines = ["using 3D;", "#define a0 1"] + [f"#define a{i} a{i - 1}+a{i - 1}" for i in range(1, 41)]
    path = tmp_path / "bomb.bsdl3"
    path.write_text("\n".join([*lines, "const x a40;"]) + "\n")
    err = check_parse(path)  # refused within check_parse's hang limit, not expanded to 2^40 terms
    assert isinstance(err, bsdl.BSDLLimitError)
    assert "runaway" in err.message or "exceeds" in err.message
    # a small expansion within the limit is fine
    path.write_text("\n".join([*lines[:14], "const x a12;", "sphere(x, [0,0,0]);"]) + "\n")
    scene = check_parse(path)
    assert scene.objects[0].radius == 4096.0


@pytest.mark.parametrize("engine", [pytest.param("cpp", marks=pytest.mark.skipif(not HAVE_CPP, reason="no cpp")),
                                    "pcpp"])
def test_recursive_include(engine: str, tmp_path: Path) -> None:
    (tmp_path / "a.inc").write_text('sphere(1, [0,0,0]);\n#include "b.inc"\n')
    (tmp_path / "b.inc").write_text('#include "a.inc"\n')
    path = tmp_path / "scene.bsdl3"
    path.write_text('using 3D;\n#include "a.inc"\n')
    err = check_parse(path, preprocessor=engine)
    assert isinstance(err, bsdl.BSDLIncludeError)


def test_long_include_chain(tmp_path: Path) -> None:
    for i in range(300):
        (tmp_path / f"c{i}.inc").write_text(f'#include "c{i + 1}.inc"\n' if i < 299 else "sphere(1, [0,0,0]);\n")
    path = tmp_path / "scene.bsdl3"
    path.write_text('using 3D;\n#include "c0.inc"\n')
    check_parse(path)


def test_include_of_a_directory_or_binary(tmp_path: Path) -> None:
    (tmp_path / "dir.inc").mkdir()
    (tmp_path / "bin.inc").write_bytes(bytes(range(256)) * 16)
    for name in ("dir.inc", "bin.inc"):
        path = tmp_path / f"scene-{name}.bsdl3"
        path.write_text(f'using 3D;\n#include "{name}"\n')
        check_parse(path)


def test_recursive_file_proxy_chain(tmp_path: Path) -> None:
    for i in range(20):
        (tmp_path / f"p{i}.bsdl3").write_text(f'using 3D;\nfile "p{(i + 1) % 20}.bsdl3";\n')
    result = check_parse(tmp_path / "p0.bsdl3")
    assert isinstance(result, bsdl.Scene)
    assert any("recursive" in w.message for w in result.warnings)


def test_many_definitions_used_exponentially(tmp_path: Path) -> None:
    """Definitions nest shared geometry: 2^40 uses must not be expanded by the parser, nor by
    `render-anim info`'s summary."""
    lines = ["using 3D;", "define d0 sphere(1, [0,0,0]);"]
    lines += [f"define d{i} list {{ d{i - 1}; d{i - 1} {{ translate [1,0,0]; }}; }};" for i in range(1, 41)]
    path = tmp_path / "dag.bsdl3"
    path.write_text("\n".join([*lines, "d40;"]) + "\n")
    with time_limit(10):
        scene = bsdl.parse(path)
    assert scene.objects[0].target.items[0].target is scene.objects[0].target.items[1].target
    with time_limit(5, "summarize() of 2^40 shared uses (it walks every path through the definitions)"):
        summary = summarize(scene)
    assert summary["primitives"] == {"sphere": 2 ** 40}
