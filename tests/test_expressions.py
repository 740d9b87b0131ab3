import math

import casadi as ca
import numpy as np
import pytest
import sympy

from optcoord.errors import DimensionError, ExpressionError
from optcoord.model.agents import PRESETS, AgentModel, preset
from optcoord.model.expressions import FUNCTIONS, parse_expression

X = frozenset({"x1", "x2"})


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("-x1 + x2", 0.3 - 0.7 + 0.0),
        ("x1*x2 - x1/x2", 0.7 * 0.3 - 0.7 / 0.3),
        ("x1**2 + (x2 - 1)**3", 0.7**2 + (0.3 - 1) ** 3),
        (
            "-0.5*x1 - 0.5*x2*(1 - (cos(2*x1) + 2)**2)",
            -0.35 - 0.15 * (1 - (math.cos(1.4) + 2) ** 2),
        ),
        (
            "sin(x1) + cos(x2) + tan(x1) + exp(x2) + log(x1) + sqrt(x2) + tanh(x1)",
            math.sin(0.7)
            + math.cos(0.3)
            + math.tan(0.7)
            + math.exp(0.3)
            + math.log(0.7)
            + math.sqrt(0.3)
            + math.tanh(0.7),
        ),
        ("abs(x2 - x1) * sign(x2 - x1) + pi", -0.4 + math.pi),
        ("+x1", 0.7),
    ],
)
def test_casadi_and_sympy_agree_with_python_arithmetic(text, value):
    e = parse_expression(text, X)
    sx = {"x1": sympy.Symbol("x1"), "x2": sympy.Symbol("x2")}
    sym = float(e.to_sympy(sx).subs({sx["x1"]: 0.7, sx["x2"]: 0.3}).evalf())
    cx = ca.SX.sym("x", 2)
    fun = ca.Function("e", [cx], [e.to_casadi({"x1": cx[0], "x2": cx[1]})])
    assert sym == pytest.approx(value, rel=1e-12, abs=1e-12)
    assert float(fun([0.7, 0.3])) == pytest.approx(value, rel=1e-12, abs=1e-12)


def test_casadi_and_sympy_derivatives_agree():
    e = parse_expression("x1**3*sin(x2) + exp(-x1*x2)", X)
    s1, s2 = sympy.symbols("x1 x2")
    grad_sym = [sympy.diff(e.to_sympy({"x1": s1, "x2": s2}), v) for v in (s1, s2)]
    cx = ca.SX.sym("x", 2)
    grad_ca = ca.Function("g", [cx], [ca.gradient(e.to_casadi({"x1": cx[0], "x2": cx[1]}), cx)])
    point = {s1: 0.4, s2: -1.3}
    expected = [float(g.subs(point)) for g in grad_sym]
    np.testing.assert_allclose(np.asarray(grad_ca([0.4, -1.3])).ravel(), expected, rtol=1e-12)


@pytest.mark.parametrize(
    ("text", "token"),
    [
        ("__import__('os').system('true')", "__import__"),
        ("x1.real", "x1.real"),
        ("(lambda: 1)()", "lambda"),
        ("[x1 for x1 in range(3)]", "for"),
        ("open('f')", "open"),
        ("x1 if x2 else 0", "if"),
        ("x1 < x2", "<"),
        ("'text'", "text"),
        ("y + 1", "y"),
        ("sin(x1, x2)", "sin"),
        ("x1 // 2", "//"),
        ("x1[0]", "x1[0]"),
        ("9**9**9", "**"),
        ("x1**100000", "100000"),
        ("True + x1", "True"),
        ("", ""),
        ("x1 +", "x1 +"),
    ],
)
def test_outside_the_grammar_is_rejected_with_the_token(text, token):
    with pytest.raises(ExpressionError) as info:
        parse_expression(text, X)
    assert token in str(info.value) or token in info.value.token


def test_neighbour_indexing():
    e = parse_expression("-3*(x1 - x1[2])", X, indexable={"x1"}, max_index=3)
    assert e.indexed == {("x1", 2)}
    with pytest.raises(ExpressionError, match="out of range"):
        parse_expression("x1[3]", X, indexable={"x1"}, max_index=3)
    with pytest.raises(ExpressionError, match="integer literal"):
        parse_expression("x1[x2]", X, indexable={"x1"}, max_index=3)


def test_deep_nesting_is_an_error_not_a_crash():
    with pytest.raises(ExpressionError):
        parse_expression("(" * 5000 + "x1" + ")" * 5000, X)


def test_every_function_is_callable_in_both_backends():
    for name in FUNCTIONS:
        e = parse_expression(f"{name}(x1)", X)
        cx = ca.SX.sym("x")
        got = float(ca.Function("e", [cx], [e.to_casadi({"x1": cx})])(0.5))
        want = float(e.to_sympy({"x1": sympy.Float(0.5)}).evalf())
        assert got == pytest.approx(want, rel=1e-12)


def test_presets_build_and_agree_between_backends():
    assert set(PRESETS) >= {"single_integrator", "unicycle", "scalar_linear"}
    for name in PRESETS:
        model = preset(name)
        x, _, f, g = model.sympy_model()
        point = np.linspace(0.2, 0.9, model.n_states)
        sub = dict(zip(list(x), point, strict=True))
        fx = np.array(f.subs(sub).evalf(), dtype=float).ravel()
        gx = np.array(g.subs(sub).evalf(), dtype=float)
        f_fun, g_fun = model.casadi_functions()
        np.testing.assert_allclose(np.asarray(f_fun(point)).ravel(), fx, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(np.asarray(g_fun(point)), gx, rtol=1e-12, atol=1e-15)


def test_unicycle_rhs_and_params():
    uni = preset("unicycle")
    np.testing.assert_allclose(
        uni.rhs(np.array([0, 0, np.pi / 2]), np.array([2.0, 0.5])), [0.0, 2.0, 0.5], atol=1e-14
    )
    lin = preset("scalar_linear", params={"a": 2.0})
    np.testing.assert_allclose(lin.rhs(np.array([1.5]), np.array([0.5])), [3.5])
    with pytest.raises(ExpressionError, match="no parameter"):
        preset("scalar_linear", params={"b": 1.0})
    with pytest.raises(ExpressionError, match="unknown preset"):
        preset("rocket")


def test_custom_model_shape_errors():
    with pytest.raises(DimensionError, match="f:"):
        AgentModel.from_strings(["x1", "x2"], ["u"], ["x2"], [["0"], ["1"]])
    with pytest.raises(DimensionError, match="g:"):
        AgentModel.from_strings(["x1"], ["u"], ["x1"], [["1", "0"]])
    with pytest.raises(ExpressionError, match=r"f\[0\]"):
        AgentModel.from_strings(["x1"], ["u"], ["u*x1"], [["1"]])  # f may not use inputs
    with pytest.raises(ExpressionError, match="twice"):
        AgentModel.from_strings(["x", "x"], ["u"], ["0", "0"], [["1"], ["1"]])
