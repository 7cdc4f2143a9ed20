"""The BSDLError family (reference 12): message, file, line, column, and the formatted text with
the source line and a caret under the column; includes; --strict."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import bsdl
from bsdl.errors import caret_snippet

HAVE_CPP = shutil.which("cpp") is not None
ENGINES = [pytest.param("cpp", marks=pytest.mark.skipif(not HAVE_CPP, reason="GNU cpp not installed")), "pcpp"]


def assert_caret(err: bsdl.BSDLError | bsdl.BSDLWarning, source_line: str, column: int) -> None:
    """The formatted message shows `source_line` and a caret under `column` (1-based)."""
    text = err.format()
    lines = text.splitlines()
    shown = "    " + source_line
    assert shown in lines, text
    caret = lines[lines.index(shown) + 1]
    assert caret.strip() == "^", text
    assert len(caret) - len("    ") == column, text


def col(line: str, fragment: str, offset: int = 0) -> int:
    """1-based column of `fragment` in `line`."""
    assert fragment in line
    return line.index(fragment) + 1 + offset


# ------------------------------------------------------------------------------ formatting


def test_error_format_has_position_kind_message_snippet_hint() -> None:
    err = bsdl.BSDLNameError("unknown specifier x", bsdl.Loc("a.bsdl3", 3, 5), hint="did you mean 'y'?",
                             source_line="    x;", expected=("a name",))
    text = err.format()
    assert text.splitlines()[0] == "a.bsdl3:3:5: name error: unknown specifier x"
    assert "        x;\n        ^" in text
    assert "expected one of: a name" in text
    assert "did you mean 'y'?" in text
    assert str(err) == text
    assert (err.file, err.line, err.column) == ("a.bsdl3", 3, 5)


def test_error_without_location_formats_without_snippet() -> None:
    err = bsdl.BSDLError("something")
    assert err.format() == "error: something"


def test_caret_snippet_cuts_long_lines_around_the_column() -> None:
    line = "x" * 5000 + "@" + "y" * 5000
    snippet = caret_snippet(line, 5001)
    shown, caret = snippet.splitlines()
    assert len(shown) < 200
    assert shown[len(caret) - 1] == "@"


def test_caret_snippet_replaces_unprintable_characters() -> None:
    shown, caret = caret_snippet("a\x00b\x1bc", 3).splitlines()
    assert shown == "    a?b?c"
    assert caret == "      ^"


def test_each_kind_has_its_word() -> None:
    kinds = {cls: cls.kind for cls in (
        bsdl.BSDLSyntaxError, bsdl.BSDLPreprocessError, bsdl.BSDLIncludeError, bsdl.BSDLNameError,
        bsdl.BSDLTypeError, bsdl.BSDLValueError, bsdl.BSDLStructureError, bsdl.BSDLLimitError,
        bsdl.BSDLUnsupportedError)}
    assert len(set(kinds.values())) == len(kinds)
    assert issubclass(bsdl.BSDLIncludeError, bsdl.BSDLPreprocessError)
    assert all(issubclass(cls, bsdl.BSDLError) for cls in kinds)


# ------------------------------------------------------------------------------ syntax errors


@pytest.mark.parametrize(
    ("line", "fragment", "hint"),
    [
        ("list { sphere(1, [0,0,0]); };;", ";;", "stray ';'"),
        ("list { }", "}", "empty block"),
        ("camera { perspective { resolution 600, 600; }; };", ",", "parentheses"),
        ("list { define b sphere(1, [0,0,0]); };", "define", "top level"),
        ("sphere(1, [0,0,0]) ]", ") ]", None),
        ("sphere(1, [0,0,0)];", ")", None),
    ],
)
def test_syntax_errors(line: str, fragment: str, hint: str | None, parse_error, tmp_path: Path) -> None:
    err = parse_error(f"using 3D;\n{line}\n", bsdl.BSDLSyntaxError)
    assert Path(err.file).resolve() == (tmp_path / "scene.bsdl3").resolve()
    assert (err.line, err.column) == (2, col(line, fragment, {";;": 1, ") ]": 2}.get(fragment, 0)))
    assert err.message.startswith("unexpected")
    if hint:
        assert hint in (err.hint or "")
    assert err.expected  # what the parser would have accepted
    assert_caret(err, line, err.column)
    assert err.format().startswith(f"{err.file}:2:{err.column}: syntax error: ")


def test_syntax_error_at_end_of_input(parse_error) -> None:
    err = parse_error("using 3D;\nlist {\n  sphere(1, [0,0,0]);\n", bsdl.BSDLSyntaxError)
    assert "end of input" in err.message
    assert err.line >= 3
    assert "missing '}'" in (err.hint or "")


def test_syntax_error_column_with_tabs_and_comments(parse_error) -> None:
    line = "\tlist { /* c */ sphere(1, [0,0,0]); };;"
    err = parse_error(f"using 3D;\n{line}\n", bsdl.BSDLSyntaxError)
    assert (err.line, err.column) == (2, col(line, ";;", 1))
    assert_caret(err, line.replace("\t", " "), err.column)


def test_syntax_error_column_after_squeezed_blanks(parse_error) -> None:
    """cpp squeezes runs of blanks; positions must still be those of the original line."""
    line = "list    {     sphere(1,    [0,0,0]);  }    ;;"
    err = parse_error(f"using 3D;\n{line}\n", bsdl.BSDLSyntaxError)
    assert (err.line, err.column) == (2, col(line, ";;", 1))
    assert_caret(err, line, err.column)


# ------------------------------------------------------------------------------ preprocessor


@pytest.mark.parametrize("engine", ENGINES)
def test_missing_include_names_the_search_path(engine: str, parse_error, tmp_path: Path) -> None:
    line = '#include "nothere.inc"'
    err = parse_error(f"using 3D;\n{line}\nsphere(1, [0,0,0]);\n", bsdl.BSDLIncludeError, preprocessor=engine)
    assert "nothere.inc" in err.message
    assert Path(err.file).resolve() == (tmp_path / "scene.bsdl3").resolve()
    assert err.line == 2
    assert err.column in (col(line, '"'), col(line, "nothere"))
    assert str(tmp_path) in (err.hint or "")
    assert "searched" in (err.hint or "")
    assert_caret(err, line, err.column)


@pytest.mark.parametrize("engine", ENGINES)
def test_missing_include_inside_an_included_file(engine: str, parse_error, write_scene, tmp_path: Path) -> None:
    write_scene('// fragment\n\n#include "deeper.inc"\n', "sub/frag.inc")
    err = parse_error('using 3D;\n#include "sub/frag.inc"\n', bsdl.BSDLIncludeError, preprocessor=engine)
    assert Path(err.file).resolve() == (tmp_path / "sub" / "frag.inc").resolve()
    assert err.line == 3
    assert "deeper.inc" in err.message


@pytest.mark.parametrize("engine", ENGINES)
def test_include_is_searched_next_to_the_including_file_then_the_scene_folder(engine: str, parse_scene,
                                                                              write_scene) -> None:
    write_scene('#include "b.inc"\n#include "top.inc"\n', "sub/a.inc")
    write_scene("sphere(2, [0,0,0]);\n", "sub/b.inc")
    write_scene("sphere(3, [0,0,0]);\n", "top.inc")
    scene = parse_scene('using 3D;\n#include "sub/a.inc"\n', preprocessor=engine)
    assert [o.radius for o in scene.objects] == [2.0, 3.0]


@pytest.mark.parametrize("engine", ENGINES)
def test_recursive_include(engine: str, parse_error, write_scene) -> None:
    write_scene('#include "self.inc"\n', "self.inc")
    err = parse_error('using 3D;\n#include "self.inc"\n', bsdl.BSDLIncludeError, preprocessor=engine)
    assert "recursive" in err.message or "nested" in err.message


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize(
    ("line", "fragment", "word"),
    [("#error stop here", "error", "stop here"), ("#foo", "foo", "#foo"), ("#if", "#if", "xpression")],
)
def test_preprocessor_errors(engine: str, line: str, fragment: str, word: str, parse_error, tmp_path: Path) -> None:
    err = parse_error(f"using 3D;\n{line}\n#endif\n" if line == "#if" else f"using 3D;\n{line}\n",
                      bsdl.BSDLPreprocessError, preprocessor=engine)
    assert not isinstance(err, bsdl.BSDLIncludeError)
    assert word in err.message
    assert Path(err.file).resolve() == (tmp_path / "scene.bsdl3").resolve()
    assert err.line == 2
    assert_caret(err, line, err.column)


@pytest.mark.parametrize("engine", ENGINES)
def test_unterminated_conditional(engine: str, parse_error) -> None:
    err = parse_error("using 3D;\n#if 1\nsphere(1, [0,0,0]);\n", bsdl.BSDLPreprocessError, preprocessor=engine)
    assert "nterminated" in err.message
    assert err.line == 2
    assert "\n" not in err.message


@pytest.mark.parametrize("engine", ENGINES)
def test_preprocessor_warning_is_a_warning(engine: str, parse_scene) -> None:
    scene = parse_scene("using 3D;\n#warning careful\nsphere(1, [0,0,0]);\n", preprocessor=engine)
    assert len(scene.objects) == 1
    (warning,) = scene.warnings
    assert "careful" in warning.message and warning.loc.line == 2
    with pytest.raises(bsdl.BSDLPreprocessError):
        scene = parse_scene("using 3D;\n#warning careful\n", name="strict.bsdl3", preprocessor=engine, strict=True)


@pytest.mark.parametrize("engine", ENGINES)
def test_pragma_and_line_directives_pass(engine: str, parse_scene) -> None:
    scene = parse_scene('using 3D;\n#pragma anything\n#line 40\nsphere(0, [0,0,0]);\n', preprocessor=engine)
    (warning,) = scene.warnings
    assert "degenerate sphere" in warning.message
    assert warning.loc.line == 40


def test_unterminated_block_comment_is_an_error(parse_error) -> None:
    parse_error("using 3D;\nsphere(1, [0,0,0]);\n/* no end\n", bsdl.BSDLError)


def test_cpp_predefines_linux_and_unix(parse_scene) -> None:
    """GNU cpp expands `linux` and `unix` to 1 (reference 2.1); pcpp is configured the same."""
    for engine in ("cpp", "pcpp") if HAVE_CPP else ("pcpp",):
        scene = parse_scene("using 3D;\nsphere(linux + unix, [0,0,0]);\n", name=f"{engine}.bsdl3", preprocessor=engine)
        assert scene.objects[0].radius == 2.0


def test_scene_file_not_found(tmp_path: Path) -> None:
    with pytest.raises(bsdl.BSDLIncludeError) as info:
        bsdl.parse(tmp_path / "missing.bsdl3")
    assert "not found" in info.value.message


def test_unknown_preprocessor_engine_requested(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RENDER_ANIM_CPP", "")
    scene = tmp_path / "s.bsdl3"
    scene.write_text("using 3D;\n")
    with pytest.raises(bsdl.BSDLPreprocessError):
        bsdl.parse(scene, preprocessor="cpp")
    assert bsdl.parse(scene).preprocessor == "pcpp"  # auto falls back to pcpp


# ------------------------------------------------------------------------------ semantic errors (strict)


def test_name_error_with_suggestion(parse_error) -> None:
    line = "sphere(1, [0,0,0]) { matt; };"
    err = parse_error(f"using 3D;\n{line}\n", bsdl.BSDLNameError, strict=True)
    assert err.message == "unknown specifier matt in namespaces 3D::, ::"
    assert "did you mean 'matte'?" in (err.hint or "")
    assert (err.line, err.column) == (2, col(line, "matt;"))
    assert_caret(err, line, err.column)
    assert "did you mean 'matte'?" in err.format()


def test_type_error_with_signature(parse_error) -> None:
    line = "sphere(1, 2);"
    err = parse_error(f"using 3D;\n{line}\n", bsdl.BSDLTypeError, strict=True)
    assert "expecting Vector3D value as 2. parameter" in err.message
    assert "sphere (Real radius, Vector3D centre)" in (err.hint or "")
    assert err.line == 2
    assert err.column in (col(line, ","), col(line, "2"))
    assert_caret(err, line, err.column)


def test_parameter_count_error(parse_error) -> None:
    line = "    sphere 1;"
    err = parse_error(f"using 3D;\n{line}\n", bsdl.BSDLTypeError, strict=True)
    assert err.message == "specifier sphere: 2 parameter(s) required, 1 provided"
    assert (err.line, err.column) == (2, col(line, "sphere"))
    assert_caret(err, line, err.column)


def test_value_error(parse_error) -> None:
    line = "list { sphere(0, [0,0,0]); };"
    err = parse_error(f"using 3D;\n{line}\n", bsdl.BSDLValueError, strict=True)
    assert "degenerate sphere" in err.message
    assert err.line == 2
    assert err.column in (col(line, "("), col(line, "0,"))
    assert_caret(err, line, err.column)


@pytest.mark.parametrize(
    ("line", "at"),
    [
        # `at` starts at the separator before the bad parameter (or at a single value's keyword)
        ("disc(1,   [0,0,0],    [0,0,0]);", ",    [0,0,0])"),  # a literal parameter list
        ("disc(1+0,   [0,0,0],    [0,0,0]);", ",    [0,0,0])"),  # the same through the general rules
        ("sphere  (0,    [0,0,0]);", "(0,"),
        ("list  {   sphere  (1,  [0,0,0])  {  matte  {  diffuse  [1,-1,1];  };  };  };", "diffuse"),
    ],
)
@pytest.mark.parametrize("engine", ENGINES)
def test_value_error_column_with_extra_blanks(engine: str, line: str, at: str, parse_error) -> None:
    """Parameter positions must survive cpp squeezing runs of blanks in the line."""
    err = parse_error(f"using 3D;\n{line}\n", bsdl.BSDLValueError, strict=True, preprocessor=engine)
    separator = line.index(at) + 1
    value = separator + len(at[1:]) - len(at[1:].lstrip())
    assert err.line == 2
    assert err.column in (separator, value + 1 if at[0] in "(," else separator), (err.column, separator, value + 1)
    assert_caret(err, line, err.column)


def test_structure_error(parse_error) -> None:
    line = "sphere(1, [0,0,0]) { box([0,0,0], [1,1,1]); };"
    err = parse_error(f"using 3D;\n{line}\n", bsdl.BSDLStructureError, strict=True)
    assert "not accepted inside sphere" in err.message
    assert (err.line, err.column) == (2, col(line, "box"))
    assert_caret(err, line, err.column)


def test_unsupported_error(parse_error) -> None:
    line = 'x verbatim "text";'
    err = parse_error(f"using 3D;\n{line}\n", bsdl.BSDLUnsupportedError, strict=True)
    assert err.message == "verbatim not yet implemented"
    assert (err.line, err.column) == (2, 1)


def test_limit_error_for_deep_nesting(parse_error) -> None:
    text = "using 3D;\n" + "list {\n" * 300 + "sphere(1, [0,0,0]);\n" + "};\n" * 300
    err = parse_error(text, bsdl.BSDLLimitError)
    assert "256" in err.message
    assert err.line == 2 + 256  # the first block beyond the limit
    assert_caret(err, "list {", 1)


def test_nesting_within_the_limit_is_fine(parse_scene) -> None:
    scene = parse_scene("using 3D;\n" + "list {\n" * 200 + "sphere(1, [0,0,0]);\n" + "};\n" * 200)
    node, depth = scene.objects[0], 0
    while node.items and isinstance(node.items[0], bsdl.nodes.List):
        node, depth = node.items[0], depth + 1
    assert depth == 199


def test_fragment_without_using_3d(parse_error) -> None:
    line = "define red matte { diffuse [1,0,0]; };"
    err = parse_error(f"// a fragment\n{line}\nsphere(1, [0,0,0]);\n", bsdl.BSDLNameError)
    assert "using 3D;" in err.message
    assert "#include" in err.message or "#include" in (err.hint or "")
    assert (err.line, err.column) == (2, col(line, "matte"))
    assert_caret(err, line, err.column)


def test_fatal_operand_error(parse_error) -> None:
    line = "sphere(1, [1,2,3] * 2 + 1);"
    err = parse_error(f"using 3D;\n{line}\n", bsdl.BSDLTypeError)
    assert "incompatible" in err.message
    assert (err.line, err.column) == (2, col(line, "+"))
    assert_caret(err, line, err.column)


# ------------------------------------------------------------------------------ warnings


def test_warnings_carry_position_and_format_as_warning(parse_scene, tmp_path: Path) -> None:
    line = "sphere(1, [0,0,0]) { frob; };"
    scene = parse_scene(f"using 3D;\n{line}\n")
    assert len(scene.objects) == 1  # dropped and reported, parsing continues
    (warning,) = scene.warnings
    assert Path(warning.loc.file).resolve() == (tmp_path / "scene.bsdl3").resolve()
    assert (warning.loc.line, warning.loc.column) == (2, col(line, "frob"))
    text = warning.format()
    assert f":2:{warning.loc.column}: warning: unknown specifier frob" in text.splitlines()[0]
    assert_caret(warning, line, warning.loc.column)


@pytest.mark.parametrize(
    ("line", "category"),
    [
        ("sphere(1, [0,0,0]) { frob; };", bsdl.BSDLNameError),
        ("sphere(1, [1e5, 0, 0]);", bsdl.BSDLNameError),
        ("sphere(1, [sqrt(-1), 0, 0]);", bsdl.BSDLValueError),
        ("sphere(1, [sin(1, 2), 0, 0]);", bsdl.BSDLTypeError),
        ("sphere(0, [0,0,0]);", bsdl.BSDLValueError),
        ("sphere(1, [0,0,0]) { sphere(1, [0,0,0]); };", bsdl.BSDLStructureError),
        ("camera { perspective { fov = 60; }; };", bsdl.BSDLSyntaxError),
        ("sphere(1, [1]);", bsdl.BSDLTypeError),
        ('url "http://x.org/a";', bsdl.BSDLUnsupportedError),
    ],
)
def test_strict_turns_a_warning_into_its_error(line: str, category: type, parse_scene) -> None:
    scene = parse_scene(f"using 3D;\n{line}\n", name="lenient.bsdl3")
    assert len(scene.warnings) == 1
    warning = scene.warnings[0]
    assert warning.category is category
    with pytest.raises(category) as info:
        parse_scene(f"using 3D;\n{line}\n", name="strict.bsdl3", strict=True)
    err = info.value
    assert err.message == warning.message
    assert (err.line, err.column) == (warning.loc.line, warning.loc.column)


def test_strict_scene_without_warnings_parses(parse_scene) -> None:
    scene = parse_scene("using 3D;\nsphere(1, [0,0,0]);\n", strict=True)
    assert len(scene.objects) == 1


def test_warning_flood_is_capped(parse_scene) -> None:
    scene = parse_scene("using 3D;\n" + "frob;\n" * 3000)
    assert 0 < len(scene.warnings) <= 1000


# ------------------------------------------------------------------------------ included files


@pytest.mark.parametrize("engine", ENGINES)
def test_warning_in_included_file_names_that_file(engine: str, parse_scene, write_scene, tmp_path: Path) -> None:
    line = "   sphere(1, [0,0,0]) { frob; };"
    write_scene(f"// header\n\n{line}\n", "parts/p.inc")
    scene = parse_scene('using 3D;\n#include "parts/p.inc"\nsphere(0, [0,0,0]);\n', preprocessor=engine)
    inc, main = scene.warnings
    assert Path(inc.loc.file).resolve() == (tmp_path / "parts" / "p.inc").resolve()
    assert (inc.loc.line, inc.loc.column) == (3, col(line, "frob"))
    assert_caret(inc, line, inc.loc.column)
    # back in the main file after the include
    assert Path(main.loc.file).resolve() == (tmp_path / "scene.bsdl3").resolve()
    assert main.loc.line == 3


@pytest.mark.parametrize("engine", ENGINES)
def test_syntax_error_in_included_file_names_that_file(engine: str, parse_error, write_scene, tmp_path: Path) -> None:
    line = "list { sphere(1, [0,0,0]); };;"
    write_scene(f"\n{line}\n", "bad.inc")
    err = parse_error('using 3D;\n\n#include "bad.inc"\n', bsdl.BSDLSyntaxError, preprocessor=engine)
    assert Path(err.file).resolve() == (tmp_path / "bad.inc").resolve()
    assert (err.line, err.column) == (2, col(line, ";;", 1))
    assert_caret(err, line, err.column)


def test_strict_error_in_included_file_names_that_file(parse_error, write_scene, tmp_path: Path) -> None:
    write_scene("\n\nsphere(0, [0,0,0]);\n", "bad.inc")
    err = parse_error('using 3D;\n#include "bad.inc"\n', bsdl.BSDLValueError, strict=True)
    assert Path(err.file).resolve() == (tmp_path / "bad.inc").resolve()
    assert err.line == 3
    assert "sphere(0, [0,0,0]);" in err.format()


def test_error_in_file_proxy_names_that_file(parse_scene, write_scene, tmp_path: Path) -> None:
    write_scene("using 3D;\nsphere(1, [0,0,0]) { frob; };\n", "proxied.bsdl3")
    scene = parse_scene('using 3D;\nfile "proxied.bsdl3";\n')
    (warning,) = scene.warnings
    assert Path(warning.loc.file).resolve() == (tmp_path / "proxied.bsdl3").resolve()
    assert warning.loc.line == 2


def test_latin1_scene_and_caret_after_umlauts(parse_error, write_scene) -> None:
    line = "list { sphere(1, [0,0,0]); }; // Größe ;;"
    data = f"using 3D;\n// Kommentar: Würfel\n{line.split(' //')[0]};\n".encode("latin-1")
    err = parse_error(data, bsdl.BSDLSyntaxError)
    assert (err.line, err.column) == (3, len("list { sphere(1, [0,0,0]); };") + 1)
    text = err.format()
    assert "list { sphere(1, [0,0,0]); };;" in text
