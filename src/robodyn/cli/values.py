"""The value types of the command's options: whole numbers in a range and finite numbers,
each refused with a message naming the rule (argparse would name the function)."""

from __future__ import annotations

import argparse
import math

__all__ = ["add_switch", "integer", "number", "nonnegative_float", "positive_float", "MAX_EPOCHS", "MAX_SEEDS", "MAX_HIDDEN"]

#: Upper bounds of options that size the work (each refused above with a message naming it)
MAX_EPOCHS = 10**7
MAX_SEEDS = 1000
MAX_HIDDEN = 1000


def integer(minimum: int, maximum: int):
    """A whole number from ``minimum`` to ``maximum``, with a message naming the range."""
    def parse(text: str) -> int:
        # Non-numbers get the same message: argparse would otherwise name this function.
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if not minimum <= value <= maximum:
            raise argparse.ArgumentTypeError(f"must be an integer from {minimum} to {maximum}, got {text[:30]!r}")
        return value

    parse.__name__ = "integer"
    return parse


def number(*, positive: bool):
    """A finite number > 0 (``positive``) or >= 0, with a message naming the rule."""
    rule = "a positive number" if positive else "a non-negative number"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
            raise argparse.ArgumentTypeError(f"must be {rule}, got {text[:30]!r}")
        return value

    parse.__name__ = "number"
    return parse


nonnegative_float = number(positive=False)
positive_float = number(positive=True)


def add_switch(parser, name: str, on_help: str, off_help: str) -> None:
    """``--NAME`` and ``--no-NAME``, one excluding the other, into ``dest`` NAME (dashes as
    underscores): True, False, or None when neither is given (the kind's or the recipe's default)."""
    dest = name.replace("-", "_")
    group = parser.add_mutually_exclusive_group()
    group.add_argument(f"--{name}", dest=dest, action="store_const", const=True, default=None, help=on_help)
    group.add_argument(f"--no-{name}", dest=dest, action="store_const", const=False, help=off_help)
