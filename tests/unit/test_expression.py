"""The track-value expression evaluator: what it computes, and everything it must refuse."""

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vtcd.config import track_parameters
from vtcd.errors import ParameterError
from vtcd.config.expression import expression

X = np.linspace(0.0, 60.0, 13)
Y = np.zeros_like(X)


def test_soft_zone_matches_numpy():
    f = expression("pad.stiffness_z", "where((x > 30) & (x < 35), 2e7, 4e7)")
    np.testing.assert_array_equal(f(X, Y), np.where((X > 30) & (X < 35), 2e7, 4e7))


@pytest.mark.parametrize("text, expected", [
    ("4e7 * (1 + 0.1 * sin(2 * pi * x / 6.5))", 4e7 * (1 + 0.1 * np.sin(2 * np.pi * X / 6.5))),
    ("clip(3e7 + 1e6 * x, 3e7, 5e7)", np.clip(3e7 + 1e6 * X, 3e7, 5e7)),
    ("maximum(2e7, minimum(4e7, 1e6 * x))", np.maximum(2e7, np.minimum(4e7, 1e6 * X))),
    ("where(10 < x <= 20, 1.0, 2.0)", np.where((X > 10) & (X <= 20), 1.0, 2.0)),
    ("where(x < 10 or x > 50, 1.0, 2.0)", np.where((X < 10) | (X > 50), 1.0, 2.0)),
    ("where(not x < 10, 1.0, 2.0)", np.where(~(X < 10), 1.0, 2.0)),
    ("sqrt(abs(x - 30)) + exp(-x) + log(x + 1) - y", np.sqrt(np.abs(X - 30)) + np.exp(-X)
     + np.log(X + 1)),
    ("2 ** 3 * x % 7 // 2", (8 * X) % 7 // 2),
    ("-x + +y", -X),
])
def test_permitted_forms_evaluate_like_numpy(text, expected):
    np.testing.assert_allclose(expression("k", text)(X, Y), expected, rtol=1e-14)


BYPASSES = [
    # the published escape: a lambda / comprehension hides names from the outer code object
    "(lambda: ().__class__.__bases__[0].__subclasses__())()",
    "[c for c in ().__class__.__bases__[0].__subclasses__() if c.__name__ == 'Popen'][0]",
    "[c for c in ().__class__.__base__.__subclasses__()][0]('id', shell=True)",
    "{c: 1 for c in ()}", "{c for c in ()}", "(c for c in ())",
    "().__class__", "x.__class__", "x.real", "x[0]", "where.__globals__",
    "__import__('os').system('id')", "eval('1')", "exec('1')", "open('/etc/passwd')",
    "getattr(x, 'real')", "np.sin(x)", "system('id')", "vars()", "globals()",
    "clip(x, a_min=1, a_max=2)", "where(*[x, 1, 2])", "sin(x, x)",
    "(y := 3)", "f'{x}'", "'abc'", "b'abc'", "[1, 2]", "(1, 2)", "{1: 2}", "None", "True",
    "x if x else y", "1 ^ 2", "1 << 2", "x @ x", "...",
]


@pytest.mark.parametrize("text", BYPASSES)
def test_every_bypass_form_is_refused_before_running(text):
    with pytest.raises(ParameterError, match=r"^pad\.stiffness_z"):
        expression("pad.stiffness_z", text)


@pytest.mark.parametrize("text", ["9**9**9", "x ** 1e6", "(x + 2) ** (x * 100)", "10 ** 400",
                                  "1" + "0" * 400, "1e400", "(" * 5000 + "x" + ")" * 5000,
                                  "+".join(["x"] * 2000), "-" * 500 + "x"])
def test_expressions_that_would_hang_or_explode_are_refused_quickly(text):
    t0 = time.perf_counter()
    with pytest.raises(ParameterError, match=r"^k\b"):
        expression("k", text)(X, Y)
    assert time.perf_counter() - t0 < 1.0


def test_redundant_parentheses_are_harmless():
    np.testing.assert_array_equal(expression("k", "(" * 150 + "x" + ")" * 150)(X, Y), X)


def test_non_finite_result_names_key_and_position():
    with pytest.raises(ParameterError, match=r"pad\.stiffness_z .* not finite at x = 0 m"):
        expression("pad.stiffness_z", "4e7 / x")(X, Y)


def test_track_section_and_set_reach_the_safe_evaluator(tmp_path):
    marker = tmp_path / "pwned"
    attack = ("[c for c in ().__class__.__base__.__subclasses__() if c.__name__ == "
              f"'Popen'][0]('touch {marker}', shell=True)")
    with pytest.raises(ParameterError, match="is not allowed"):
        track_parameters({"track": {"pad": {"stiffness_z": attack}}})
    with pytest.raises(ParameterError, match="is not allowed"):
        track_parameters({}, [f"pad.stiffness_z={attack}"])
    assert not marker.exists()


ATOMS = st.sampled_from(["x", "y", "pi", "1", "2.5", "4e7", "0", "-1", "1e-3", "__class__",
                         "os", "lambda", "[0]", ".real", "'s'", "where", "sin", "clip", "exp"])
OPS = st.sampled_from(["+", "-", "*", "/", "**", "%", "//", "<", ">=", "==", "&", "|", " and ",
                       " or ", " not ", "(", ")", ",", "[", "]", ".", ":", " if ", " for ",
                       " in ", "=", "@", "^", "~", "{", "}"])


@settings(max_examples=400, deadline=1000)
@given(st.lists(st.one_of(ATOMS, OPS), min_size=1, max_size=25))
def test_fuzzed_text_either_evaluates_finitely_or_gives_a_parameter_error(tokens):
    text = "".join(tokens)
    try:
        value = expression("k", text)(X, Y)
    except ParameterError as exc:
        assert str(exc).startswith("k") and "\n" not in str(exc)
    else:
        assert value.shape == X.shape and np.all(np.isfinite(value))


@pytest.mark.parametrize("text", ["0/0", "1/0", "1 % 0", "1 // 0", "pi / 0", "1 / (x - x)"])
def test_division_by_zero_is_a_one_line_error(text):
    with pytest.raises(ParameterError, match="is not finite at x"):
        expression("pad.stiffness_z", text)(X, Y)


@settings(max_examples=200, deadline=1000)
@given(st.text(max_size=60))
def test_arbitrary_text_never_escapes_as_another_exception(text):
    try:
        expression("k", text)(X, Y)
    except ParameterError:
        pass


@pytest.mark.parametrize("text", ["(x > 1) and 6e7 or 5e7", "x and 6e7", "6e7 | 5e7",
                                  "not 6e7", "where((x > 1) & 2, 6e7, 5e7)", "~x"])
def test_logical_operators_take_conditions_only(text):
    # Python's `c and a or b` is a or b; elementwise it would silently give 0 or 1
    with pytest.raises(ParameterError, match="combines conditions .* where\\(condition, a, b\\)"):
        expression("k", text)
