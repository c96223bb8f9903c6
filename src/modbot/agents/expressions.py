"""A small, safe expression language for decision skills — never Python's ``eval``.

The source is parsed with `ast` and only a whitelist of node types is accepted: literals,
names, ``and or not``, comparisons (``== != < <= > >= in``, chained), arithmetic
``+ - * / // %`` on numbers (and ``+`` on strings and lists), ``x if c else y``, lists,
dotted and indexed access into JSON objects and lists (``r1.result``, ``state["p"][0]``),
and calls of ``abs min max len round all any``. No attribute of a Python object is ever
read (``a.b`` is a dictionary lookup), there are no lambdas, comprehensions, imports or
assignments, and source length and node count are capped, so an expression sent by
another agent cannot do anything but compute a value from the variables it is given.

The tree is compiled once into nested closures, so evaluating costs microseconds.
"""

from __future__ import annotations

import ast
import operator
from collections.abc import Callable, Mapping
from typing import Any

from modbot.agents.errors import ExpressionError

_MAX_SOURCE = 2000
_MAX_NODES = 400

_Evaluator = Callable[[Mapping[str, Any]], Any]

_BINARY: dict[type[ast.operator], Callable[[Any, Any], Any]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.FloorDiv: operator.floordiv,
    ast.Mod: operator.mod,
}
_COMPARE: dict[type[ast.cmpop], Callable[[Any, Any], Any]] = {
    ast.Eq: operator.eq,
    ast.NotEq: operator.ne,
    ast.Lt: operator.lt,
    ast.LtE: operator.le,
    ast.Gt: operator.gt,
    ast.GtE: operator.ge,
    ast.In: lambda a, b: a in b,
    ast.NotIn: lambda a, b: a not in b,
}
_FUNCTIONS: dict[str, Callable[..., Any]] = {
    "abs": abs,
    "min": min,
    "max": max,
    "len": len,
    "round": round,
    "all": all,
    "any": any,
}
_NUMBER = (int, float)


class Expression:
    """A compiled expression; `evaluate` it against a mapping of variables."""

    __slots__ = ("_run", "names", "source")

    def __init__(self, source: str) -> None:
        if not isinstance(source, str):
            raise ExpressionError(f"expression {source!r}: expected a string")
        if len(source) > _MAX_SOURCE:
            raise ExpressionError(
                f"expression of {len(source)} characters: at most {_MAX_SOURCE} are allowed"
            )
        self.source = source
        try:
            tree = ast.parse(source.strip(), mode="eval")
        except SyntaxError as error:
            raise ExpressionError(
                f"expression {source!r}: syntax error at column {error.offset}: {error.msg}"
            ) from None
        count = sum(1 for _ in ast.walk(tree))
        if count > _MAX_NODES:
            raise ExpressionError(
                f"expression {source!r}: {count} syntax nodes, at most {_MAX_NODES} allowed"
            )
        self.names: set[str] = set()
        self._run = self._compile(tree.body)

    def evaluate(self, variables: Mapping[str, Any]) -> Any:
        """The value of the expression; raises `ExpressionError` naming what failed."""
        try:
            return self._run(variables)
        except ExpressionError:
            raise
        except (TypeError, ValueError, ZeroDivisionError, OverflowError) as error:
            raise ExpressionError(
                f"expression {self.source!r}: {type(error).__name__}: {error}"
            ) from None

    def __repr__(self) -> str:
        return f"Expression({self.source!r})"

    # -- compilation ------------------------------------------------------------------------
    def _refuse(self, node: ast.AST, what: str) -> ExpressionError:
        column = getattr(node, "col_offset", 0) + 1
        return ExpressionError(
            f"expression {self.source!r}: {what} (column {column}) is not allowed; use "
            "literals, names, and/or/not, comparisons, + - * / // %, x if c else y, "
            f"a.b / a[i] lookups and calls of {', '.join(sorted(_FUNCTIONS))}"
        )

    def _compile(self, node: ast.AST) -> _Evaluator:
        method = getattr(self, f"_compile_{type(node).__name__}", None)
        if method is None:
            raise self._refuse(node, type(node).__name__)
        compiled: _Evaluator = method(node)
        return compiled

    def _compile_Constant(self, node: ast.Constant) -> _Evaluator:
        value = node.value
        if value is not None and type(value) not in (bool, int, float, str):
            raise self._refuse(node, f"the constant {value!r}")
        return lambda _: value

    def _compile_Name(self, node: ast.Name) -> _Evaluator:
        name = node.id
        if name in ("true", "True"):
            return lambda _: True
        if name in ("false", "False"):
            return lambda _: False
        if name in ("null", "None"):
            return lambda _: None
        if name.startswith("__"):
            raise self._refuse(node, f"the name {name!r}")
        self.names.add(name)
        source = self.source

        def lookup(variables: Mapping[str, Any]) -> Any:
            try:
                return variables[name]
            except KeyError:
                raise ExpressionError(
                    f"expression {source!r}: unknown name {name!r}; known: {sorted(variables)}"
                ) from None

        return lookup

    def _compile_BoolOp(self, node: ast.BoolOp) -> _Evaluator:
        parts = [self._compile(v) for v in node.values]
        if isinstance(node.op, ast.And):
            return lambda v: all(bool(p(v)) for p in parts)
        return lambda v: any(bool(p(v)) for p in parts)

    def _compile_UnaryOp(self, node: ast.UnaryOp) -> _Evaluator:
        operand = self._compile(node.operand)
        if isinstance(node.op, ast.Not):
            return lambda v: not operand(v)
        if isinstance(node.op, (ast.USub, ast.UAdd)):
            negate = isinstance(node.op, ast.USub)
            source = self.source

            def sign(v: Mapping[str, Any]) -> Any:
                value = operand(v)
                if type(value) not in _NUMBER:
                    raise ExpressionError(f"expression {source!r}: sign of non-number {value!r}")
                return -value if negate else value

            return sign
        raise self._refuse(node, f"the operator {type(node.op).__name__}")

    def _compile_BinOp(self, node: ast.BinOp) -> _Evaluator:
        function = _BINARY.get(type(node.op))
        if function is None:
            raise self._refuse(node, f"the operator {type(node.op).__name__}")
        left, right = self._compile(node.left), self._compile(node.right)
        is_add = isinstance(node.op, ast.Add)
        source = self.source

        def binary(v: Mapping[str, Any]) -> Any:
            a, b = left(v), right(v)
            numbers = type(a) in _NUMBER and type(b) in _NUMBER
            same_sequence = is_add and type(a) is type(b) and type(a) in (str, list)
            if not (numbers or same_sequence):
                raise ExpressionError(
                    f"expression {source!r}: cannot apply {type(node.op).__name__} to "
                    f"{type(a).__name__} and {type(b).__name__}"
                )
            return function(a, b)

        return binary

    def _compile_Compare(self, node: ast.Compare) -> _Evaluator:
        first = self._compile(node.left)
        rest = []
        for op, comparator in zip(node.ops, node.comparators, strict=True):
            function = _COMPARE.get(type(op))
            if function is None:
                raise self._refuse(node, f"the comparison {type(op).__name__}")
            rest.append((function, self._compile(comparator)))

        def compare(v: Mapping[str, Any]) -> bool:
            left = first(v)
            for function, right_of in rest:
                right = right_of(v)
                if not function(left, right):
                    return False
                left = right
            return True

        return compare

    def _compile_IfExp(self, node: ast.IfExp) -> _Evaluator:
        test, body, orelse = (self._compile(n) for n in (node.test, node.body, node.orelse))
        return lambda v: body(v) if test(v) else orelse(v)

    def _compile_List(self, node: ast.List) -> _Evaluator:
        items = [self._compile(e) for e in node.elts]
        return lambda v: [item(v) for item in items]

    _compile_Tuple = _compile_List

    def _compile_Attribute(self, node: ast.Attribute) -> _Evaluator:
        if node.attr.startswith("__"):
            raise self._refuse(node, f"the name {node.attr!r}")
        container = self._compile(node.value)
        key = node.attr
        return self._lookup(container, lambda _: key)

    def _compile_Subscript(self, node: ast.Subscript) -> _Evaluator:
        if isinstance(node.slice, ast.Slice):
            raise self._refuse(node, "slicing")
        return self._lookup(self._compile(node.value), self._compile(node.slice))

    def _lookup(self, container: _Evaluator, key_of: _Evaluator) -> _Evaluator:
        source = self.source

        def lookup(v: Mapping[str, Any]) -> Any:
            value, key = container(v), key_of(v)
            if isinstance(value, dict):
                if key not in value:
                    raise ExpressionError(
                        f"expression {source!r}: no key {key!r}; keys are {sorted(value)}"
                    )
                return value[key]
            if isinstance(value, list) and type(key) is int:
                if not -len(value) <= key < len(value):
                    raise ExpressionError(
                        f"expression {source!r}: index {key} out of range for {len(value)} items"
                    )
                return value[key]
            raise ExpressionError(
                f"expression {source!r}: cannot look up {key!r} in a {type(value).__name__}"
            )

        return lookup

    def _compile_Call(self, node: ast.Call) -> _Evaluator:
        if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCTIONS:
            raise self._refuse(node, "this call")
        if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
            raise self._refuse(node, "keyword or starred arguments")
        function = _FUNCTIONS[node.func.id]
        arguments = [self._compile(a) for a in node.args]
        return lambda v: function(*(a(v) for a in arguments))


def evaluate(source: str, variables: Mapping[str, Any]) -> Any:
    """Compile and evaluate ``source`` once (prefer `Expression` for repeated use)."""
    return Expression(source).evaluate(variables)
