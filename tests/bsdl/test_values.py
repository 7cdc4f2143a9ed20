"""Values and expressions (reference 3): literals, operators with the original's type rules,
built-in functions, constants, namespaces and rand()."""

from __future__ import annotations

import math

import pytest

import bsdl
from bsdl import nodes as n


def value_of(parse_scene, expr: str, prelude: str = "") -> tuple[object, list[str]]:
    """The value of `expr` as a constant, read back through `name` (any value formats as text)
    and through the radius / centre of spheres where it is a real / vector."""
    scene = parse_scene(f"using 3D;\n{prelude}\nconst X {expr};\nnullobject {{ name X; }};\n")
    return scene.objects[0].name, [w.message for w in scene.warnings]


def real(parse_scene, expr: str, prelude: str = "") -> tuple[float, list[str]]:
    scene = parse_scene(f"using 3D;\n{prelude}\nconst X {expr};\nsphere(1, [X, 0, 0]);\n")
    return scene.objects[0].center[0], [w.message for w in scene.warnings]


def vector(parse_scene, expr: str, prelude: str = "") -> tuple[tuple, list[str]]:
    scene = parse_scene(f"using 3D;\n{prelude}\nconst X {expr};\nsphere(1, X);\n")
    assert scene.objects, [w.message for w in scene.warnings]
    return scene.objects[0].center, [w.message for w in scene.warnings]


# ------------------------------------------------------------------------------ arithmetic


@pytest.mark.parametrize(
    ("expr", "expected"),
    [
        ("2+3*4", 14.0),
        ("(2+3)*4", 20.0),
        ("-2+3", 1.0),  # unary minus binds tighter than +
        ("-2*3+4", -2.0),
        ("2*-3", -6.0),
        ("-2*-3", 6.0),
        ("- -1", 1.0),
        ("-(2+3)*2", -10.0),
        ("10-4-3", 3.0),  # left-associative
        ("8/4/2", 1.0),
        ("2*3/4", 1.5),
        ("1-2+3", 2.0),
        ("12/3*2", 8.0),
        ("1.5e1/3", 5.0),
    ],
)
def test_real_arithmetic_and_precedence(expr: str, expected: float, parse_scene) -> None:
    value, warnings = real(parse_scene, expr)
    assert value == pytest.approx(expected)
    assert warnings == []


def test_string_concatenation_is_left_associative(parse_scene) -> None:
    assert value_of(parse_scene, '"a"+1+2') == ("a12", [])
    assert value_of(parse_scene, '1+2+"4"') == ("7", [])  # (1+2) + "4": a numeric string is a real


@pytest.mark.parametrize(
    ("expr", "text"),
    [
        ('"a"+1', "a1"),
        ('"a"+1.5', "a1.5"),
        ('"a"+1000000', "a1e+06"),  # %g
        ('"a"+[1,2,3]', "a[1, 2, 3]"),
        ('"a"+[1,2]', "a[1, 2]"),
        ('"a"+"b"', "ab"),
        ('"3"+1', "31"),  # S + anything is concatenation, even for a numeric string
        ("1+\"3\"", "4"),  # R + S: the string is converted
    ],
)
def test_string_concatenation(expr: str, text: str, parse_scene) -> None:
    assert value_of(parse_scene, expr) == (text, [])


@pytest.mark.parametrize(
    ("expr", "expected"),
    [
        ("[1,2,3]+[1,1,1]", (2.0, 3.0, 4.0)),
        ("[1,2,3]-[1,1,1]", (0.0, 1.0, 2.0)),
        ("2*[1,2,3]", (2.0, 4.0, 6.0)),
        ("[1,2,3]*2", (2.0, 4.0, 6.0)),
        ("[2,4,6]/2", (1.0, 2.0, 3.0)),
        ("-[1,2,3]", (-1.0, -2.0, -3.0)),
        ('[1,2,3]*"2"', (2.0, 4.0, 6.0)),
        ('[2,4,6]/"2"', (1.0, 2.0, 3.0)),
        ("[1,0,0]*[0,1,0]", (0.0, 0.0, 1.0)),  # cross product
        ("[0,1,0]*[1,0,0]", (0.0, 0.0, -1.0)),
        ("[1,2,3]*[4,5,6]", (-3.0, 6.0, -3.0)),
        ("[1,2,3]*[[1,0,0],[0,1,0],[0,0,1],[10,20,30]]", (11.0, 22.0, 33.0)),  # point: translation applied
        ("[1,0,0]*[[0,1,0],[-1,0,0],[0,0,1]]", (0.0, 1.0, 0.0)),  # rows are images of the unit vectors
        ("[1,2,3]*[[2,0,0],[0,2,0],[0,0,2],[1,1,1]]", (3.0, 5.0, 7.0)),
    ],
)
def test_vector_operators(expr: str, expected: tuple, parse_scene) -> None:
    value, warnings = vector(parse_scene, expr)
    assert value == pytest.approx(expected)
    assert warnings == []


def test_matrix_product_composes_in_row_vector_order(parse_scene) -> None:
    # scale by 2, then translate by [1,1,1]: point [1,2,3] -> [3,5,7]
    value, _ = vector(parse_scene, "[1,2,3]*([[2,0,0],[0,2,0],[0,0,2]]*[[1,0,0],[0,1,0],[0,0,1],[1,1,1]])")
    assert value == pytest.approx((3.0, 5.0, 7.0))
    # the other order translates first: ([1,2,3]+1)*2
    value, _ = vector(parse_scene, "[1,2,3]*([[1,0,0],[0,1,0],[0,0,1],[1,1,1]]*[[2,0,0],[0,2,0],[0,0,2]])")
    assert value == pytest.approx((4.0, 6.0, 8.0))


def test_matrix_product_used_by_matrix_transform(parse_scene) -> None:
    scene = parse_scene(
        "using 3D;\nconst S [[2,0,0],[0,2,0],[0,0,2]];\nconst T [[1,0,0],[0,1,0],[0,0,1],[1,1,1]];\n"
        "sphere(1, [0,0,0]) { matrix S*T; };\n"
    )
    m = scene.objects[0].transform
    point = [sum(m[r * 4 + c] * p for c, p in enumerate((1.0, 2.0, 3.0, 1.0))) for r in range(3)]
    assert point == pytest.approx([3.0, 5.0, 7.0])


def test_2d_vector_and_matrix_operators(parse_scene) -> None:
    assert value_of(parse_scene, "[1,2]+[3,4]") == ("[4, 6]", [])
    assert value_of(parse_scene, "[1,2]*2") == ("[2, 4]", [])
    assert value_of(parse_scene, "[1,2]*[[1,0],[0,1],[5,6]]") == ("[6, 8]", [])
    assert value_of(parse_scene, "[1,0]*([[0,1],[-1,0]]*[[2,0],[0,2]])") == ("[0, 2]", [])


# ------------------------------------------------------------------------------ numeric strings


def test_numeric_string_counts_as_real(parse_scene) -> None:
    scene = parse_scene('using 3D;\nsphere ("3", [0,0,0]);\nsphere (1, ["1", "2", "3"]);\nsphere (1, "[4,5,6]");\n')
    assert [o.radius for o in scene.objects] == [3.0, 1.0, 1.0]
    assert scene.objects[1].center == (1.0, 2.0, 3.0)
    assert scene.objects[2].center == (4.0, 5.0, 6.0)
    assert scene.warnings == ()


def test_non_numeric_string_is_not_a_real(parse_scene) -> None:
    scene = parse_scene('using 3D;\nsphere ("three", [0,0,0]);\n')
    assert scene.objects == ()
    assert "expecting Real value as 1. parameter" in scene.warnings[0].message


def test_any_value_converts_to_string_parameter(parse_scene) -> None:
    scene = parse_scene("using 3D;\ntext(1, 0.1, 42);\ntext(1, 0.1, [1, 2.5, 3]);\nnullobject { name 1.5; };\n")
    assert [o.text for o in scene.objects[:2]] == ["42", "[1, 2.5, 3]"]
    assert scene.objects[2].name == "1.5"


# ------------------------------------------------------------------------------ vector literals


@pytest.mark.parametrize(
    ("expr", "message"),
    [
        ("[1]", "invalid number of elements in vector"),
        ("[1,2,3,4]", "invalid number of elements in vector"),
        ("[1,2,3,4,5]", "invalid number of elements in vector"),
        ("[1,[1,2,3]]", "type/number mismatch in vector/matrix"),
        ("[[1,2],[1,2,3]]", "type/number mismatch in vector/matrix"),
        ('[1,"x",3]', "type/number mismatch in vector/matrix"),
    ],
)
def test_bad_vector_literals_warn_and_become_zero(expr: str, message: str, parse_scene) -> None:
    value, warnings = vector(parse_scene, expr)
    assert value == (0.0, 0.0, 0.0)
    assert warnings == [message]


def test_matrix_literals(parse_scene) -> None:
    scene = parse_scene(
        "using 3D;\nconst M3 [[1,0,0],[0,1,0],[0,0,1]];\nconst M4 [[1,0,0],[0,1,0],[0,0,1],[1,2,3]];\n"
        "const M2 [[1,0],[0,1]];\nconst M23 [[1,0],[0,1],[5,5]];\n"
        "nullobject { name M3; };\nnullobject { name M4; };\nnullobject { name M2; };\nnullobject { name M23; };\n"
    )
    assert [o.name for o in scene.objects] == [
        "[[1, 0, 0], [0, 1, 0], [0, 0, 1]]", "[[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 2, 3]]",
        "[[1, 0], [0, 1]]", "[[1, 0], [0, 1], [5, 5]]",
    ]
    assert scene.warnings == ()


# ------------------------------------------------------------------------------ incompatible operands


@pytest.mark.parametrize(
    ("expr", "op"),
    [
        ("[1,2,3]+1", "+"),
        ('[1,2,3]+"1"', "+"),
        ('"a"*2', "*"),
        ('"a"-1', "-"),
        ('1+"a"', "+"),
        ('"2"*3', "*"),
        ("[1,2]+[1,2,3]", "+"),
        ("[1,2,3]/[1,2,3]", "/"),
        ("1/[1,2,3]", "/"),
        ('[1,2,3]*"x"', "*"),
        ("[[1,0,0],[0,1,0],[0,0,1]]+1", "+"),
    ],
)
def test_incompatible_operands_are_fatal(expr: str, op: str, parse_error) -> None:
    err = parse_error(f"using 3D;\nconst X {expr};\nsphere(1, [0,0,0]);\n", bsdl.BSDLTypeError)
    assert "incompatible" in err.message
    assert err.line == 2
    # the location is the operator
    source = f"const X {expr};"
    assert source[err.column - 1] == op
    text = err.format()
    assert f"    {source}\n    {' ' * (err.column - 1)}^" in text


@pytest.mark.parametrize("expr", ['-"a"', "-[[1,0,0],[0,1,0],[0,0,1]]"])
def test_unary_minus_on_string_or_matrix_is_fatal(expr: str, parse_error) -> None:
    err = parse_error(f"using 3D;\nconst X {expr};\n", bsdl.BSDLTypeError)
    assert (err.line, err.column) == (2, len("const X ") + 1)


def test_incompatible_operands_in_parameters_name_the_types(parse_error) -> None:
    err = parse_error("using 3D;\nsphere(1, [1,2,3] + 1);\n", bsdl.BSDLTypeError)
    assert "Vector3D" in err.message and "Real" in err.message
    assert (err.line, err.column) == (2, len("sphere(1, [1,2,3] ") + 1)


# ------------------------------------------------------------------------------ built-in functions


@pytest.mark.parametrize(
    ("expr", "expected"),
    [
        ("sin(90)", 1.0),
        ("sin(30)", 0.5),
        ("cos(0)", 1.0),
        ("cos(60)", 0.5),
        ("tan(45)", 1.0),
        ("asin(1)", 90.0),
        ("acos(0)", 90.0),
        ("atan(1)", 45.0),
        ("sqrt(16)", 4.0),
        ("pow(2, 10)", 1024.0),
        ("pow(9, 0.5)", 3.0),
        ("exp(0)", 1.0),
        ("exp(1)", math.e),
        ("log(1000)", 3.0),  # base 10
        ("log(1)", 0.0),
        ("ln(exp(2))", 2.0),
        ("ln(1)", 0.0),
        ('sin("90")', 1.0),  # numeric string as argument
        ("sqrt(sqrt(16))", 2.0),
        ("::sin(90)", 1.0),  # explicitly the global namespace
        ("2*sin(30)+1", 2.0),
    ],
)
def test_builtin_functions(expr: str, expected: float, parse_scene) -> None:
    value, warnings = real(parse_scene, expr)
    assert value == pytest.approx(expected, abs=1e-12)
    assert warnings == []


@pytest.mark.parametrize(
    ("expr", "fragment"),
    [
        ("sqrt(-1)", "illegal root operation"),
        ("log(-1)", "log"),
        ("ln(-1)", "ln"),
        ("sin(1, 2)", "1 parameter(s) required, 2 provided"),
        ("pow(2)", "2 parameter(s) required, 1 provided"),
        ("rand(1)", "0 parameter(s) required, 1 provided"),
        ("atan()", "1 parameter(s) required, 0 provided"),
        ("sin([1,2,3])", "expecting Real value"),
        ('cos("x")', "expecting Real value"),
    ],
)
def test_failed_function_calls_warn_and_give_zero(expr: str, fragment: str, parse_scene) -> None:
    value, warnings = real(parse_scene, expr)
    assert value == 0.0
    assert len(warnings) == 1
    assert fragment in warnings[0]


def test_unknown_function_warns_with_suggestion(parse_scene) -> None:
    scene = parse_scene("using 3D;\nsphere(1, [sinn(3), 0, 0]);\n")
    assert scene.objects[0].center == (0.0, 0.0, 0.0)
    (warning,) = scene.warnings
    assert "unknown function sinn" in warning.message
    assert isinstance(warning.to_error(), bsdl.BSDLNameError)
    assert "sin" in (warning.hint or "")
    assert (warning.loc.line, warning.loc.column) == (2, len("sphere(1, [") + 1)


def test_no_named_constants_such_as_pi(parse_scene) -> None:
    value, warnings = real(parse_scene, "pi")
    assert value == 0.0
    assert warnings and "unknown constant pi" in warnings[0]


def test_rand_is_deterministic_across_parses(parse_scene) -> None:
    text = "using 3D;\nconst a rand();\nconst b rand();\nsphere(1, [a, b, rand()]);\n"
    first = parse_scene(text, name="one.bsdl3").objects[0].center
    second = parse_scene(text, name="two.bsdl3").objects[0].center
    assert first == second
    assert all(0.0 <= x < 1.0 for x in first)
    assert len(set(first)) == 3  # a stream, not a constant


def test_rand_stream_restarts_for_each_parse(parse_scene) -> None:
    one = parse_scene("using 3D;\nsphere(1, [rand(), 0, 0]);\n", name="a.bsdl3").objects[0].center[0]
    two = parse_scene("using 3D;\nconst u 1;\nsphere(1, [rand(), 0, 0]);\n", name="b.bsdl3").objects[0].center[0]
    assert one == two


# ------------------------------------------------------------------------------ constants


def test_constants_of_every_type(parse_scene) -> None:
    scene = parse_scene(
        'using 3D;\nconst R 2;\nconst S "label";\nconst V [1,2,3];\nconst M [[1,0,0],[0,1,0],[0,0,1],[0,0,5]];\n'
        "sphere(R, V) { name S; matrix M; };\n"
    )
    sphere = scene.objects[0]
    assert (sphere.radius, sphere.center, sphere.name) == (2.0, (1.0, 2.0, 3.0), "label")
    assert sphere.transform[11] == 5.0
    assert scene.warnings == ()


def test_constant_is_evaluated_once_at_its_definition(parse_scene) -> None:
    scene = parse_scene("using 3D;\nconst a 2;\nconst b a*3;\nsphere(b, [0,0,0]);\n")
    assert scene.objects[0].radius == 6.0


def test_constant_must_be_defined_before_use(parse_scene) -> None:
    scene = parse_scene("using 3D;\nsphere(1, [a, 0, 0]);\nconst a 2;\nsphere(1, [a, 0, 0]);\n")
    assert [o.center[0] for o in scene.objects] == [0.0, 2.0]
    assert "unknown constant a in namespaces 3D::, ::" in scene.warnings[0].message


def test_constant_redefinition_is_an_error_and_keeps_the_first(parse_scene) -> None:
    scene = parse_scene("using 3D;\nconst r 2;\nconst r 3;\nsphere(r, [0,0,0]);\n")
    assert scene.objects[0].radius == 2.0
    (warning,) = scene.warnings
    assert "const definition failed" in warning.message
    assert warning.loc.line == 3


def test_specifier_name_used_as_a_value(parse_scene) -> None:
    scene = parse_scene("using 3D;\nsphere(1, [sphere, 0, 0]);\n")
    assert scene.objects[0].center == (0.0, 0.0, 0.0)
    assert "sphere not a value" in scene.warnings[0].message


def test_const_only_at_top_level(parse_error) -> None:
    err = parse_error("using 3D;\nlist { const a 1; sphere(1, [0,0,0]); };\n", bsdl.BSDLSyntaxError)
    assert (err.line, err.column) == (2, len("list { ") + 1)
    assert "top level" in (err.hint or "")


# ------------------------------------------------------------------------------ namespaces


def test_user_namespace_with_prefix(parse_scene) -> None:
    scene = parse_scene("define X namespace;\nusing 3D;\nconst X::r 2;\nsphere(X::r, [0,0,0]);\n")
    assert scene.objects[0].radius == 2.0
    assert scene.warnings == ()


def test_using_a_user_namespace(parse_scene) -> None:
    scene = parse_scene(
        "define X namespace;\nusing X;\nconst r 2;\n3D::sphere(r, [0,0,0]);\n"
        # the block of 3D::list is in 3D: `r` (in X) is not visible to its children's parameters
        "3D::list { sphere(r, [0,0,0]); sphere(X::r, [0,0,0]); };\n"
    )
    assert scene.objects[0].radius == 2.0
    assert [o.radius for o in scene.objects[1].items] == [2.0]
    assert any("unknown constant r in namespaces 3D::, ::" in w.message for w in scene.warnings)


def test_using_is_limited_to_the_enclosing_block(parse_scene) -> None:
    scene = parse_scene(
        "define X namespace;\nusing 3D;\nconst X::r 5;\n"
        "list { using X; 3D::sphere(r, [0,0,0]); };\n"
        "sphere(1, [0,0,0]);\n"  # back in 3D after the block
    )
    assert scene.objects[0].items[0].radius == 5.0
    assert isinstance(scene.objects[1], n.Sphere)
    assert scene.warnings == ()


def test_using_an_unknown_namespace_is_not_checked(parse_scene) -> None:
    scene = parse_scene("using Nowhere;\n3D::sphere(1, [0,0,0]);\n")
    assert isinstance(scene.objects[0], n.Sphere)


def test_namespace_redefinition_warns(parse_scene) -> None:
    scene = parse_scene("define X namespace;\ndefine X namespace;\nusing 3D;\n")
    (warning,) = scene.warnings
    assert "namespace X already exists" in warning.message
    assert warning.loc.line == 2


def test_constants_in_the_global_namespace_are_found_from_3d(parse_scene) -> None:
    scene = parse_scene("const r 4;\nusing 3D;\nsphere(r, [0,0,0]);\nsphere(::r, [0,0,0]);\n")
    assert [o.radius for o in scene.objects] == [4.0, 4.0]


# ------------------------------------------------------------------------------ non-finite values


def test_division_by_zero_is_ieee(parse_scene) -> None:
    """The original does not check division by zero; the value is inf (or nan for 0/0)."""
    assert value_of(parse_scene, "1/0")[0] == "inf"
    assert value_of(parse_scene, "-1/0")[0] == "-inf"
    assert value_of(parse_scene, "0/0")[0] == "nan"


@pytest.mark.parametrize(
    "body",
    [
        "camera { perspective { resolution (1/0, 10); }; };",
        "camera { perspective { resolution (0/0, 10); }; };",
        "multiobject(1/0, [1,0,0]) { sphere(1, [0,0,0]); };",
        "multiobject(2, [0/0,0,0]) { sphere(1, [0,0,0]); };",
        "grid([1/0,1,1]) { sphere(1, [0,0,0]); };",
        "triangleList [0/0,1,1] { triangle([0,0,0],[1,0,0],[0,1,0]); };",
        "sphere(1, [0,0,0]) { phong { specpow 1/0; }; };",
        "sphere(1, [0,0,0]) { polygonmapper { specpow 0/0; ambient [0,0,0]; }; };",
        "cycle { action (0, 1/0, 0) { cycling; }; sphere(1, [0,0,0]); };",
        "sphere(pow(10, 400), [0,0,0]);",
        "sphere(1, [exp(1000), 0, 0]);",
        "sphere(1, [0,0,0]) { matrix [[1,0,0],[0,1,0],[0,0,1],[1/0,0,0]]; };",
    ],
)
def test_non_finite_parameters_are_rejected(body: str, parse_scene) -> None:
    """inf and nan parameters must not crash integer conversions or reach the renderer."""
    scene = parse_scene(f"using 3D;\n{body}\n")
    assert any("not a finite number" in w.message for w in scene.warnings)
    from bsdl.info import summarize

    summarize(scene)
