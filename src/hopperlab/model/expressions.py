"""The arithmetic a model file may write in place of a number.

    [parameters]
    b = 0.35                      # a number
    w = "2 * b"                   # or an expression of other parameters
    [[legs]]
    foot = ["b", 0.0, 0.0]        # any foot component or stiffness share may be one too
    stiffness = "0.5 * s"

An expression is numbers, parameter names, ``+ - * / **``, parentheses, the functions
``sin cos tan sqrt`` and the constant ``pi``; nothing else parses. Names that are not
declared parameters, and parameters defined through each other in a cycle, are errors.
"""

from __future__ import annotations

import ast
import math
import operator

FUNCTIONS = {"sin": math.sin, "cos": math.cos, "tan": math.tan, "sqrt": math.sqrt}
CONSTANTS = {"pi": math.pi}
_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: operator.pow}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg}
GRAMMAR = "numbers, parameter names, + - * / **, parentheses, sin cos tan sqrt and pi"


class ExpressionError(ValueError):
    """An expression that does not parse, names an unknown parameter, or has no value."""


def parse(text: str) -> ast.expr:
    """The expression's tree, checked against the grammar."""
    if len(text) > 1000:
        raise ExpressionError(f"expression {text[:40]!r}... is longer than 1000 characters")
    try:
        tree = ast.parse(text.strip(), mode="eval").body
    except SyntaxError:
        raise ExpressionError(f"{text!r} is not an expression ({GRAMMAR})") from None
    for node in ast.walk(tree):
        ok = (isinstance(node, (ast.BinOp, ast.UnaryOp, ast.Name, ast.Load)) or type(node) in _BINARY
              or type(node) in _UNARY
              or (isinstance(node, ast.Constant) and type(node.value) in (int, float))
              or (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                  and node.func.id in FUNCTIONS and len(node.args) == 1 and not node.keywords))
        if not ok:
            raise ExpressionError(f"{text!r}: only {GRAMMAR} are allowed")
    return tree


def names(tree: ast.expr) -> set[str]:
    """The parameter names an expression uses (functions and constants left out)."""
    calls = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    return {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and id(n) not in calls
            and n.id not in CONSTANTS}


def evaluate(tree: ast.expr, values: dict[str, float]) -> float:
    def ev(node):
        if isinstance(node, ast.Constant):
            return float(node.value)
        if isinstance(node, ast.Name):
            return CONSTANTS[node.id] if node.id in CONSTANTS else values[node.id]
        if isinstance(node, ast.BinOp):
            return _BINARY[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.UnaryOp):
            return _UNARY[type(node.op)](ev(node.operand))
        return FUNCTIONS[node.func.id](ev(node.args[0]))

    try:
        x = float(ev(tree))
    except (ArithmeticError, ValueError):
        x = math.nan
    if not math.isfinite(x):
        raise ExpressionError(f"{ast.unparse(tree)!r} has no finite value at "
                              f"{ {k: values[k] for k in sorted(names(tree))} }")
    return x


def resolve(definitions: dict[str, float | str], overrides: dict[str, float] | None = None
            ) -> dict[str, float]:
    """Every parameter's value: numbers as they are, expressions evaluated in dependency
    order, ``overrides`` replacing definitions. Raises for unknown names and cycles."""
    overrides = overrides or {}
    trees = {k: parse(v) for k, v in definitions.items()
             if isinstance(v, str) and k not in overrides}
    for k, tree in trees.items():
        unknown = sorted(names(tree) - set(definitions))
        if unknown:
            raise ExpressionError(f"parameter {k} = {definitions[k]!r} uses {unknown[0]!r}, "
                                  f"which is not a declared parameter (declared: "
                                  f"{', '.join(sorted(definitions)) or 'none'})")
    values = {k: float(v) for k, v in definitions.items() if k not in trees and k not in overrides}
    values.update({k: float(v) for k, v in overrides.items()})
    state: dict[str, int] = {}  # 1: being resolved, 2: done

    def visit(k, path):
        if k in values:
            return
        if state.get(k) == 1:
            cycle = path[path.index(k):] + [k]
            raise ExpressionError(f"parameters defined through each other in a cycle: "
                                  f"{' -> '.join(cycle)}")
        state[k] = 1
        for dep in sorted(names(trees[k])):
            visit(dep, path + [k])
        values[k] = evaluate(trees[k], values)
        state[k] = 2

    for k in trees:
        visit(k, [])
    return values
