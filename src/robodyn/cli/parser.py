"""The command line's argument parser: one-line errors, and no option silently given twice.

argparse keeps the last value of an option given more than once (``--data A --data B``
reads B alone, silently). Here every option that takes a value is stored once: a second
occurrence, under its own name or an abbreviation, ends the command with exit status 2 and
one line naming the option and both values. Flags (``--friction``) mean the same however
often they are given, and are left alone.
"""

from __future__ import annotations

import argparse

__all__ = ["DESCRIPTION", "EXIT_USAGE", "Parser", "StoreOnce", "joint_list"]

EXIT_USAGE = 2
#: What ``robodyn --help`` says robodyn is (for users: no markup).
DESCRIPTION = ("Identify a robot manipulator's dynamic model from joint positions and torques: simulate a robot, "
               "optimise an excitation, train a model (the paper's NIIM/IIM networks, rigid-body least squares, "
               "physically structured networks), evaluate it beside the naive and true-model floors, predict, "
               "export a URDF, or reproduce the paper (Mozaryn & Kurek, ICANN 2005). 'robodyn VERB --help' "
               "describes each verb.")


def _shown(value) -> str:
    """A parsed value as the user typed it (lists of nargs="+" options joined by spaces)."""
    if isinstance(value, (list, tuple)):
        return " ".join(map(str, value))
    return str(value)


class StoreOnce(argparse._StoreAction):
    """argparse's ``store`` that refuses a second occurrence of its option in one command."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = getattr(parser, "_given_once", None)
        if given is not None:
            if self in given:
                name = "/".join(self.option_strings) or self.dest
                parser.exit(EXIT_USAGE,
                            f"robodyn: error: {name} is given twice ({_shown(getattr(namespace, self.dest))!r} "
                            f"and {_shown(values)!r}) but only one value is used; fix: give {name} once\n")
            given.add(self)
        super().__call__(parser, namespace, values, option_string)


class Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and one line, like the rest of the CLI, and stores
    each option that takes a value at most once per command (:class:`StoreOnce`)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # the default action ("store", or none named) of this parser and its argument groups
        self.register("action", None, StoreOnce)
        self.register("action", "store", StoreOnce)

    def parse_known_args(self, args=None, namespace=None):
        self._given_once: set[argparse.Action] = set()
        try:
            return super().parse_known_args(args, namespace)
        finally:
            self._given_once = None

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"robodyn: error: {message}; fix: see '{self.prog} --help'\n")


def joint_list(text: str) -> list[str]:
    """``--joints a,b,c``: the names, or argparse's one-line refusal of an empty one."""
    names = [part.strip() for part in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(f"must be joint names separated by commas, got {text[:60]!r}")
    return names
