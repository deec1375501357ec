"""Safe parser for user-written refractive-index expressions ``n(x, y, z, t)``.

The text is parsed with :func:`ast.parse` (``mode="eval"``) and the syntax tree is
checked against an explicit whitelist, then turned into a small tree of evaluation
nodes. Nothing the user types is ever passed to ``eval``, ``exec`` or ``compile``.

Grammar (a subset of Python expression syntax)::

    expr   := number | name | expr op expr | (+|-) expr | ( expr ) | func(args)
    op     := +  -  *  /  **
    name   := x | y | z | t | pi | e | <parameter>
    func   := sin cos tan tanh exp log sqrt abs (one argument)
              atan2(y, x)  min(a, b)  max(a, b)  pow(a, b)

Evaluation uses only Python operators and the numpy ufuncs ``np.sin``, ``np.cos``,
``np.tan``, ``np.tanh``, ``np.exp``, ``np.log``, ``np.sqrt``, ``np.abs``,
``np.arctan2``, ``np.minimum``, ``np.maximum`` and ``np.power``, so the same compiled
expression works on floats, numpy arrays and the dual numbers of :mod:`core.paths.dual`
(which implement those operators and ufuncs).

Limits keep hostile input cheap to reject: at most :data:`MAX_LENGTH` characters,
:data:`MAX_NODES` syntax nodes, nesting depth :data:`MAX_DEPTH`. Constant
sub-expressions are folded at compile time; a constant power whose exponent exceeds
:data:`MAX_CONSTANT_EXPONENT` in magnitude or whose result would exceed
:data:`MAX_CONSTANT_MAGNITUDE` is rejected before it is computed (``9**9**9`` fails
in microseconds).
"""
from __future__ import annotations

import ast
import keyword
import math
import re

import numpy as np

__all__ = [
    "ExpressionError",
    "CompiledExpression",
    "compile_expression",
    "VARIABLES",
    "CONSTANTS",
    "FUNCTIONS",
    "MAX_LENGTH",
    "MAX_NODES",
    "MAX_DEPTH",
]

MAX_LENGTH = 1000
MAX_NODES = 500
MAX_DEPTH = 50
MAX_CONSTANT_EXPONENT = 1000.0
MAX_CONSTANT_MAGNITUDE = 1e300

#: Variable names in argument order of the compiled callable.
VARIABLES = ("x", "y", "z", "t")
#: Named constants.
CONSTANTS = {"pi": math.pi, "e": math.e}
#: Function name -> (numpy ufunc, number of arguments).
FUNCTIONS = {
    "sin": (np.sin, 1),
    "cos": (np.cos, 1),
    "tan": (np.tan, 1),
    "tanh": (np.tanh, 1),
    "exp": (np.exp, 1),
    "log": (np.log, 1),
    "sqrt": (np.sqrt, 1),
    "abs": (np.abs, 1),
    "atan2": (np.arctan2, 2),
    "min": (np.minimum, 2),
    "max": (np.maximum, 2),
    "pow": (np.power, 2),
}

_BINARY_SYMBOLS = {
    ast.Add: "+",
    ast.Sub: "-",
    ast.Mult: "*",
    ast.Div: "/",
    ast.Pow: "**",
}
_REJECTED_BINARY = {
    ast.Mod: "'%' (modulo)",
    ast.FloorDiv: "'//' (floor division)",
    ast.MatMult: "'@' (matrix multiplication)",
    ast.LShift: "'<<' (bit shift)",
    ast.RShift: "'>>' (bit shift)",
    ast.BitOr: "'|' (bitwise or)",
    ast.BitAnd: "'&' (bitwise and)",
}
_REJECTED_NODES = {
    "Attribute": "attribute access ('.name') is not allowed",
    "Subscript": "subscripts/indexing ('[...]') are not allowed",
    "Slice": "slices are not allowed",
    "Lambda": "lambda functions are not allowed",
    "ListComp": "comprehensions are not allowed",
    "SetComp": "comprehensions are not allowed",
    "DictComp": "comprehensions are not allowed",
    "GeneratorExp": "comprehensions/generator expressions are not allowed",
    "Compare": "comparisons (<, >, ==, ...) are not allowed",
    "BoolOp": "boolean operators (and, or) are not allowed",
    "IfExp": "conditional expressions ('a if c else b') are not allowed",
    "List": "lists are not allowed",
    "Tuple": "tuples are not allowed (use a single expression)",
    "Set": "sets are not allowed",
    "Dict": "dictionaries are not allowed",
    "JoinedStr": "strings (f-strings) are not allowed",
    "FormattedValue": "strings (f-strings) are not allowed",
    "NamedExpr": "assignment (':=') is not allowed",
    "Starred": "starred arguments ('*x') are not allowed",
    "Await": "'await' is not allowed",
    "Yield": "'yield' is not allowed",
    "YieldFrom": "'yield' is not allowed",
}

_WHITESPACE = " \t\r\n"
_ASSIGNMENT = re.compile(r"(?<![=<>!])=(?!=)")


class ExpressionError(ValueError):
    """A refractive-index expression (or one of its parameters) is invalid.

    Attributes: ``text`` (the expression text), ``column`` (0-based character
    offset in ``text`` where the problem is, or ``None``), ``message`` (the
    description without the location suffix).
    """

    def __init__(self, message: str, text: str = "", column: int | None = None):
        self.message = message
        self.text = text
        self.column = column
        where = f" (at column {column})" if column is not None else ""
        super().__init__(f"expression: {message}{where}")


# ---------------------------------------------------------------------------
# evaluation nodes


class _Node:
    __slots__ = ()
    is_constant = False

    def evaluate(self, env):  # pragma: no cover - abstract
        raise NotImplementedError


class _Constant(_Node):
    __slots__ = ("value",)
    is_constant = True

    def __init__(self, value: float):
        self.value = float(value)

    def evaluate(self, env):
        return self.value

    def __repr__(self):
        return repr(self.value)


class _Variable(_Node):
    __slots__ = ("index", "name")

    def __init__(self, name: str):
        self.name = name
        self.index = VARIABLES.index(name)

    def evaluate(self, env):
        return env[self.index]

    def __repr__(self):
        return self.name


class _Negate(_Node):
    __slots__ = ("operand",)

    def __init__(self, operand: _Node):
        self.operand = operand

    def evaluate(self, env):
        return -self.operand.evaluate(env)

    def __repr__(self):
        return f"(-{self.operand!r})"


def _add(a, b):
    return a + b


def _sub(a, b):
    return a - b


def _mul(a, b):
    return a * b


def _div(a, b):
    return a / b


def _pow(a, b):
    return a ** b


_BINARY_FUNCTIONS = {"+": _add, "-": _sub, "*": _mul, "/": _div, "**": _pow}


class _Binary(_Node):
    __slots__ = ("symbol", "function", "left", "right")

    def __init__(self, symbol: str, left: _Node, right: _Node):
        self.symbol = symbol
        self.function = _BINARY_FUNCTIONS[symbol]
        self.left = left
        self.right = right

    def evaluate(self, env):
        return self.function(self.left.evaluate(env), self.right.evaluate(env))

    def __repr__(self):
        return f"({self.left!r} {self.symbol} {self.right!r})"


class _Call(_Node):
    __slots__ = ("name", "function", "arguments")

    def __init__(self, name: str, arguments: tuple):
        self.name = name
        self.function = FUNCTIONS[name][0]
        self.arguments = arguments

    def evaluate(self, env):
        return self.function(*[a.evaluate(env) for a in self.arguments])

    def __repr__(self):
        return f"{self.name}({', '.join(repr(a) for a in self.arguments)})"


# ---------------------------------------------------------------------------
# compiled expression


class CompiledExpression:
    """A checked expression, callable as ``f(x, y, z, t=0.0)``.

    Arguments may be floats, numpy arrays (broadcast against each other) or dual
    numbers. A constant expression (one that folded to a number) still returns a
    value of the arguments' broadcast type and shape: a float for scalars, an
    array for arrays, a dual with zero partials for duals.
    """

    __slots__ = ("_text", "_parameters", "_variables_used", "_root")

    def __init__(self, text: str, parameters: dict, variables_used: frozenset,
                 root: _Node):
        self._text = text
        self._parameters = dict(parameters)
        self._variables_used = variables_used
        self._root = root

    @property
    def text(self) -> str:
        return self._text

    @property
    def parameters(self) -> dict:
        """A copy of the parameter values the expression was compiled with."""
        return dict(self._parameters)

    @property
    def variables_used(self) -> frozenset:
        """The names among x, y, z, t that appear in the expression."""
        return self._variables_used

    @property
    def depends_on_time(self) -> bool:
        return "t" in self._variables_used

    @property
    def is_constant(self) -> bool:
        """True when the expression folded to a single number."""
        return self._root.is_constant

    def __call__(self, x, y, z, t=0.0):
        """IEEE-754 arithmetic for every argument type, never an exception: division
        by zero gives +-inf (0/0 NaN), overflow inf, a function outside its domain NaN
        (a ray meeting such a value is FAILED, drawn magenta, not silently wrong)."""
        x, y, z, t = (np.float64(a) if isinstance(a, (int, float)) else a for a in (x, y, z, t))
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            value = self._root.evaluate((x, y, z, t))
        if self._root.is_constant:
            # take the type and shape of the arguments (a dual gets zero partials)
            return value + 0.0 * (x + y + z + t)
        return value

    def __repr__(self):
        return f"CompiledExpression({self._text!r}, parameters={self._parameters!r})"

    def tree(self) -> str:
        """The folded evaluation tree, fully parenthesised (for debugging)."""
        return repr(self._root)


# ---------------------------------------------------------------------------
# compiler


def _allowed_names(parameters: dict) -> str:
    parts = ["variables " + ", ".join(VARIABLES),
             "constants " + ", ".join(CONSTANTS),
             "functions " + ", ".join(FUNCTIONS)]
    if parameters:
        parts.append("parameters " + ", ".join(sorted(parameters)))
    else:
        parts.append("no parameters")
    return "; ".join(parts)


def _check_parameters(parameters) -> dict:
    if parameters is None:
        return {}
    if not isinstance(parameters, dict):
        raise ExpressionError(
            f"parameters must be a dict of name -> number, got {type(parameters).__name__}")
    checked = {}
    reserved = set(VARIABLES) | set(CONSTANTS) | set(FUNCTIONS)
    for name, value in parameters.items():
        if not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name):
            raise ExpressionError(
                f"parameter name {name!r} is not a valid identifier "
                "(letters, digits and '_', not starting with a digit, not a keyword)")
        if name.startswith("__"):
            raise ExpressionError(
                f"parameter name {name!r} must not start with '__'")
        if name in reserved:
            raise ExpressionError(
                f"parameter name {name!r} clashes with a built-in name; reserved: "
                + ", ".join(VARIABLES + tuple(CONSTANTS) + tuple(FUNCTIONS)))
        if isinstance(value, (bool, np.bool_)) or not isinstance(
                value, (int, float, np.integer, np.floating)):
            raise ExpressionError(
                f"parameter {name!r} must be a real number, got {type(value).__name__}")
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise ExpressionError(
                f"parameter {name!r} must be finite, got {value!r} "
                "(allowed range: any finite real number)")
        checked[name] = number
    return checked


class _Locator:
    """Maps positions in the parsed (single-line, left-stripped) text to columns of
    the original text: line breaks were replaced by spaces one for one."""

    def __init__(self, text: str, lead: int):
        self.text = text
        self.lead = lead

    def from_bytes(self, lineno, col_offset) -> int | None:
        """Column for an AST position (``col_offset`` counts UTF-8 bytes)."""
        if lineno is None or col_offset is None:
            return None
        prefix = self.text.encode("utf-8")[:max(col_offset, 0)]
        return self.lead + len(prefix.decode("utf-8", "ignore"))

    def from_chars(self, lineno, offset) -> int | None:
        """Column for a SyntaxError position (1-based character offset)."""
        if lineno is None or offset is None:
            return None
        return self.lead + min(max(offset - 1, 0), len(self.text))


class _Compiler:
    def __init__(self, text: str, stripped: str, lead: int, parameters: dict):
        self.text = text
        self.locator = _Locator(stripped, lead)
        self.parameters = parameters
        self.variables_used: set[str] = set()

    def error(self, message: str, node=None, column=None) -> ExpressionError:
        if node is not None:
            column = self.locator.from_bytes(getattr(node, "lineno", None),
                                             getattr(node, "col_offset", None))
        return ExpressionError(message, self.text, column)

    def operator_error(self, message: str, node, left) -> ExpressionError:
        """Error located at the operator that follows ``left`` (binary ops, compares)."""
        column = self.locator.from_bytes(getattr(left, "end_lineno", None),
                                         getattr(left, "end_col_offset", None))
        if column is None:
            return self.error(message, node)
        while column < len(self.text) and self.text[column] in _WHITESPACE + ")":
            column += 1
        return ExpressionError(message, self.text, min(column, len(self.text) - 1))

    # -- pass 1: whitelist, size and depth (iterative: no recursion on user input)

    def check(self, tree: ast.Expression) -> None:
        stack = [(tree.body, 1)]
        count = 0
        while stack:
            node, depth = stack.pop()
            count += 1
            if count > MAX_NODES:
                raise self.error(
                    f"expression is too large: more than {MAX_NODES} elements "
                    f"(allowed: at most {MAX_NODES})", node)
            if depth > MAX_DEPTH:
                raise self.error(
                    f"expression is nested too deeply: more than {MAX_DEPTH} levels "
                    f"(allowed: at most {MAX_DEPTH})", node)
            for child in self.check_node(node):
                stack.append((child, depth + 1))

    def check_node(self, node) -> list:
        """Validate one node; return the children to check."""
        kind = type(node).__name__
        if isinstance(node, ast.Constant):
            value = node.value
            if isinstance(value, bool) or value is None or value is Ellipsis:
                raise self.error(
                    f"keyword {value!r} is not allowed; only numbers, variables "
                    f"and functions ({_allowed_names(self.parameters)})", node)
            if isinstance(value, (str, bytes)):
                raise self.error("strings are not allowed; only numbers, variables "
                                 "and functions", node)
            if isinstance(value, complex):
                raise self.error("complex numbers (the 'j' suffix) are not allowed", node)
            if not isinstance(value, (int, float)):
                raise self.error(f"constant {value!r} is not allowed", node)
            return []
        if isinstance(node, ast.Name):
            name = node.id
            if name in FUNCTIONS:
                raise self.error(
                    f"function {name!r} must be called with arguments, e.g. {name}(x)",
                    node)
            if name not in VARIABLES and name not in CONSTANTS \
                    and name not in self.parameters:
                raise self.error(
                    f"unknown name {name!r}; allowed names: "
                    f"{_allowed_names(self.parameters)}", node)
            return []
        if isinstance(node, ast.BinOp):
            op = type(node.op)
            if op is ast.BitXor:
                raise self.operator_error(
                    "'^' is not a power operator here (it is bitwise xor in Python); "
                    "use ** for powers, e.g. x**2", node, node.left)
            if op in _REJECTED_BINARY:
                raise self.operator_error(
                    f"operator {_REJECTED_BINARY[op]} is not allowed; allowed "
                    "operators: + - * / **", node, node.left)
            if op not in _BINARY_SYMBOLS:
                raise self.operator_error(
                    f"operator {op.__name__} is not allowed; allowed operators: "
                    "+ - * / **", node, node.left)
            return [node.right, node.left]
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, (ast.UAdd, ast.USub)):
                return [node.operand]
            symbol = "not" if isinstance(node.op, ast.Not) else "~"
            raise self.error(f"unary operator {symbol!r} is not allowed; allowed: "
                             "unary + and -", node)
        if isinstance(node, ast.Call):
            func = node.func
            if not isinstance(func, ast.Name):
                raise self.error("only direct calls of the allowed functions are "
                                 "allowed: " + ", ".join(FUNCTIONS), node)
            name = func.id
            if name not in FUNCTIONS:
                raise self.error(
                    f"unknown function {name!r}; allowed functions: "
                    + ", ".join(FUNCTIONS), node)
            if node.keywords:
                raise self.error(
                    f"keyword arguments are not allowed in {name}(...); pass "
                    "arguments by position", node.keywords[0].value)
            for arg in node.args:
                if isinstance(arg, ast.Starred):
                    raise self.error("starred arguments ('*x') are not allowed", arg)
            arity = FUNCTIONS[name][1]
            if len(node.args) != arity:
                plural = "argument" if arity == 1 else "arguments"
                raise self.error(
                    f"function {name!r} takes exactly {arity} {plural}, "
                    f"got {len(node.args)}", node)
            return list(reversed(node.args))
        message = _REJECTED_NODES.get(kind, f"syntax element {kind!r} is not allowed")
        if isinstance(node, ast.Compare):
            raise self.operator_error(
                f"{message}; allowed operators: + - * / **", node, node.left)
        if isinstance(node, ast.Attribute):
            raise self.operator_error(
                f"{message}; use the functions "
                + ", ".join(FUNCTIONS), node, node.value)
        raise self.error(f"{message}; allowed: numbers, + - * / **, parentheses and "
                         f"{_allowed_names(self.parameters)}", node)

    # -- pass 2: build evaluation nodes (depth already bounded by MAX_DEPTH)

    def build(self, node) -> _Node:
        if isinstance(node, ast.Constant):
            try:
                value = float(node.value)
            except OverflowError:
                value = math.inf
            if not math.isfinite(value):
                raise self.error("number literal is too large (not a finite float; "
                                 f"allowed magnitude up to about {np.finfo(float).max:.3g})",
                                 node)
            return _Constant(value)
        if isinstance(node, ast.Name):
            name = node.id
            if name in VARIABLES:
                self.variables_used.add(name)
                return _Variable(name)
            if name in CONSTANTS:
                return _Constant(CONSTANTS[name])
            return _Constant(self.parameters[name])
        if isinstance(node, ast.UnaryOp):
            operand = self.build(node.operand)
            if isinstance(node.op, ast.UAdd):
                return operand
            if operand.is_constant:
                return _Constant(-operand.value)
            return _Negate(operand)
        if isinstance(node, ast.BinOp):
            symbol = _BINARY_SYMBOLS[type(node.op)]
            left = self.build(node.left)
            right = self.build(node.right)
            if left.is_constant and right.is_constant:
                return _Constant(self.fold(symbol, (left.value, right.value), node))
            if symbol == "**" and left.is_constant and left.value < 0:
                raise self.error(
                    f"({left.value:g})**(...) with a varying exponent has no real value "
                    "between integer exponents; write a positive base, or "
                    f"(-1)**n * {-left.value:g}**(...) with n fixed", node)
            return _Binary(symbol, left, right)
        if isinstance(node, ast.Call):
            name = node.func.id
            arguments = tuple(self.build(a) for a in node.args)
            if all(a.is_constant for a in arguments):
                return _Constant(self.fold(name, tuple(a.value for a in arguments), node))
            if name == "pow" and arguments[0].is_constant and arguments[0].value < 0:
                raise self.error(
                    f"pow({arguments[0].value:g}, ...) with a varying exponent has no real "
                    "value between integer exponents; use a positive base", node)
            return _Call(name, arguments)
        raise self.error(f"syntax element {type(node).__name__!r} is not allowed", node)

    def fold(self, operation: str, values: tuple, node) -> float:
        """Evaluate a constant operation at compile time, bounded and checked."""
        if operation in ("**", "pow"):
            base, exponent = values
            if abs(exponent) > MAX_CONSTANT_EXPONENT:
                raise self.error(
                    f"constant power {base:g}**{exponent:g} has an exponent that is too "
                    f"large (allowed: |exponent| <= {MAX_CONSTANT_EXPONENT:g})", node)
            if base != 0.0 and exponent * math.log10(abs(base)) > math.log10(
                    MAX_CONSTANT_MAGNITUDE):
                raise self.error(
                    f"constant power {base:g}**{exponent:g} is too large (allowed "
                    f"magnitude: at most {MAX_CONSTANT_MAGNITUDE:g})", node)
        if operation in _BINARY_FUNCTIONS:
            function = _BINARY_FUNCTIONS[operation]
            label = f"{values[0]:g} {operation} {values[1]:g}"
        else:
            function = FUNCTIONS[operation][0]
            label = f"{operation}({', '.join(f'{v:g}' for v in values)})"
        arguments = tuple(np.float64(v) for v in values)
        try:
            with np.errstate(over="raise", invalid="raise", divide="raise",
                             under="ignore"):
                result = float(function(*arguments))
        except (FloatingPointError, ZeroDivisionError, OverflowError, ValueError):
            result = math.nan
        if not math.isfinite(result):
            raise self.error(
                f"constant sub-expression {label} has no finite real value (division "
                "by zero, overflow, or outside the function's domain)", node)
        return result


def compile_expression(text: str, parameters: dict | None = None) -> CompiledExpression:
    """Parse and check ``text``; return a callable ``f(x, y, z, t)``.

    ``parameters`` maps extra names to finite numbers (names must be identifiers
    that do not clash with x, y, z, t, pi, e or a function name). Raises
    :class:`ExpressionError` (a ``ValueError``) describing what is wrong and where.
    """
    if not isinstance(text, str):
        raise ExpressionError(f"expression must be a string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(
            f"expression is too long: {len(text)} characters (allowed: at most "
            f"{MAX_LENGTH})", text, MAX_LENGTH)
    checked = _check_parameters(parameters)
    for column, char in enumerate(text):
        if (ord(char) < 32 and char not in _WHITESPACE) or ord(char) == 127:
            raise ExpressionError(
                f"control character {char!r} is not allowed", text, column)
    # line breaks act as spaces (one character each, so columns are unchanged)
    stripped = text.replace("\r", " ").replace("\n", " ").lstrip(_WHITESPACE)
    lead = len(text) - len(stripped)
    if not stripped.strip(_WHITESPACE):
        raise ExpressionError("expression is empty; write a formula such as "
                              "1 + 0.0003*exp(-z/0.2)", text, None)
    compiler = _Compiler(text, stripped, lead, checked)
    try:
        tree = ast.parse(stripped, mode="eval")
    except SyntaxError as exc:
        if exc.offset is None or exc.offset < 1:   # reported at the end of the input
            column = len(text)
        else:
            column = compiler.locator.from_chars(exc.lineno, exc.offset)
        detail = exc.msg or "invalid syntax"
        hint = ""
        if _ASSIGNMENT.search(stripped):
            hint = "; '=' (assignment or keyword argument) is not allowed"
        elif detail.startswith("invalid syntax"):
            hint = ("; expected a single formula built from numbers, names, "
                    "+ - * / **, parentheses and function calls")
        raise ExpressionError(f"syntax error: {detail}{hint}", text, column) from None
    except (RecursionError, MemoryError):
        raise ExpressionError(
            f"expression is nested too deeply (allowed: at most {MAX_DEPTH} levels)",
            text, None) from None
    except ValueError as exc:  # e.g. null bytes; control characters are caught above
        raise ExpressionError(f"cannot parse: {exc}", text, None) from None
    compiler.check(tree)
    root = compiler.build(tree.body)
    return CompiledExpression(text, checked, frozenset(compiler.variables_used), root)
