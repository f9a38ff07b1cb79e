"""Every option of every verb says what it does, its unit and its default (issue 21 item 5)."""

from __future__ import annotations

import argparse
import re

import pytest

from robodyn.cli import main
from robodyn.cli.commands import build_parser

#: A unit, or a word saying the number is a count or a ratio (no unit).
_UNIT = re.compile(r"(\b(s|ms|rad|rad/s|rad/s\^2|deg|degrees|Hz|N m|kg m\^2|m)\b|%|\b(count|number of|fraction|share|"
                   r"ratio|seed|index|indices)\b)")
_NUMERIC = ("integer", "number", "int", "float")


def _options():
    parser = build_parser()
    verbs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for verb, sub in verbs.choices.items():
        for action in sub._actions:
            if not isinstance(action, argparse._HelpAction):
                yield verb, action


OPTIONS = list(_options())


@pytest.mark.parametrize("verb, action", OPTIONS, ids=[f"{v} {(a.option_strings or [a.dest])[0]}" for v, a in OPTIONS])
def test_every_option_says_what_it_does_its_unit_and_default(verb, action):
    text = " ".join((action.help or "").split())
    assert len(text) >= 10, f"{verb} {action.option_strings}: no help"
    if getattr(action.type, "__name__", None) in _NUMERIC:
        assert _UNIT.search(text), f"{verb} {action.option_strings}: a number without its unit: {text!r}"
    flag = isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction))
    if action.default is not None and not flag and not action.required:
        assert "default" in text, f"{verb} {action.option_strings}: its default {action.default!r} is not said"


def test_the_top_help_is_for_users(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "``" not in out and ":func:" not in out and "parser" not in out
    assert "robot" in out


def test_train_robot_has_no_default_to_claim(capsys):
    assert main(["train", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    robot = out[out.rindex("--robot ROBOT"):][:300]  # its help, not the usage line
    assert "(default)" not in robot and "no default" in robot


@pytest.mark.parametrize("spec, hint", [("arm.udrf", "arm.urdf"), ("arm", "arm.urdf"), ("amr.urdf", "arm.urdf")])
def test_a_robot_file_typo_names_the_file_and_the_closest(tmp_path, monkeypatch, capsys, spec, hint):
    import robodyn as rd
    from robodyn.robots.urdf import to_urdf

    (tmp_path / "arm.urdf").write_text(to_urdf(rd.robots.puma560()))
    monkeypatch.chdir(tmp_path)
    code = main(["excite", "--robot", spec, "--out", "t.json"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "does not exist" in err and hint in err and "unknown robot" not in err, err
