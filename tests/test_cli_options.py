"""Every numeric option of every subcommand is range-checked by its argparse type.

The subcommands are enumerated from the command line itself (``tlkit.cli.COMMANDS``), so a
new option is covered as soon as it exists: it must use a type from
``tlkit.commands.arguments`` (not ``int`` or ``float``, which take NaN, infinities and any
sign), and NaN, infinities, negatives, zero and huge values must each give exit code 2 and
one stderr line naming the option, before any work starts.
"""

from __future__ import annotations

import argparse
import math

import pytest

from tlkit.cli import COMMANDS, build_parser, main
from tlkit.commands import arguments

BAD = ("nan", "inf", "-inf", "-1", "0", "1e999", "9" * 30)


def _options(command: str) -> list[argparse.Action]:
    parser = build_parser(command)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return [a for a in sub.choices[command]._actions if a.option_strings]


def _numeric(action: argparse.Action) -> bool:
    return isinstance(action.type, arguments.IntRange | arguments.FloatRange) or action.type is arguments.byte_size


NUMERIC = [(command, action) for command in COMMANDS for action in _options(command) if _numeric(action)]


def _valid(action: argparse.Action, text: str) -> bool:
    try:
        action.type(text)
    except argparse.ArgumentTypeError:
        return False
    return True


def test_the_enumeration_finds_the_options_it_should():
    names = {(command, action.option_strings[-1]) for command, action in NUMERIC}
    assert {("compile", "--timeout"), ("compile", "--max-states"), ("render", "--timeout"),
            ("robustness", "--rho-max"), ("train", "--memory-budget"), ("train", "--episodes"),
            ("verify", "--epsilon"), ("verify", "--seed"), ("verify", "--indifference"),
            ("demo", "--verify-episodes")} <= names


@pytest.mark.parametrize("command", list(COMMANDS))
def test_no_option_takes_a_bare_int_or_float(command):
    for action in _options(command):
        assert action.type not in (int, float), (command, action.option_strings)
        numeric_default = isinstance(action.default, int | float) and not isinstance(action.default, bool)
        assert action.type is not None or not numeric_default, (command, action.option_strings)


@pytest.mark.parametrize(("command", "action"), NUMERIC, ids=[f"{c} {a.option_strings[-1]}" for c, a in NUMERIC])
def test_bad_numbers_exit_2_with_one_line_naming_the_option(capsys, command, action):
    option = action.option_strings[-1]
    refused = [value for value in BAD if not _valid(action, value)]
    # 0 is a seed, the first trace (tlkit replay --trace, numbered as traces.csv numbers them) and no step cost
    # (tlkit train --step-cost); 10^30 is a finite scale (--rho-max); nothing takes NaN, an infinity or a negative
    takes_0 = ("--seed", "--trace", "--step-cost")
    assert set(refused) >= {"nan", "inf", "-inf", "-1", "1e999"} and ("0" in refused) == (option not in takes_0)
    assert "9" * 30 in refused or action.type is arguments.positive_float
    for value in refused:
        with pytest.raises(SystemExit) as exit_:
            main([command, f"{option}={value}"])
        err = capsys.readouterr().err
        assert exit_.value.code == 2, (option, value)
        assert err.count("\n") == 1 and err.startswith(f"tlkit {command}: error: argument {option}: expected "), err
        assert f"found {value!r}" in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("kind", "text", "value"),
    [(arguments.positive_int, "1_000", 1000), (arguments.positive_int, " 7 ", 7),
     (arguments.non_negative_int, "0", 0), (arguments.positive_float, "1e-300", 1e-300),
     (arguments.seconds, "0.5", 0.5), (arguments.seconds, "604800", 604800.0),
     (arguments.probability, "0.999", 0.999), (arguments.half_width, "0.25", 0.25),
     (arguments.byte_size, "4096", 4096), (arguments.byte_size, "512MB", 512 * 10**6),
     (arguments.byte_size, "1.5 GiB", 3 << 29), (arguments.byte_size, "2kib", 2048)],
)
def test_good_values_pass_as_numbers(kind, text, value):
    assert kind(text) == value and type(kind(text)) is type(value)


@pytest.mark.parametrize(
    ("kind", "text", "message"),
    [(arguments.positive_int, "0", "expected a positive integer, found '0'"),
     (arguments.positive_int, "2.5", "expected a positive integer, found '2.5'"),
     (arguments.positive_int, str(10**13), "expected a positive integer of at most 1,000,000,000,000"),
     (arguments.positive_float, "nan", "expected a finite number > 0, found 'nan'"),
     (arguments.seconds, "1e9", "expected a number of seconds > 0 and at most 604800, found '1e9'"),
     (arguments.probability, "1", "expected a probability strictly between 0 and 1, found '1'"),
     (arguments.half_width, "0.5", "expected a half-width strictly between 0 and 0.5"),
     (arguments.byte_size, "0", "from 1 byte to 1 PiB, found '0'"),
     (arguments.byte_size, "2 parsecs", "expected a size in bytes such as 4096, 512MB or 2GiB, found '2 parsecs'"),
     (arguments.byte_size, "2000TiB", "from 1 byte to 1 PiB")],
)
def test_refusals_say_what_was_expected_and_found(kind, text, message):
    with pytest.raises(argparse.ArgumentTypeError, match=message.replace("(", r"\(").replace(")", r"\)")):
        kind(text)


def test_the_maximum_count_fits_int64_arithmetic():
    assert arguments.MAX_COUNT * 10**6 < 2**63 and math.isfinite(arguments.seconds.high)


@pytest.mark.parametrize(("text", "pair"), [
    ("learning.semi.alpha=0.2", ("learning.semi.alpha", 0.2)),
    (" learning.crm = true", ("learning.crm", True)),
    ('reward.mode="sparse"', ("reward.mode", "sparse")),
    ("learning.epsilon={start = 0.5, decay_episodes = 200}", ("learning.epsilon", {"start": 0.5, "decay_episodes": 200})),
    ("grid.obstacles.d=[[0, 2], [1, 2]]", ("grid.obstacles.d", [[0, 2], [1, 2]])),
    ("name=a=b", None),  # a value is TOML: a bare a=b is not one
])
def test_a_setting_is_a_dotted_key_and_a_toml_value(text, pair):
    if pair is None:
        with pytest.raises(argparse.ArgumentTypeError, match="expected a TOML value after name="):
            arguments.setting(text)
    else:
        assert arguments.setting(text) == pair
