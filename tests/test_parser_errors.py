"""Every way a formula text can be malformed: the message, the 1-based column, the caret."""

from __future__ import annotations

import pytest

from tlkit import And, Or, ParseError, TlkitError, parse, to_text
from tlkit.parser import MAX_DEPTH


def error_of(text: str) -> ParseError:
    with pytest.raises(ParseError) as caught:
        parse(text)
    return caught.value


@pytest.mark.parametrize(
    ("text", "reason", "column"),
    [
        ("", "expected a formula, found an empty text", 1),
        ("   ", "expected a formula, found an empty text", 1),
        ("a &", "expected a formula, found the end of the formula", 4),
        ("a & & b", "expected a formula, found '&'", 5),
        ("a U", "expected a formula, found the end of the formula", 4),
        ("F", "expected a formula, found the end of the formula", 2),
        ("!", "expected a formula, found the end of the formula", 2),
        ("U a", "expected a formula, found 'U'", 1),
        ("-> a", "expected a formula, found '->'", 1),
        ("()", "expected a formula, found ')'", 2),
        ("(a & b", "expected ')' to close the '(' at column 1, found the end of the formula", 7),
        ("((a) | (b)", "expected ')' to close the '(' at column 1, found the end of the formula", 11),
        ("F (a U b", "expected ')' to close the '(' at column 3, found the end of the formula", 9),
        ("a & b)", "unbalanced ')'", 6),
        ("(a))", "unbalanced ')'", 4),
        (")", "expected a formula, found ')'", 1),
        ("a b", "expected a binary operator or the end of the formula, found 'b'", 3),
        ("a $ b", "unexpected character '$'", 3),
        ("a ∧ b", "unexpected character '∧'", 3),
        ("a # comment", "unexpected character '#'", 3),
        ("X [!] a", "unexpected character '['", 3),
        ('a & "Goal', "unterminated quoted name", 5),
        ('"', "unterminated quoted name", 1),
        ('"a\nb"', "a quoted name cannot contain a line break", 1),
        ('"a\rb"', "a quoted name cannot contain a line break", 1),
        ('""', "empty quoted name", 1),
        ("x == 3", "comparison '==' is not supported; use <=, <, >= or >", 3),
        ("x = 3", "comparison '=' is not supported; use <=, <, >= or >", 3),
        ("x != 3", "comparison '!=' is not supported; use <=, <, >= or >", 3),
        ("x <=", "expected a number after the comparison, found the end of the formula", 5),
        ("x <= y", "expected a number after the comparison, found 'y'", 6),
        ("x <= -", "expected a number after the comparison, found the end of the formula", 7),
        ("x + y", "expected a comparison (<=, <, >=, >), found the end of the formula", 6),
        ("x + <= 3", "expected a signal name, found '<='", 5),
        ("x +", "expected a signal name, found the end of the formula", 4),
        ("2 x <= 1", "expected '*' and a signal name after the coefficient, found 'x'", 3),
        ("x + 1 <= 3", "expected '*' and a signal name after the coefficient, found '<='", 7),
        ("2 <= x", "expected '*' and a signal name after the coefficient, found '<='", 3),
        ("x <= 1e999", "number 1e999 is too large", 6),
        ("1e999*x <= 1", "number 1e999 is too large", 1),
        ("G <= 3", "keyword 'G' cannot name a signal; quote it: \"G\"", 1),
        ("x + F <= 1", "keyword 'F' cannot name a signal; quote it: \"F\"", 5),
        ("2*U > 1", "keyword 'U' cannot name a signal; quote it: \"U\"", 3),
        ("true <= 2", "keyword 'true' cannot name a signal; quote it: \"true\"", 1),
        ('"x" + false < 0', "keyword 'false' cannot name a signal; quote it: \"false\"", 7),
    ],
)
def test_error_message_and_column(text, reason, column):
    error = error_of(text)
    assert error.reason == reason
    assert error.column == column and error.position == column - 1
    assert error.text == text


@pytest.mark.parametrize("text", ["a & & b", "(a & b", "x == 3", 'a & "Goal', "a\t&\t&", "F\n(a U"])
def test_message_is_reason_then_excerpt_then_caret_under_the_column(text):
    error = error_of(text)
    first, excerpt, caret = str(error).split("\n")
    assert first == f"{error.reason} at column {error.column}"
    assert excerpt == "  " + text.replace("\t", " ").replace("\n", " ")
    assert caret == " " * (error.column + 1) + "^"


def test_caret_points_at_the_offending_character():
    error = error_of("F(a & b) U (c | $)")
    _, excerpt, caret = str(error).split("\n")
    assert excerpt[caret.index("^")] == "$"


def test_parse_error_is_part_of_the_tlkit_error_tree():
    error = error_of("a &")
    assert isinstance(error, TlkitError) and isinstance(error, ValueError)


def test_parse_takes_only_text():
    with pytest.raises(TypeError, match="parse takes a string, found bytes"):
        parse(b"a")  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------
# Nesting: a bounded depth instead of a RecursionError


@pytest.mark.parametrize(
    ("build", "column_of"),
    [
        (lambda n: "(" * n + "a" + ")" * n, lambda n: n),  # the (n)th '('
        (lambda n: "!" * n + "a", lambda n: n),
        (lambda n: "X " * n + "a", lambda n: 2 * n - 1),
        (lambda n: " U ".join(["a"] * (n + 1)), lambda n: 4 * n - 1),  # right-nested chain
        (lambda n: " -> ".join(["a"] * (n + 1)), lambda n: 5 * n - 2),
        (lambda n: "a | " * (n - 1) + "!" * (n - 1) + "a", lambda n: 5 * n - 5),  # a chain is one of the levels
    ],
)
def test_nesting_up_to_the_limit_parses_and_one_more_level_is_a_parse_error(build, column_of):
    deepest = parse(build(MAX_DEPTH))
    assert parse(to_text(deepest)) == deepest  # and it prints, compares and hashes
    assert hash(deepest) == hash(parse(build(MAX_DEPTH)))
    error = error_of(build(MAX_DEPTH + 1))
    assert error.reason == f"formula nested deeper than {MAX_DEPTH} levels"
    assert error.column == column_of(MAX_DEPTH + 1)


@pytest.mark.parametrize("operator", ["&", "|"])
def test_a_flat_chain_is_one_level_however_long(operator):
    """SYNTCOMP's LTLf benchmarks hold conjunctions of hundreds of clauses; 10,000 operands
    parse, print, compare and hash without recursing per operand."""
    text = f" {operator} ".join(f"(c{i} | !d{i})" if operator == "&" else f"c{i} & X d{i}" for i in range(10_000))
    chain = parse(text)
    assert len(chain.operands) == 10_000 and isinstance(chain, And if operator == "&" else Or)
    assert to_text(chain) == text and parse(to_text(chain)) == chain and hash(parse(text)) == hash(chain)
    atoms = f" {operator} ".join(f"c{i}" for i in range(10_000))
    # the parenthesis and the chain are two of the 200 levels
    assert parse("!" * (MAX_DEPTH - 2) + f"({atoms})").arg.arg == parse("!" * (MAX_DEPTH - 4) + f"({atoms})")
    assert error_of("!" * MAX_DEPTH + f"({atoms})").reason == f"formula nested deeper than {MAX_DEPTH} levels"


@pytest.mark.parametrize("text", ["(" * 5000 + "a", "!" * 5000 + "a", "a -> " * 5000 + "a", "a & (" * 5000 + "a",
                                  "[" * 5000, '"' * 5001])
def test_huge_inputs_fail_cleanly(text):
    error_of(text)
