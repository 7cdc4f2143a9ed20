"""Lexer quirks (reference 2.2): flex's longest match, then rule order; skipped characters;
comments; the literal fast paths giving exactly what the general expression rules give."""

from __future__ import annotations

import dataclasses

import pytest

import bsdl
from bsdl import nodes as n
from bsdl.errors import Diagnostics
from bsdl.lexer import SourceMap, tokenize


def lex(text: str) -> list[tuple[str, object]]:
    """(type, value) of every token of already preprocessed `text`."""
    diagnostics = Diagnostics()
    return [(t.type, t.value) for t in tokenize(text, SourceMap("<test>"), diagnostics)]


def lex_types(text: str) -> list[str]:
    return [t for t, _ in lex(text)]


def strip_locs(value: object) -> object:
    """A node tree with every Loc replaced by None (to compare scenes written differently)."""
    if isinstance(value, bsdl.Loc):
        return None
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return type(value).__name__, tuple(
            (f.name, strip_locs(getattr(value, f.name))) for f in dataclasses.fields(value)
        )
    if isinstance(value, tuple):
        return tuple(strip_locs(v) for v in value)
    return value


def messages(scene: bsdl.Scene) -> list[str]:
    return [w.message for w in scene.warnings]


# ------------------------------------------------------------------------------ identifiers


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("3D", [("IDENT", "3D")]),
        ("2x", [("IDENT", "2x")]),
        ("a.b", [("IDENT", "a.b")]),
        ("x:y", [("IDENT", "x:y")]),
        ("a.b.c:d", [("IDENT", "a.b.c:d")]),
        ("a.", [("IDENT", "a.")]),
        ("a:", [("IDENT", "a:")]),
        (".a", [("IDENT", ".a")]),
        # `a.` is the longest identifier; `.b` starts a new one
        ("a..b", [("IDENT", "a."), ("IDENT", ".b")]),
        ("defines", [("IDENT", "defines")]),
        ("define.", [("IDENT", "define.")]),
        ("usingX", [("IDENT", "usingX")]),
        ("0x10", [("IDENT", "0x10")]),  # no hex numbers: digits then a letter is a name
        ("_9", [("IDENT", "_9")]),
    ],
)
def test_identifier_forms(text: str, expected: list) -> None:
    assert lex(text) == expected


@pytest.mark.parametrize(
    ("text", "kind"),
    [("define", "DEFINE"), ("const", "CONST"), ("namespace", "NAMESPACE"), ("verbatim", "VERBATIM"),
     ("using", "USING")],
)
def test_the_five_keywords(text: str, kind: str) -> None:
    assert lex_types(text) == [kind]


def test_keywords_are_case_sensitive() -> None:
    assert lex_types("Define USING Const") == ["IDENT", "IDENT", "IDENT"]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("3D::box", [("SCOPE", "3D"), ("IDENT", "box")]),
        ("BOOGALegos_Local::x", [("SCOPE", "BOOGALegos_Local"), ("IDENT", "x")]),
        ("::sin", [("SCOPE", ""), ("IDENT", "sin")]),
        ("a.b::c", [("SCOPE", "a.b"), ("IDENT", "c")]),
    ],
)
def test_scope_prefix(text: str, expected: list) -> None:
    assert lex(text) == expected


def test_using_3d_and_scoped_keywords(parse_scene) -> None:
    scene = parse_scene("using 3D;\n3D::box([0,0,0],[1,1,1]);\nbox([1,1,1],[2,2,2]);\n")
    assert [type(o) for o in scene.objects] == [n.Box, n.Box]
    assert scene.warnings == ()


def test_scoped_keyword_works_without_using(parse_scene) -> None:
    scene = parse_scene("3D::sphere(1, [0,0,0]);\n3D::list { sphere(2, [0,0,0]); };\n")
    assert isinstance(scene.objects[0], n.Sphere)
    # the block of 3D::list is looked up in 3D although the current namespace is the global one
    assert isinstance(scene.objects[1].items[0], n.Sphere)
    assert scene.warnings == ()


def test_dots_and_colons_in_constant_names(parse_scene) -> None:
    scene = parse_scene("using 3D;\nconst a.b 2;\nconst x:y 3;\nsphere(a.b, [x:y, 0, 0]);\n")
    sphere = scene.objects[0]
    assert (sphere.radius, sphere.center) == (2.0, (3.0, 0.0, 0.0))


# ------------------------------------------------------------------------------ numbers


@pytest.mark.parametrize(
    ("text", "value"),
    [("1e-5", 1e-5), ("1e+5", 1e5), ("1.5e3", 1500.0), ("5.e3", 5000.0), ("2E-2", 0.02), ("12", 12.0),
     ("1.", 1.0), (".5", 0.5), ("0.25", 0.25), (".5e-1", 0.05), ("1.5E+2", 150.0)],
)
def test_numbers(text: str, value: float, parse_scene) -> None:
    assert lex_types(text) == ["NUMBER"]
    scene = parse_scene(f"using 3D;\nsphere({text}, [0,0,0]);\n")
    assert scene.objects[0].radius == pytest.approx(value)
    assert scene.warnings == ()


@pytest.mark.parametrize("text", ["1e5", "2E10", ".5e3", "1e0"])
def test_unsigned_exponent_is_an_identifier(text: str, parse_scene) -> None:
    """`1e5` matches the identifier rule with the same length, which flex lists first."""
    assert lex(text) == [("IDENT", text)]
    scene = parse_scene(f"using 3D;\nsphere(2, [{text}, 1, 1]);\n")
    assert scene.objects[0].center == (0.0, 1.0, 1.0)  # an unknown constant counts as 0
    (warning,) = scene.warnings
    assert text in warning.message
    assert isinstance(warning.to_error(), bsdl.BSDLNameError)
    assert (warning.loc.line, warning.loc.column) == (2, len("sphere(2, [") + 1)


def test_unsigned_exponent_as_radius_gives_a_degenerate_sphere(parse_scene) -> None:
    scene = parse_scene("using 3D;\nsphere(1e5, [0,0,0]);\n")
    assert scene.objects == ()
    assert any("1e5" in m for m in messages(scene))
    assert any("degenerate sphere" in m for m in messages(scene))


def test_minus_is_an_operator_not_part_of_a_number() -> None:
    assert lex_types("-1") == ["MINUS", "NUMBER"]
    assert lex_types("1-2") == ["NUMBER", "MINUS", "NUMBER"]


# ------------------------------------------------------------------------------ strings


def test_string_quotes_are_removed_and_there_are_no_escapes(parse_scene) -> None:
    assert lex('"a;b c"') == [("STRING", "a;b c")]
    scene = parse_scene('using 3D;\ntext(1, 0.1, "a\\n{b}") { font "MONO_ROMAN"; };\n')
    assert scene.objects[0].text == "a\\n{b}"
    assert scene.objects[0].font == "MONO_ROMAN"


@pytest.mark.parametrize("params", ['(1, 0.1, "http://a/b")', '(1, 0.1, "http://a/b" + "")'])
def test_double_slash_inside_a_string_is_not_a_comment(params: str, parse_scene) -> None:
    scene = parse_scene(f"using 3D;\ntext {params};\n")
    assert scene.objects[0].text == "http://a/b"


# ------------------------------------------------------------------------------ skipped characters


def test_equals_sign_is_skipped_with_a_warning(parse_scene) -> None:
    scene = parse_scene("using 3D;\ncamera { perspective { fov = 60; }; };\n")
    assert scene.objects[0].viewing.fov == (60.0,)
    (warning,) = scene.warnings
    assert "'='" in warning.message
    assert (warning.loc.line, warning.loc.column) == (2, len("camera { perspective { fov ") + 1)


@pytest.mark.parametrize("char", list("=!@'&|<>%^\\$?"))
def test_other_characters_are_skipped(char: str, parse_scene) -> None:
    scene = parse_scene(f"using 3D;\nsphere {char} (1, [0,0,0]);\n")
    assert isinstance(scene.objects[0], n.Sphere)
    # (cpp adds its own warning for an unpaired quote)
    ours = [w for w in scene.warnings if not w.message.startswith("preprocessor:")]
    assert len(ours) == 1
    assert repr(char) in ours[0].message
    assert (ours[0].loc.line, ours[0].loc.column) == (2, len("sphere ") + 1)


@pytest.mark.parametrize("text", ["sphere(1, [0,0,0]) . ;", "sphere(1, [0,0,0]) : ;"])
def test_lone_dot_or_colon_is_skipped(text: str, parse_scene) -> None:
    scene = parse_scene(f"using 3D;\n{text}\n")
    assert isinstance(scene.objects[0], n.Sphere)
    assert len(scene.warnings) == 1


def test_skipped_character_warnings_are_capped_per_character(parse_scene) -> None:
    scene = parse_scene("using 3D;\n" + "= " * 50 + "sphere(1, [0,0,0]);\n")
    assert len(scene.objects) == 1
    assert 1 <= len(scene.warnings) <= 5


# ------------------------------------------------------------------------------ comments, blanks


def test_line_comments_and_block_comments(parse_scene) -> None:
    scene = parse_scene(
        "using 3D; // the 3D namespace\n"
        "// sphere(9, [0,0,0]);\n"
        "sphere(1, [0,0,0]); // sphere(8, [0,0,0]);\n"
        "/* sphere(7, [0,0,0]);\n   still comment */ sphere(2, [0,0,0]);\n"
    )
    assert [o.radius for o in scene.objects] == [1.0, 2.0]
    # the sphere after the block comment is on line 5 of the file
    assert scene.objects[1].loc.line == 5


def test_crlf_line_endings_and_tabs(parse_scene) -> None:
    lf = "using 3D;\nlist {\n\tsphere(1, [0,0,0]);\n\tbox([0,0,0], [1,1,1]);\n};\n"
    crlf = parse_scene(lf.replace("\n", "\r\n"), name="crlf.bsdl3")
    plain = parse_scene(lf, name="lf.bsdl3")
    assert strip_locs(crlf.objects) == strip_locs(plain.objects)
    assert crlf.warnings == ()
    assert crlf.objects[0].items[1].loc.line == 4


def test_empty_and_comment_only_files(parse_scene) -> None:
    assert parse_scene("").objects == ()
    assert parse_scene("// nothing\n/* at all */\n").objects == ()


# ------------------------------------------------------------------------------ statement ends


def test_optional_semicolon_after_block(parse_scene) -> None:
    with_semi = parse_scene("using 3D;\nlist { list { sphere(1, [0,0,0]); }; };\n", name="a.bsdl3")
    without = parse_scene("using 3D;\nlist { list { sphere(1, [0,0,0]); } }\n", name="b.bsdl3")
    assert strip_locs(with_semi.objects) == strip_locs(without.objects)
    assert isinstance(with_semi.objects[0].items[0].items[0], n.Sphere)


@pytest.mark.parametrize(
    ("text", "column"),
    [
        ("list { sphere(1, [0,0,0]); };;", len("list { sphere(1, [0,0,0]); };") + 1),
        ("sphere(1, [0,0,0]);;", len("sphere(1, [0,0,0]);") + 1),
        ("list { sphere(1, [0,0,0]);; };", len("list { sphere(1, [0,0,0]);") + 1),
    ],
)
def test_double_semicolon_is_a_syntax_error(text: str, column: int, parse_error) -> None:
    err = parse_error(f"using 3D;\n{text}\n", bsdl.BSDLSyntaxError)
    assert (err.line, err.column) == (2, column)
    assert "';'" in err.message


@pytest.mark.parametrize("text", ["list { }", "list {};", "sphere(1, [0,0,0]) {}", "camera { perspective {}; };"])
def test_empty_block_is_a_syntax_error(text: str, parse_error) -> None:
    err = parse_error(f"using 3D;\n{text}\n", bsdl.BSDLSyntaxError)
    assert err.line == 2
    assert "}" in err.message
    assert "empty block" in (err.hint or "")


def test_parameter_list_without_parentheses_is_a_syntax_error(parse_error) -> None:
    err = parse_error("using 3D;\ncamera { perspective { resolution 600, 600; }; };\n", bsdl.BSDLSyntaxError)
    assert (err.line, err.column) == (2, len("camera { perspective { resolution 600") + 1)


def test_parenthesised_single_value_is_one_parameter(parse_scene) -> None:
    scene = parse_scene(
        "using 3D;\ncamera { perspective { fov (60); }; };\n"
        "sphere(1, [0,0,0]) { scale (2)*[1,1,1]; phong { specpow(50); }; };\n"
    )
    assert scene.objects[0].viewing.fov == (60.0,)
    assert scene.objects[1].transform[0] == 2.0
    assert scene.objects[1].materials[0].specpow == 50
    assert scene.warnings == ()


# ------------------------------------------------------------------------------ fast paths


VECTOR_PAIRS = [
    ("[1, -2, 3.5]", "[1+0, -(2), 3.5*1]"),
    ("[1e-5,2,3]", "[1e-5+0, 2, 3]"),
    ("[ - 1 , - 2 ,-3 ]", "[0-1, -2*1, -(3)]"),
    ("[.5, 5., 1.5e3]", "[0.5+0, 5.0*1, 1500]"),
    ("[0,0,0]", "[0*1, -0+0, 0]"),
    ("[1.5E+2,2e-1,-3E+0]", "[150*1, 0.2+0, -3+0]"),
]


@pytest.mark.parametrize(("fast", "general"), VECTOR_PAIRS)
def test_vector_fast_path_equals_general_path(fast: str, general: str, parse_scene) -> None:
    kinds = lex_types(fast)
    a = parse_scene(f"using 3D;\nsphere(1, {fast});\nconst c {fast};\nsphere(2, c);\n", name="fast.bsdl3")
    b = parse_scene(f"using 3D;\nsphere(1, {general});\nconst c {general};\nsphere(2, c);\n", name="general.bsdl3")
    assert strip_locs(a.objects) == strip_locs(b.objects)
    assert [o.center for o in a.objects] == [o.center for o in b.objects]
    assert all(isinstance(x, float) for x in a.objects[0].center)
    assert kinds != lex_types(general)  # the two really go through different paths


def test_vector_fast_path_keeps_signed_zero_like_general_path(parse_scene) -> None:
    a = parse_scene("using 3D;\nsphere(1, [-0, 0, 1]);\n", name="a.bsdl3").objects[0].center
    b = parse_scene("using 3D;\nsphere(1, [-(0), 0, 1]);\n", name="b.bsdl3").objects[0].center
    assert [repr(x) for x in a] == [repr(x) for x in b]


def test_vector_with_unsigned_exponent_takes_general_path(parse_scene) -> None:
    scene = parse_scene("using 3D;\nsphere(1, [1e5, 2, 3]);\n")
    assert scene.objects[0].center == (0.0, 2.0, 3.0)
    assert len(scene.warnings) == 1


PARAM_PAIRS = [
    ("sphere", "(1, [0, 0, 0])", "(1+0, [0,0,0]*1)"),
    ("text", '(10, 1, "Hi")', '(10*1, 1+0, "H" + "i")'),
    ("sphere", '("3", [1, -2, 3])', '("3" + "", [1, -2, 3]+[0,0,0])'),
    ("cone", "(1.5, [1,2,3], 2.5e-1, [4,5,6])", "(-(-1.5), [1,2,3], 0.25, [4,5,6])"),
    ("sphere", "( 2 , [ 1 , 2 , 3 ] )", "(1+1, [1,2,3])"),
    ("sphere", "(-1, [0,0,0])", "(0-1, [0,0,0])"),  # rejected the same way
    ("shader", '("x.bsl", 1, [1, 2], "s")', '("x" + ".bsl", 1+0, [1, 2]*1, "s")'),
]


@pytest.mark.parametrize(("keyword", "fast", "general"), PARAM_PAIRS)
def test_literal_parameter_list_equals_general_path(keyword: str, fast: str, general: str, parse_scene) -> None:
    body = f"{keyword}{fast};" if keyword != "shader" else f"sphere(1, [0,0,0]) {{ {keyword}{fast}; }};"
    a = parse_scene(f"using 3D;\n{body}\n", name="fast.bsdl3")
    body = f"{keyword}{general};" if keyword != "shader" else f"sphere(1, [0,0,0]) {{ {keyword}{general}; }};"
    b = parse_scene(f"using 3D;\n{body}\n", name="general.bsdl3")
    assert strip_locs(a.objects) == strip_locs(b.objects)
    assert messages(a) == messages(b)


def test_literal_parameter_list_with_wrong_types_warns_like_general_path(parse_scene) -> None:
    a = parse_scene('using 3D;\nsphere([0,0,0], 1);\n', name="a.bsdl3")
    b = parse_scene('using 3D;\nsphere([0,0,0]+[0,0,0], 1+0);\n', name="b.bsdl3")
    assert a.objects == b.objects == ()
    assert messages(a) == messages(b)
    assert "expecting Real value as 1. parameter" in messages(a)[0]


def test_literal_function_arguments_equal_general_path(parse_scene) -> None:
    a = parse_scene("using 3D;\nsphere(pow(2, 3), [0,0,0]);\n", name="a.bsdl3")
    b = parse_scene("using 3D;\nsphere(pow(1+1, 3*1), [0,0,0]);\n", name="b.bsdl3")
    assert a.objects[0].radius == b.objects[0].radius == 8.0


def test_unclosed_long_parameter_list_does_not_hang() -> None:
    """An unclosed literal list must fail fast (a regex with nested blanks can backtrack
    exponentially)."""
    text = "using 3D; polygon(" + ", ".join(["[0, 0, 0]"] * 60) + ";\n"
    kinds = lex_types(text)  # would not return for minutes with exponential backtracking
    assert kinds.count("VECTOR") == 60


def test_tokens_carry_positions_of_the_preprocessed_text() -> None:
    tokens = list(tokenize("using 3D;\n  sphere;\n", SourceMap("<test>"), Diagnostics()))
    sphere = next(t for t in tokens if t.value == "sphere")
    assert (sphere.line, sphere.column) == (2, 3)


def test_line_markers_set_file_and_line() -> None:
    source_map = SourceMap("main.bsdl3")
    text = 'a\n# 10 "other.inc" 1\nb\nc\n# 3 "main.bsdl3" 2\nd\n'
    tokens = {t.value: t for t in tokenize(text, source_map, Diagnostics())}
    assert source_map.locate(tokens["a"].line) == bsdl.Loc("main.bsdl3", 1, 1)
    assert source_map.locate(tokens["b"].line) == bsdl.Loc("other.inc", 10, 1)
    assert source_map.locate(tokens["c"].line) == bsdl.Loc("other.inc", 11, 1)
    assert source_map.locate(tokens["d"].line) == bsdl.Loc("main.bsdl3", 3, 1)
