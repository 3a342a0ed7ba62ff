"""Text to :mod:`tlkit.formula` nodes: a tokenizer and a precedence-climbing parser.

The grammar and the precedence table are in :mod:`tlkit.syntax`. Every malformed input
raises :class:`~tlkit.errors.ParseError` with the 1-based column and a caret excerpt; no
other exception escapes :func:`parse` for any string.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tlkit.errors import ParseError
from tlkit.formula import CHAINS, COMPARISONS, FALSE, NOT_UTF8, SURROGATE, TRUE, Formula, Predicate, Prop
from tlkit.syntax import ALIASES, BINARY_OPERATORS, KEYWORDS, TOKEN, UNARY_OPERATORS

__all__ = ["parse"]

#: Most operators on one root-to-atom path of a parsed formula, and most parentheses,
#: prefix operators and right operands open at once. Formulas are nested dataclasses, so
#: equality, hashing, ``repr`` and the printers recurse: 200 levels stay well inside
#: Python's recursion limit even when the caller is itself deep in a stack. A chain of
#: ``&`` or ``|`` (``a & b & c``) is one node and one level, however many operands it
#: has; the other binary operators nest one level per operator (``a -> b -> c`` is two).
MAX_DEPTH = 200


#: Tokens that make the name before them a signal of a predicate.
_PREDICATE_OPERATORS = ("*", *COMPARISONS, "==", "!=", "=")


@dataclass(frozen=True, slots=True)
class _Token:
    kind: str  # "number", "name", "quoted", "op", "end"
    text: str
    position: int


def _tokenize(text: str) -> list[_Token]:
    tokens: list[_Token] = []
    position = 0
    while position < len(text):
        match = TOKEN.match(text, position)
        if match is None:
            char = text[position]
            if char == '"':
                closing = text.find('"', position + 1)
                if closing != -1 and ("\n" in text[position:closing] or "\r" in text[position:closing]):
                    raise ParseError("a quoted name cannot contain a line break", text, position)
                raise ParseError("unterminated quoted name", text, position)
            raise ParseError(f"unexpected character {char!r}", text, position)
        kind = match.lastgroup
        assert kind is not None  # every alternative of TOKEN is a named group
        value = match.group()
        if kind == "name" and value in ("X", "F", "G", "U", "R", "T", "WX", "true", "false"):
            kind = "op" if value not in ("true", "false") else "name"
        elif kind == "symbol":
            kind = "op"
            value = ALIASES.get(value, value)
        end = match.end()
        if value == "X" and text.startswith("[!]", end):  # Spot's strong next is TLTL's X
            end += 3
        if kind != "space":
            tokens.append(_Token(kind, value, position))
        position = end
    tokens.append(_Token("end", "", len(text)))
    return tokens


def _describe(token: _Token) -> str:
    if token.kind == "end":
        return "the end of the formula"
    return f"{token.text!r}"


class _Parser:
    """Precedence climbing; every method returns ``(formula, depth)``, depth counting operators.

    ``nesting`` counts the open parentheses, prefix operators and right-hand operands the
    recursion is inside, so that the Python stack stays bounded too.
    """

    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = _tokenize(text)
        self.index = 0
        self.nesting = 0

    @property
    def token(self) -> _Token:
        return self.tokens[self.index]

    def advance(self) -> _Token:
        token = self.tokens[self.index]
        self.index += 1
        return token

    def fail(self, expected: str, token: _Token | None = None) -> ParseError:
        token = token or self.token
        return ParseError(f"expected {expected}, found {_describe(token)}", self.text, token.position)

    def too_deep(self, token: _Token) -> ParseError:
        # one line: an excerpt of hundreds of parentheses shows nothing
        return ParseError(f"formula nested deeper than {MAX_DEPTH} levels", self.text, token.position, excerpt=False)

    def keyword_as_name(self, token: _Token) -> ParseError:
        return ParseError(f'keyword {token.text!r} cannot name a signal; quote it: "{token.text}"', self.text,
                          token.position)

    def named_like_a_signal(self, token: _Token) -> bool:
        """Whether the current token, a keyword, stands where a signal name would (``G <= 3``)."""
        if token.kind == "end" or token.text not in KEYWORDS:
            return False
        after = self.tokens[self.index + 1]
        return after.kind == "op" and after.text in _PREDICATE_OPERATORS

    def enter(self, token: _Token) -> None:
        self.nesting += 1
        if self.nesting > MAX_DEPTH:
            raise self.too_deep(token)

    def parse(self) -> Formula:
        if self.token.kind == "end":
            raise ParseError("expected a formula, found an empty text", self.text, 0)
        formula, _ = self.binary(1)
        if self.token.kind != "end":
            if self.token.text == ")":
                raise ParseError("unbalanced ')'", self.text, self.token.position)
            raise self.fail("a binary operator or the end of the formula")
        return formula

    def binary(self, min_level: int) -> tuple[Formula, int]:
        left, depth = self.unary()
        while self.token.kind == "op" and self.token.text in BINARY_OPERATORS:
            node, level, right_assoc = BINARY_OPERATORS[self.token.text]
            if level < min_level:
                break
            operator = self.advance()
            if node in CHAINS:  # a & b & c: one node, its operands parsed in a loop, not nested
                operands, depth = self.chain(operator, left, depth, level)
                left = node(*operands)
                continue
            self.enter(operator)
            right, right_depth = self.binary(level if right_assoc else level + 1)
            self.nesting -= 1
            left, depth = node(left, right), 1 + max(depth, right_depth)
            if depth > MAX_DEPTH:
                raise self.too_deep(operator)
        return left, depth

    def chain(self, operator: _Token, first: Formula, first_depth: int, level: int) -> tuple[list[Formula], int]:
        """The operands of a chain of ``operator`` after ``first`` (its operator just read).

        The chain is one level however long: its depth is one more than its deepest operand.
        """
        operands, deepest = [first], first_depth
        while True:
            self.enter(operator)
            operand, operand_depth = self.binary(level + 1)
            self.nesting -= 1
            operands.append(operand)
            deepest = max(deepest, operand_depth)
            if deepest + 1 > MAX_DEPTH:
                raise self.too_deep(operator)
            if not (self.token.kind == "op" and self.token.text == operator.text):
                return operands, deepest + 1
            operator = self.advance()

    def unary(self) -> tuple[Formula, int]:
        token = self.token
        if not (token.kind == "op" and token.text in UNARY_OPERATORS):
            return self.primary()
        if self.named_like_a_signal(token):
            raise self.keyword_as_name(token)
        self.advance()
        self.enter(token)
        arg, depth = self.unary()
        self.nesting -= 1
        if depth + 1 > MAX_DEPTH:
            raise self.too_deep(token)
        return UNARY_OPERATORS[token.text](arg), depth + 1

    def primary(self) -> tuple[Formula, int]:
        token = self.token
        if token.kind == "op" and token.text == "(":
            self.advance()
            self.enter(token)
            inner = self.binary(1)
            self.nesting -= 1
            if self.token.text != ")" or self.token.kind != "op":
                raise self.fail(f"')' to close the '(' at column {token.position + 1}")
            self.advance()
            return inner
        if self.named_like_a_signal(token):
            raise self.keyword_as_name(token)
        if token.kind == "name" and token.text in ("true", "false"):
            self.advance()
            return (TRUE if token.text == "true" else FALSE), 0
        if token.kind == "number" and self.tokens[self.index + 1].text not in ("*", *COMPARISONS):
            if token.text in ("0", "1"):
                self.advance()
                return (TRUE if token.text == "1" else FALSE), 0
        if token.kind in ("name", "quoted", "number") or (token.kind == "op" and token.text == "-"):
            return self.atom(), 0
        raise self.fail("a formula")

    def atom(self) -> Formula:
        start = self.token
        if start.kind in ("name", "quoted") and not self._continues_predicate(self.tokens[self.index + 1]):
            self.advance()
            return Prop(self._name(start))
        terms = self.linear_terms()
        op = self.token
        if op.kind != "op" or op.text not in COMPARISONS:
            if op.text in ("==", "!=", "="):
                raise ParseError(f"comparison {op.text!r} is not supported; use <=, <, >= or >", self.text, op.position)
            raise self.fail("a comparison (<=, <, >=, >)")
        self.advance()
        bound = self.signed_number("a number after the comparison")
        return Predicate(tuple(terms), op.text, bound)

    @staticmethod
    def _continues_predicate(token: _Token) -> bool:
        return token.kind == "op" and token.text in ("+", "-", *_PREDICATE_OPERATORS)

    def _name(self, token: _Token) -> str:
        if token.kind == "quoted":
            name = token.text[1:-1]
            if not name:
                raise ParseError("empty quoted name", self.text, token.position)
            return name
        return token.text

    def linear_terms(self) -> list[tuple[float, str]]:
        terms = [self.term(sign=1.0)]
        while self.token.kind == "op" and self.token.text in ("+", "-"):
            sign = 1.0 if self.advance().text == "+" else -1.0
            terms.append(self.term(sign))
        return terms

    def term(self, sign: float) -> tuple[float, str]:
        if self.token.kind == "op" and self.token.text == "-":
            self.advance()
            sign = -sign
        coef = 1.0
        if self.token.kind == "number":
            coef = self.number(self.advance())
            if not (self.token.kind == "op" and self.token.text == "*"):
                raise self.fail("'*' and a signal name after the coefficient")
            self.advance()
        token = self.token
        if token.kind != "quoted" and token.text in KEYWORDS:
            raise self.keyword_as_name(token)
        if token.kind not in ("name", "quoted"):
            raise self.fail("a signal name")
        self.advance()
        return sign * coef, self._name(token)

    def signed_number(self, expected: str) -> float:
        sign = 1.0
        if self.token.kind == "op" and self.token.text in ("-", "+"):
            sign = -1.0 if self.advance().text == "-" else 1.0
        if self.token.kind != "number":
            raise self.fail(expected)
        return sign * self.number(self.advance())

    def number(self, token: _Token) -> float:
        value = float(token.text)
        if not math.isfinite(value):
            raise ParseError(f"number {token.text} is too large", self.text, token.position)
        return value


def parse(text: str) -> Formula:
    """Parse a TLTL formula.

    Args:
        text: the formula, e.g. ``"F a & (!b U c) & F(x <= 3)"``.

    Returns:
        The formula's immutable syntax tree.

    Raises:
        ParseError: the text does not follow the grammar (with column and caret excerpt).

    Example:
        >>> from tlkit import parse
        >>> parse("F goal & G(speed <= 2)")
        And(Eventually(arg=Prop(name='goal')), Always(arg=Predicate(terms=((1.0, 'speed'),), op='<=', bound=2.0)))
    """
    if not isinstance(text, str):
        raise TypeError(f"parse takes a string, found {type(text).__name__}")
    undecoded = SURROGATE.search(text)
    if undecoded is not None:
        byte = ord(undecoded.group()) - 0xDC00
        shown = f"byte 0x{byte:02x}" if 0 <= byte < 0x100 else "a character"
        raise ParseError(f"{shown} is not UTF-8 text{NOT_UTF8}", text, undecoded.start(), excerpt=False)
    return _Parser(text).parse()
