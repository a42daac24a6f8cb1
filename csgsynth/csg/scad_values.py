"""OpenSCAD values, operators and built-in functions, for :mod:`csgsynth.csg.scad_eval`.

Values are Python objects: numbers are ``float``, booleans ``bool``, strings ``str``,
vectors ``list``, ``undef`` is ``None`` and ranges are :class:`RangeValue`. As in
OpenSCAD, an operator applied to operands it does not take gives ``undef`` (the
primitive that receives it reports the bad argument), and trigonometry is in degrees
with exact values at multiples of 30 and 45 degrees (OpenSCAD's ``sin_degrees``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# A range with more elements than this is refused (OpenSCAD warns at a million too).
MAX_RANGE_ELEMENTS = 1_000_000

_SQRT1_2 = math.sqrt(0.5)
_SQRT3_4 = math.sqrt(0.75)


@dataclass(frozen=True)
class RangeValue:
    """``[start : step : end]``."""

    start: float
    step: float
    end: float

    def count(self) -> int:
        if self.step == 0 or not all(map(math.isfinite, (self.start, self.step, self.end))):
            return 0
        steps = math.floor((self.end - self.start) / self.step + 1e-12)
        return max(steps + 1, 0)

    def values(self) -> list[float]:
        return [self.start + i * self.step for i in range(self.count())]


def sin_degrees(x: float) -> float:
    """Sine of ``x`` degrees, exact at multiples of 30 and 45 degrees (as OpenSCAD)."""
    if not math.isfinite(x):
        return math.nan
    x = math.fmod(x, 360.0)
    if x < 0:
        x += 360.0
    oppose = x >= 180.0
    if oppose:
        x -= 180.0
    if x > 90.0:
        x = 180.0 - x
    if x < 45.0:
        value = 0.5 if x == 30.0 else math.sin(math.radians(x))
    elif x == 45.0:
        value = _SQRT1_2
    elif x == 60.0:
        value = _SQRT3_4
    else:
        value = math.cos(math.radians(90.0 - x))
    return -value if oppose else value


def cos_degrees(x: float) -> float:
    """Cosine of ``x`` degrees, exact at multiples of 30 and 45 degrees (as OpenSCAD)."""
    if not math.isfinite(x):
        return math.nan
    x = math.fmod(x, 360.0)
    if x < 0:
        x += 360.0
    oppose = x >= 180.0
    if oppose:
        x -= 180.0
    if x > 90.0:
        x = 180.0 - x
        oppose = not oppose
    if x > 45.0:
        value = 0.5 if x == 60.0 else math.sin(math.radians(90.0 - x))
    elif x == 45.0:
        value = _SQRT1_2
    elif x == 30.0:
        value = _SQRT3_4
    else:
        value = math.cos(math.radians(x))
    return -value if oppose else value


def is_number(value) -> bool:
    return isinstance(value, float)


def truthy(value) -> bool:
    if value is None:
        return False
    if isinstance(value, bool):
        return value
    if isinstance(value, float):
        return value != 0.0
    if isinstance(value, (str, list)):
        return len(value) > 0
    return True


def equal(a, b) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(equal(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


def _divide(a: float, b: float) -> float:
    if b != 0.0:
        return a / b
    if a == 0.0 or math.isnan(a):
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


def _elementwise(op, a, b):
    if len(a) != len(b):
        return None
    out = [binary_op(op, x, y) for x, y in zip(a, b)]
    return None if any(v is None for v in out) else out


def _multiply(a, b):
    if is_number(a) and is_number(b):
        return a * b
    if is_number(a) and isinstance(b, list):
        return _scale(b, a)
    if isinstance(a, list) and is_number(b):
        return _scale(a, b)
    if isinstance(a, list) and isinstance(b, list):
        if a and b and all(is_number(x) for x in a) and all(is_number(x) for x in b):
            return sum(x * y for x, y in zip(a, b)) if len(a) == len(b) else None
        if a and all(isinstance(row, list) for row in a):
            if b and all(isinstance(row, list) for row in b):  # matrix times matrix
                columns = list(map(list, zip(*b)))
                return [[_multiply(row, col) for col in columns] for row in a]
            return [_multiply(row, b) for row in a]  # matrix times vector
        if b and all(isinstance(row, list) for row in b):  # vector times matrix
            return [_multiply(a, list(col)) for col in zip(*b)]
    return None


def _scale(vector: list, factor: float):
    out = [_multiply(x, factor) if isinstance(x, list) else (x * factor if is_number(x) else None) for x in vector]
    return None if any(v is None for v in out) else out


def binary_op(op: str, a, b):
    """Apply a binary operator; ``None`` (undef) where OpenSCAD gives undef."""
    if op == "==":
        return equal(a, b)
    if op == "!=":
        return not equal(a, b)
    if op == "&&":
        return truthy(a) and truthy(b)
    if op == "||":
        return truthy(a) or truthy(b)
    if op in ("<", "<=", ">", ">="):
        if (is_number(a) and is_number(b)) or (isinstance(a, str) and isinstance(b, str)):
            return {"<": a < b, "<=": a <= b, ">": a > b, ">=": a >= b}[op]
        return None
    if op in ("+", "-"):
        if is_number(a) and is_number(b):
            return a + b if op == "+" else a - b
        if isinstance(a, list) and isinstance(b, list):
            return _elementwise(op, a, b)
        return None
    if op == "*":
        return _multiply(a, b)
    if op == "/":
        if is_number(a) and is_number(b):
            return _divide(a, b)
        if isinstance(a, list) and is_number(b):
            out = [binary_op("/", x, b) for x in a]
            return None if any(v is None for v in out) else out
        if is_number(a) and isinstance(b, list):
            out = [binary_op("/", a, x) for x in b]
            return None if any(v is None for v in out) else out
        return None
    if op == "%":
        if is_number(a) and is_number(b):
            return math.fmod(a, b) if b != 0.0 and math.isfinite(a) else math.nan
        return None
    if op == "^":
        if is_number(a) and is_number(b):
            try:
                return math.pow(a, b)
            except (OverflowError, ValueError):
                return math.nan if a < 0 else math.inf
        return None
    raise ValueError(f"unknown operator {op}")  # pragma: no cover - the parser emits only the above


def unary_op(op: str, a):
    if op == "!":
        return not truthy(a)
    if op == "+":
        return a if is_number(a) or isinstance(a, list) else None
    if is_number(a):
        return -a
    if isinstance(a, list):
        out = [unary_op("-", x) for x in a]
        return None if any(v is None for v in out) else out
    return None


# ------------------------------------------------------------------------- built-in functions
def _numbers(args, count):
    if len(args) != count or not all(is_number(a) for a in args):
        return None
    return args


def _math1(fn):
    def call(args):
        xs = _numbers(args, 1)
        if xs is None:
            return None
        try:
            return float(fn(xs[0]))
        except (ValueError, OverflowError):
            return math.nan
    return call


def _asin(x):
    return math.degrees(math.asin(x))


def _acos(x):
    return math.degrees(math.acos(x))


def _atan2(args):
    xs = _numbers(args, 2)
    return None if xs is None else math.degrees(math.atan2(xs[0], xs[1]))


def _pow(args):
    xs = _numbers(args, 2)
    return None if xs is None else binary_op("^", xs[0], xs[1])


def _min_max(pick):
    def call(args):
        items = args[0] if len(args) == 1 and isinstance(args[0], list) else args
        if not items or not all(is_number(a) for a in items):
            return None
        return pick(items)
    return call


def _len(args):
    if len(args) == 1 and isinstance(args[0], (list, str)):
        return float(len(args[0]))
    return None


def _norm(args):
    if len(args) == 1 and isinstance(args[0], list) and all(is_number(x) for x in args[0]):
        return math.sqrt(sum(x * x for x in args[0]))
    return None


def _cross(args):
    if len(args) == 2 and all(isinstance(v, list) and len(v) == 3 and all(map(is_number, v)) for v in args):
        (a0, a1, a2), (b0, b1, b2) = args
        return [a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0]
    return None


def _concat(args):
    out = []
    for a in args:
        out.extend(a if isinstance(a, list) else [a])
    return out


def _round(x):
    return math.floor(x + 0.5) if x >= 0 else -math.floor(-x + 0.5)


def _sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def _log(args):
    if len(args) == 2 and all(map(is_number, args)):
        return math.log(args[1]) / math.log(args[0]) if args[0] > 0 and args[1] > 0 else math.nan
    return _math1(math.log10)(args)


def _str(args):
    return "".join(to_text(a) for a in args)


def to_text(value) -> str:
    """OpenSCAD's ``str()`` of a value."""
    if value is None:
        return "undef"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return str(int(value)) if value.is_integer() and abs(value) < 1e15 else repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(to_text(v) for v in value) + "]"
    if isinstance(value, RangeValue):
        return f"[{to_text(value.start)} : {to_text(value.step)} : {to_text(value.end)}]"
    return value


def _type_test(test):
    return lambda args: bool(len(args) == 1 and test(args[0]))


BUILTIN_FUNCTIONS = {
    "sin": _math1(sin_degrees),
    "cos": _math1(cos_degrees),
    "tan": _math1(lambda x: sin_degrees(x) / cos_degrees(x) if cos_degrees(x) != 0 else math.inf),
    "asin": _math1(_asin),
    "acos": _math1(_acos),
    "atan": _math1(lambda x: math.degrees(math.atan(x))),
    "atan2": _atan2,
    "sqrt": _math1(math.sqrt),
    "abs": _math1(abs),
    "floor": _math1(math.floor),
    "ceil": _math1(math.ceil),
    "round": _math1(_round),
    "exp": _math1(math.exp),
    "ln": _math1(math.log),
    "log": _log,
    "sign": _math1(_sign),
    "pow": _pow,
    "min": _min_max(min),
    "max": _min_max(max),
    "len": _len,
    "norm": _norm,
    "cross": _cross,
    "concat": _concat,
    "str": _str,
    "is_undef": _type_test(lambda v: v is None),
    "is_num": _type_test(lambda v: is_number(v) and not math.isnan(v)),
    "is_bool": _type_test(lambda v: isinstance(v, bool)),
    "is_string": _type_test(lambda v: isinstance(v, str)),
    "is_list": _type_test(lambda v: isinstance(v, list)),
}


__all__ = [
    "RangeValue",
    "MAX_RANGE_ELEMENTS",
    "sin_degrees",
    "cos_degrees",
    "is_number",
    "truthy",
    "equal",
    "binary_op",
    "unary_op",
    "to_text",
    "BUILTIN_FUNCTIONS",
]
