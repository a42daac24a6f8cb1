"""A recursive-descent parser for the OpenSCAD language: tokens -> syntax tree.

The syntax tree is plain frozen data (every node carries its 1-based ``line`` and
``column``); :mod:`csgsynth.csg.scad_eval` turns it into a CSG tree. The grammar is
OpenSCAD 2021.01's, minus list comprehensions, ``let`` expressions and function
literals, which are reported as unsupported where they occur. Operator precedence,
loosest first: ``?:``, ``||``, ``&&``, ``== !=``, ``< <= > >=``, ``+ -``, ``* / %``,
unary ``- + !``, ``^`` (right-associative), then calls, indexing and ``.x``.

Nesting (parentheses, vectors, blocks, chained instantiations) is limited to
:data:`MAX_NESTING` levels, so a hostile file gives a ScadError, not a RecursionError.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ScadError
from .scad_lexer import ScadUnsupportedError, Token, tokenize

MAX_NESTING = 100


# ----------------------------------------------------------------------------- expressions
@dataclass(frozen=True)
class Expr:
    line: int
    column: int


@dataclass(frozen=True)
class Literal(Expr):
    """A number, string, boolean or ``undef`` (None)."""

    value: object


@dataclass(frozen=True)
class Var(Expr):
    name: str


@dataclass(frozen=True)
class Vector(Expr):
    items: tuple[Expr, ...]


@dataclass(frozen=True)
class Range(Expr):
    """``[start : end]`` or ``[start : step : end]``; ``step`` None means 1."""

    start: Expr
    step: Expr | None
    end: Expr


@dataclass(frozen=True)
class Unary(Expr):
    op: str
    operand: Expr


@dataclass(frozen=True)
class Binary(Expr):
    op: str
    left: Expr
    right: Expr


@dataclass(frozen=True)
class Ternary(Expr):
    condition: Expr
    then: Expr
    otherwise: Expr


@dataclass(frozen=True)
class Argument:
    """``name = value`` or a positional ``value`` (name None)."""

    name: str | None
    value: Expr
    line: int
    column: int


@dataclass(frozen=True)
class Call(Expr):
    callee: Expr
    args: tuple[Argument, ...]


@dataclass(frozen=True)
class Index(Expr):
    target: Expr
    index: Expr


@dataclass(frozen=True)
class Member(Expr):
    target: Expr
    name: str


# ------------------------------------------------------------------------------ statements
@dataclass(frozen=True)
class Stmt:
    line: int
    column: int


@dataclass(frozen=True)
class Parameter:
    name: str
    default: Expr | None
    line: int
    column: int


@dataclass(frozen=True)
class Assignment(Stmt):
    name: str
    value: Expr


@dataclass(frozen=True)
class ModuleDef(Stmt):
    name: str
    params: tuple[Parameter, ...]
    body: tuple[Stmt, ...]


@dataclass(frozen=True)
class FunctionDef(Stmt):
    name: str
    params: tuple[Parameter, ...]
    body: Expr


@dataclass(frozen=True)
class Instantiation(Stmt):
    """A module call ``name(args) children``; ``modifier`` is one of "", "*", "%", "#", "!"."""

    name: str
    args: tuple[Argument, ...]
    children: tuple[Stmt, ...]
    modifier: str = ""


@dataclass(frozen=True)
class If(Stmt):
    condition: Expr
    then: tuple[Stmt, ...]
    otherwise: tuple[Stmt, ...]


_BINARY_PRECEDENCE = {
    "||": 1, "&&": 2, "==": 3, "!=": 3, "<": 4, "<=": 4, ">": 4, ">=": 4,
    "+": 5, "-": 5, "*": 6, "/": 6, "%": 6,
}
_MODIFIERS = ("*", "%", "#", "!")


class _Parser:
    def __init__(self, tokens: list[Token], path: str | None):
        self.tokens = tokens
        self.pos = 0
        self.path = path
        self.depth = 0

    # -- helpers
    @property
    def tok(self) -> Token:
        return self.tokens[self.pos]

    def peek(self, offset: int = 1) -> Token:
        return self.tokens[min(self.pos + offset, len(self.tokens) - 1)]

    def error(self, message: str, token: Token | None = None) -> ScadError:
        token = token or self.tok
        return ScadError(message, token.line, token.column, self.path)

    def unsupported(self, what: str, token: Token) -> ScadUnsupportedError:
        return ScadUnsupportedError(f"unsupported construct {what}", token.line, token.column, self.path)

    def at(self, text: str) -> bool:
        # only operators and keywords have these texts (a string token keeps its quotes)
        return self.tokens[self.pos].text == text

    def expect(self, text: str, context: str) -> Token:
        if not self.at(text):
            raise self.error(f"expected '{text}' {context}, found {_describe(self.tok)}")
        token = self.tok
        self.pos += 1
        return token

    def expect_ident(self, context: str) -> Token:
        if self.tok.kind != "ident":
            raise self.error(f"expected a name {context}, found {_describe(self.tok)}")
        token = self.tok
        self.pos += 1
        return token

    def enter(self) -> None:
        self.depth += 1
        if self.depth > MAX_NESTING:
            raise self.error(f"the program is nested more than {MAX_NESTING} levels deep")

    def leave(self) -> None:
        self.depth -= 1

    # -- statements
    def program(self) -> tuple[Stmt, ...]:
        body = []
        while self.tok.kind != "eof":
            body.extend(self.statement())
        return tuple(body)

    def statement(self) -> list[Stmt]:
        """One statement; returns a list because ';' alone is no statement."""
        tok = self.tok
        if self.at(";"):
            self.pos += 1
            return []
        if self.at("{"):
            # OpenSCAD adds a bare block's statements to the enclosing scope: no group node.
            return list(self.block())
        if self.at("module"):
            return [self.module_def()]
        if self.at("function"):
            return [self.function_def()]
        if tok.kind == "ident" and self.peek().kind == "op" and self.peek().text == "=":
            self.pos += 2
            value = self.expression()
            self.expect(";", f"after the assignment to '{tok.text}'")
            return [Assignment(tok.line, tok.column, tok.text, value)]
        return [self.instantiation()]

    def block(self) -> tuple[Stmt, ...]:
        self.enter()
        self.expect("{", "to open a block")
        body = []
        while not self.at("}"):
            if self.tok.kind == "eof":
                raise self.error("expected '}' to close the block, found end of file")
            body.extend(self.statement())
        self.pos += 1
        self.leave()
        return tuple(body)

    def params(self, what: str) -> tuple[Parameter, ...]:
        self.expect("(", f"after the {what} name")
        params = []
        while not self.at(")"):
            name = self.expect_ident(f"for a parameter of the {what}")
            default = None
            if self.at("="):
                self.pos += 1
                default = self.expression()
            params.append(Parameter(name.text, default, name.line, name.column))
            if not self.at(")"):
                self.expect(",", "between parameters")
        self.pos += 1
        return tuple(params)

    def module_def(self) -> ModuleDef:
        start = self.expect("module", "")
        name = self.expect_ident("after 'module'")
        params = self.params("module")
        body = self.child_statements()
        return ModuleDef(start.line, start.column, name.text, params, body)

    def function_def(self) -> FunctionDef:
        start = self.expect("function", "")
        name = self.expect_ident("after 'function'")
        params = self.params("function")
        self.expect("=", f"after the parameters of function '{name.text}'")
        body = self.expression()
        self.expect(";", f"after the body of function '{name.text}'")
        return FunctionDef(start.line, start.column, name.text, params, body)

    def child_statements(self) -> tuple[Stmt, ...]:
        """What follows a module call: ';', a block, or one more instantiation."""
        if self.at(";"):
            self.pos += 1
            return ()
        if self.at("{"):
            return self.block()
        self.enter()
        child = (self.instantiation(),)
        self.leave()
        return child

    def instantiation(self) -> Stmt:
        tok = self.tok
        modifier = ""
        while self.tok.kind == "op" and self.tok.text in _MODIFIERS:
            modifier = modifier or self.tok.text
            self.pos += 1
        tok = self.tok
        if self.at("if"):
            return self.if_statement(modifier)
        if self.at("for") or self.at("let"):
            name = tok.text
        elif tok.kind == "ident":
            name = tok.text
        elif tok.kind == "eof":
            raise self.error("expected a statement, found end of file")
        else:
            raise self.error(f"expected a statement (a module call, assignment or block), found {_describe(tok)}")
        self.pos += 1
        if not self.at("("):
            raise self.error(f"expected '(' after '{name}', found {_describe(self.tok)}")
        args = self.arguments()
        children = self.child_statements()
        return Instantiation(tok.line, tok.column, name, args, children, modifier)

    def if_statement(self, modifier: str) -> If:
        start = self.expect("if", "")
        self.expect("(", "after 'if'")
        condition = self.expression()
        self.expect(")", "after the condition of 'if'")
        then = self.child_statements()
        otherwise: tuple[Stmt, ...] = ()
        if self.at("else"):
            self.pos += 1
            otherwise = self.child_statements()
        if modifier in ("*", "%"):  # disabled or background: not part of the geometry
            return If(start.line, start.column, Literal(start.line, start.column, False), (), ())
        return If(start.line, start.column, condition, then, otherwise)

    def arguments(self) -> tuple[Argument, ...]:
        self.expect("(", "to open the arguments")
        args = []
        while not self.at(")"):
            tok = self.tok
            if tok.kind == "ident" and self.peek().kind == "op" and self.peek().text == "=":
                self.pos += 2
                args.append(Argument(tok.text, self.expression(), tok.line, tok.column))
            else:
                args.append(Argument(None, self.expression(), tok.line, tok.column))
            if not self.at(")"):
                self.expect(",", "between arguments")
        self.pos += 1
        return tuple(args)

    # -- expressions
    def expression(self) -> Expr:
        self.enter()
        tok = self.tok
        if self.at("let"):
            raise self.unsupported("'let' expression", tok)
        if self.at("function"):
            raise self.unsupported("function literal", tok)
        condition = self.binary(1)
        if self.at("?"):
            self.pos += 1
            then = self.expression()
            self.expect(":", "in the conditional expression 'a ? b : c'")
            otherwise = self.expression()
            condition = Ternary(tok.line, tok.column, condition, then, otherwise)
        self.leave()
        return condition

    def binary(self, min_precedence: int) -> Expr:
        left = self.unary()
        while self.tok.kind == "op" and _BINARY_PRECEDENCE.get(self.tok.text, 0) >= min_precedence:
            op = self.tok
            self.pos += 1
            right = self.binary(_BINARY_PRECEDENCE[op.text] + 1)
            left = Binary(op.line, op.column, op.text, left, right)
        return left

    def unary(self) -> Expr:
        tok = self.tok
        if tok.kind == "op" and tok.text in ("-", "+", "!"):
            self.enter()
            self.pos += 1
            operand = self.unary()
            self.leave()
            return Unary(tok.line, tok.column, tok.text, operand)
        return self.power()

    def power(self) -> Expr:
        base = self.postfix()
        if self.at("^"):
            op = self.tok
            self.pos += 1
            return Binary(op.line, op.column, "^", base, self.unary())
        return base

    def postfix(self) -> Expr:
        expr = self.primary()
        while True:
            tok = self.tok
            if self.at("("):
                expr = Call(expr.line, expr.column, expr, self.arguments())
            elif self.at("["):
                self.pos += 1
                index = self.expression()
                self.expect("]", "after the index")
                expr = Index(tok.line, tok.column, expr, index)
            elif self.at("."):
                self.pos += 1
                name = self.expect_ident("after '.'")
                expr = Member(tok.line, tok.column, expr, name.text)
            else:
                return expr

    def primary(self) -> Expr:
        tok = self.tok
        if tok.kind == "number" or tok.kind == "string":
            self.pos += 1
            return Literal(tok.line, tok.column, tok.value)
        if tok.kind == "keyword" and tok.text in ("true", "false", "undef"):
            self.pos += 1
            return Literal(tok.line, tok.column, {"true": True, "false": False, "undef": None}[tok.text])
        if tok.kind == "ident":
            self.pos += 1
            return Var(tok.line, tok.column, tok.text)
        if self.at("("):
            self.pos += 1
            inner = self.expression()
            self.expect(")", "to close '('")
            return inner
        if self.at("["):
            return self.vector()
        if tok.kind == "keyword" and tok.text in ("let", "function"):
            return self.expression()  # reports the unsupported construct
        if tok.kind == "eof":
            raise self.error("expected an expression, found end of file")
        raise self.error(f"expected an expression, found {_describe(tok)}")

    def vector(self) -> Expr:
        start = self.expect("[", "")
        self.enter()
        if self.at("for") or self.at("each") or self.at("if") or self.at("let"):
            raise self.unsupported(f"'{self.tok.text}' (a list comprehension)", self.tok)
        if self.at("]"):
            self.pos += 1
            self.leave()
            return Vector(start.line, start.column, ())
        first = self.expression()
        if self.at(":"):
            self.pos += 1
            second = self.expression()
            third = None
            if self.at(":"):
                self.pos += 1
                third = self.expression()
            self.expect("]", "to close the range")
            self.leave()
            if third is None:
                return Range(start.line, start.column, first, None, second)
            return Range(start.line, start.column, first, second, third)
        items = [first]
        while self.at(","):
            self.pos += 1
            if self.at("]"):
                break
            if self.at("for") or self.at("each") or self.at("if") or self.at("let"):
                raise self.unsupported(f"'{self.tok.text}' (a list comprehension)", self.tok)
            items.append(self.expression())
        self.expect("]", "to close the vector")
        self.leave()
        return Vector(start.line, start.column, tuple(items))


def _describe(token: Token) -> str:
    if token.kind == "eof":
        return "end of file"
    return f"'{token.text}'"


def parse_program(source: str, path: str | None = None) -> tuple[Stmt, ...]:
    """Parse OpenSCAD ``source`` into a tuple of statements.

    Raises
    ------
    ScadError
        On a syntax error, with ``line:column`` and what was expected.
    ScadUnsupportedError
        On a construct of the language the reader does not handle.
    """
    parser = _Parser(tokenize(source, path), path)
    try:
        return parser.program()
    except RecursionError:  # MAX_NESTING bounds the depth; this is a last resort
        raise parser.error("the program is nested too deeply to parse") from None


__all__ = [
    "MAX_NESTING",
    "Expr", "Literal", "Var", "Vector", "Range", "Unary", "Binary", "Ternary", "Argument", "Call",
    "Index", "Member",
    "Stmt", "Parameter", "Assignment", "ModuleDef", "FunctionDef", "Instantiation", "If",
    "parse_program",
]
