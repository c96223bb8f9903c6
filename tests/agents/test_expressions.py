"""The decision-skill expression language: useful, and unable to reach Python."""

import pytest

from modbot.agents import ExpressionError
from modbot.agents.expressions import Expression, evaluate

VARIABLES = {
    "r1": {"result": 3.5, "ok": True},
    "state": {"pressure": [4.0, 6.0], "mode": "auto"},
    "inputs": {"y": 120, "names": ["m1", "m2"]},
}


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("r1.result > 3 and r1.ok", True),
        ("state.pressure[1] - state.pressure[0]", 2.0),
        ("state['mode'] == 'auto'", True),
        ("0 < inputs.y <= 300", True),
        ("'m2' in inputs.names and not ('m3' in inputs.names)", True),
        ("max(state.pressure) if r1.ok else 0", 6.0),
        ("len(inputs.names) * 2 + abs(-1) // 1 % 5", 5),
        ("round(r1.result) == 4 or false", True),
        ("[inputs.y, null, true]", [120, None, True]),
        ("inputs.names + ['m3']", ["m1", "m2", "m3"]),
        ("any([r1.ok, False]) and all([])", True),
    ],
)
def test_expressions_compute_from_results_state_and_inputs(source: str, expected: object) -> None:
    assert evaluate(source, VARIABLES) == expected


@pytest.mark.parametrize(
    ("source", "problem"),
    [
        ("__import__('os').system('true')", "call"),
        ("r1.__class__", "'__class__'"),
        ("__builtins__", "'__builtins__'"),
        ("(lambda: 1)()", "call"),
        ("2 ** 100000", "Pow"),
        ("'a' * 1000000000", "Mult to str"),
        ("[x for x in inputs.names]", "ListComp"),
        ("inputs.names[0:1]", "slicing"),
        ("open('/etc/passwd')", "call"),
        ("r1.result = 3", "syntax error"),
        ("1 + ", "syntax error"),
        ("x" * 3000, "at most 2000"),
        ("+".join(["1"] * 300), "syntax nodes"),
    ],
)
def test_anything_outside_the_safe_subset_is_refused_with_the_reason(
    source: str, problem: str
) -> None:
    with pytest.raises(ExpressionError, match=problem.replace("(", r"\(").replace("*", r"\*")):
        evaluate(source, VARIABLES)


def test_runtime_errors_name_the_missing_key_or_name() -> None:
    with pytest.raises(ExpressionError, match="unknown name 'r2'"):
        evaluate("r2.result", VARIABLES)
    with pytest.raises(ExpressionError, match="no key 'missing'"):
        evaluate("r1.missing", VARIABLES)
    with pytest.raises(ExpressionError, match="index 5 out of range"):
        evaluate("state.pressure[5]", VARIABLES)
    with pytest.raises(ExpressionError, match="ZeroDivisionError"):
        evaluate("1 / 0", VARIABLES)
    with pytest.raises(ExpressionError, match="cannot look up 'x' in a float"):
        evaluate("r1.result.x", VARIABLES)


def test_a_compiled_expression_is_reused_and_lists_its_names() -> None:
    expression = Expression("a.b > c")
    assert expression.names == {"a", "c"}
    assert [expression.evaluate({"a": {"b": n}, "c": 1}) for n in (0, 2)] == [False, True]
