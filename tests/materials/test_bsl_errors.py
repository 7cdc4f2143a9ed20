"""BSL's errors and warnings (bsl-reference.md §3.4, §10): positions, messages, carets, the scene
position that used the program, and the limits (loops that never end, nesting)."""

from __future__ import annotations

import numpy as np
import pytest
from bsl_host import TestHost, colour, program, run, write  # noqa: I001 - activates the backend first

from bsdl.errors import BSDLError, Loc
from materials.bsl import (
    BSLError,
    BSLLimitError,
    BSLNameError,
    BSLSyntaxError,
    BSLTypeError,
    compiler,
    load_program,
    syntax,
)

USED_AT = Loc("scene.bsdl3", 12, 5)


def test_syntax_error_position_caret_and_expected(tmp_path) -> None:
    path = write(tmp_path, "surface t()\n{\n  real a;\n  a = 1\n  Col = [a, 0, 0];\n}\n")
    with pytest.raises(BSLSyntaxError) as info:
        load_program(path)
    err = info.value
    assert isinstance(err, BSLError) and isinstance(err, BSDLError)
    assert (err.file, err.line, err.column) == (path, 5, 3)
    assert err.message == "unexpected 'Col'"
    assert "';'" in err.expected and "'+'" in err.expected
    text = err.format()
    assert text.startswith(f"{path}:5:3: shader syntax error: unexpected 'Col'")
    lines = text.splitlines()
    assert lines[1].strip() == "Col = [a, 0, 0];"
    assert lines[2].index("^") == lines[1].index("Col")
    assert "expected one of:" in text


def test_syntax_error_at_the_end_of_the_file(tmp_path) -> None:
    path = write(tmp_path, "surface t() { Col = [1, 0, 0];")
    with pytest.raises(BSLSyntaxError) as info:
        load_program(path)
    assert "end of the file" in info.value.message
    assert info.value.line == 1


@pytest.mark.parametrize("source", ["surface t() { - -x; }", "surface t() { real a; a = -a++; }",
                                    "surface t() { Col = [1, 2]; }", "surface t() { . }", "surface t() { a : b; }",
                                    "surface t() { Col = [1,0,0]; real a; }", "surface t() {} ;",
                                    "surface t() { for (;;) ; }", "", "surface", "surface t() { if () ; }"])
def test_syntax_errors_are_bsl_errors(tmp_path, source) -> None:
    with pytest.raises(BSLSyntaxError) as info:
        program(tmp_path, source)
    assert info.value.loc.line >= 1 and info.value.format()


def test_skipped_characters(tmp_path) -> None:
    # ! # @ $ ? are skipped (§2): !x is x
    close = colour(tmp_path, "surface t() { real x = 2; Col = [!x, 0, 0] # @ $ ?; }")
    assert close[0, 0] == 2.0


def test_unknown_name_warns_with_position_and_is_zero(tmp_path) -> None:
    prog = program(tmp_path, "surface t() {\n  Col = [nope + 1, 0, 0];\n  gone = 5;\n}", used_at=USED_AT)
    messages = [(w.message, w.loc.line, w.loc.column) for w in prog.warnings]
    assert messages == [("Unknown Name: nope", 2, 10), ("Unknown Name: gone", 3, 3)]
    assert all(w.category is BSLNameError for w in prog.warnings)
    assert all("scene.bsdl3:12:5" in (w.hint or "") for w in prog.warnings)
    assert run(prog)[0, 0] == 1.0


def test_unknown_function_and_wrong_argument_count(tmp_path) -> None:
    src = "surface t() {\n  real y;\n  Col = [frob(y = 3), sin(1, 2), y + mix([1,1,1], [0,0,0])];\n}"
    prog = program(tmp_path, src)
    messages = [(w.message, w.loc.line, w.loc.column) for w in prog.warnings]
    assert messages == [("Unknown function name: frob()", 3, 10), ("Function sin() requires 1 argument", 3, 23),
                        ("Function mix() requires 3 arguments", 3, 38)]
    np.testing.assert_array_equal(run(prog), [[0.0, 0.0, 0.0]])  # arguments not evaluated: y stays 0


@pytest.mark.parametrize(("source", "line", "column"), [
    ("surface t() {\n  Col = 0.5;\n}", 2, 7),
    ("surface t() {\n  Col = [1, 2, 3] + 1;\n}", 2, 19),
    ("surface t() {\n  Col = mix(1, 2, .5);\n}", 2, 13),
    ("surface t() {\n  Col = [abs([1, 0, 0]), 0, 0];\n}", 2, 14),
    ("surface t() {\n  Col = [1, 0, 0] / 0;\n}", 2, 19),
    ("surface t() {\n  Col = [getx(1), 0, 0];\n}", 2, 15),
    ("surface t() {\n  Col = -\"a\" * [1, 1, 1];\n}", 2, 10),
    ("surface t() {\n  Col = [\"abc\", 0, 0];\n}", 2, 10),
    ("surface t() {\n  Col = [1, 0, 0] - 1;\n}", 2, 19),
    ("surface t() {\n  Col = 2 / [1, 0, 0];\n}", 2, 11),
    ("surface t() {\n  LDist = [1, 0, 0];\n}", 2, 9),
    ("surface t() {\n  Col = [sin(WPos), 0, 0];\n}", 2, 14),
])
def test_type_errors_with_position_and_used_at(tmp_path, source, line, column) -> None:
    path = write(tmp_path, source)
    with pytest.raises(BSLTypeError) as info:
        load_program(path, used_at=USED_AT)
    err = info.value
    assert (err.file, err.line, err.column) == (path, line, column)
    assert "scene.bsdl3:12:5" in err.hint
    text = err.format()
    assert text.startswith(f"{path}:{line}:{column}: shader type error: ")
    assert "^" in text and "scene.bsdl3:12:5" in text
    with pytest.raises(BSLTypeError) as info:  # without used_at: no hint
        program(tmp_path, source)
    assert info.value.hint is None


def test_type_error_in_a_branch_that_depends_on_the_point(tmp_path) -> None:
    with pytest.raises(BSLTypeError):
        program(tmp_path, "surface t() { real a; if (getx(WPos) > 0) a = [1, 0, 0]; Col = [1, 1, 1] * a; }")


def test_missing_nested_program_warns_and_is_skipped(tmp_path) -> None:
    prog = program(tmp_path, 'surface t() {\n  Col = [1, 0, 0];\n  shader("absent.bsl", 3);\n  Col = Col + [0, 1, 0];\n}')
    assert [(w.message.split(":")[0], w.loc.line, w.loc.column) for w in prog.warnings] == [
        ("could not open shader program absent.bsl", 3, 10)]
    np.testing.assert_array_equal(run(prog), [[1.0, 1.0, 0.0]])


def test_missing_file_for_load_program(tmp_path) -> None:
    missing = str(tmp_path / "nothere.bsl")
    with pytest.raises(BSLError) as info:
        load_program(missing, used_at=USED_AT)
    assert missing in info.value.format()
    assert "scene.bsdl3:12:5" in info.value.format()
    with pytest.raises(BSLError):
        load_program(str(tmp_path))  # a folder


def test_constant_endless_loop_is_a_compile_time_error(tmp_path) -> None:
    for body in ("while (1) ;", "while (1) Col = [1, 0, 0];", "for (Col = [0,0,0]; 2 > 1; Col = Col) ;",
                 "while ([0, 1, 0]) Col = [1, 0, 0];", 'while ("x") ;'):
        with pytest.raises(BSLLimitError) as info:
            program(tmp_path, "surface t() {\n  " + body + "\n}", used_at=USED_AT)
        assert info.value.line == 2 and "scene.bsdl3" in info.value.hint
    # a condition that is constant only on entry is a run-time matter (below)


def test_point_dependent_endless_loop_is_a_run_time_limit_error(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(compiler, "MAX_LOOP_ITERATIONS", 20)
    prog = program(tmp_path, "surface t() {\n  real i;\n  while (getx(WPos) > 0) i = i + 1;\n  Col = [i, 0, 0];\n}")
    np.testing.assert_array_equal(run(prog, wpos=[(-1.0, 0, 0)]), [[0.0, 0.0, 0.0]])  # ends where false
    with pytest.raises(BSLLimitError) as info:
        run(prog, wpos=[(-1.0, 0, 0), (1.0, 0, 0)])
    assert info.value.line == 3 and "20 iterations" in info.value.message
    prog = program(tmp_path, "surface t() { real i; while (i < 1) i = 0; }")  # never ends on any point
    with pytest.raises(BSLLimitError):
        run(prog)
    # a loop that ends on every point within the limit is fine
    prog = program(tmp_path, "surface t() { real i; for (i = 0; i < getx(WPos); i++) ; Col = [i, 0, 0]; }")
    np.testing.assert_array_equal(run(prog, wpos=[(3.0, 0, 0), (19.0, 0, 0)])[:, 0], [3.0, 19.0])


def test_shader_without_arguments(tmp_path) -> None:
    with pytest.raises(BSLError) as info:
        program(tmp_path, "surface t() {\n  shader();\n}", used_at=USED_AT)
    assert info.value.line == 2


def test_shader_with_a_non_string_name(tmp_path) -> None:
    with pytest.raises(BSLTypeError):
        program(tmp_path, "surface t() { shader(getx(WPos)); }")


def test_deep_nesting_is_refused(tmp_path) -> None:
    depth = syntax.MAX_NESTING + 5
    with pytest.raises(BSLSyntaxError) as info:
        program(tmp_path, "surface t() { Col = [" + "(" * depth + "1" + ")" * depth + ", 0, 0]; }")
    assert "nested deeper" in info.value.message
    with pytest.raises(BSLSyntaxError):
        program(tmp_path, "surface t() " + "{" * depth + "}" * depth)
    # just below the limit works
    ok = syntax.MAX_NESTING - 10
    got = colour(tmp_path, "surface t() { Col = [" + "(" * ok + "1" + ")" * ok + ", 0, 0]; }")
    assert got[0, 0] == 1.0


def test_long_chains_work_or_are_limit_errors(tmp_path) -> None:
    """Operator chains and nested statements make deep trees: a BSLLimitError when too deep, never a
    RecursionError."""
    assert colour(tmp_path, "surface t() { Col = [" + " + ".join(["1"] * 100) + ", 0, 0]; }")[0, 0] == 100.0
    for src in ["surface t() { Col = [" + " + ".join(["1"] * 3000) + ", 0, 0]; }",
                "surface t() { Col = [" + "2 - " * 2000 + "1, 0, 0]; }",
                "surface t() { Col = [getx(WPos)" + " * 1" * 900 + ", 0, 0]; }",
                "surface t() { real a; " + "a = " * 1500 + "1; }",
                "surface t() { " + "if (getx(WPos) > 0) " * 1500 + "Col = [1, 0, 0]; }"]:
        try:
            got = colour(tmp_path, src, wpos=[(1.0, 0, 0)])
        except BSLLimitError as err:
            assert "too deeply" in err.message
        else:
            assert np.isfinite(got).all()


def test_recursive_nested_programs_hit_the_limit(tmp_path) -> None:
    write(tmp_path, 'surface r() { shader("self.bsl"); }', "self.bsl")
    with pytest.raises(BSLLimitError):
        program(tmp_path, 'surface t() { shader("self.bsl"); }')


def test_too_many_arguments_warns(tmp_path) -> None:
    path = write(tmp_path, "surface t(a = 1) { Col = [a, 0, 0]; }")
    prog = load_program(path, (2.0, 3.0, 4.0), used_at=USED_AT)
    assert any("too many arguments" in w.message for w in prog.warnings)
    assert run(prog, TestHost())[0, 0] == 2.0


def test_scene_argument_bsl_cannot_use(tmp_path) -> None:
    path = write(tmp_path, "surface t(a = 1) { Col = [a + 1, 0, 0]; }")
    with pytest.raises(BSLTypeError):
        load_program(path, ((1.0, 2.0),))
    # stored and passed on unused: fine
    prog = load_program(write(tmp_path, "surface t(a = 1) { Col = [1, 0, 0]; }"), ((1.0, 2.0),))
    assert run(prog)[0, 0] == 1.0
