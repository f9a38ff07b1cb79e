"""An option given twice where only one value counts is refused (exit 2, one line), on every
verb, before any file is read or written: argparse alone would keep the last, silently."""

from __future__ import annotations

import argparse

import pytest

from robodyn.cli import main
from robodyn.cli.parser import StoreOnce
from robodyn.cli.commands import build_parser


def _verb_parsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def test_every_option_that_takes_a_value_is_stored_once_on_every_verb():
    verbs = _verb_parsers()
    assert {"simulate", "excite", "train", "evaluate", "predict", "export", "reproduce"} <= set(verbs)
    for verb, parser in verbs.items():
        valued = [a for a in parser._actions if a.option_strings and a.nargs != 0]
        assert valued, verb
        plain = [a.option_strings for a in valued if not isinstance(a, StoreOnce)]
        assert not plain, (verb, plain)


@pytest.mark.parametrize("argv,option", [
    (["train", "--model", "niim", "--data", "{d}/A.npz", "--data", "{d}/B.npz", "--out", "{d}/m.npz"], "--data"),
    (["train", "--model", "niim", "--data", "{d}/A.npz", "--dat", "{d}/B.npz", "--out", "{d}/m.npz"], "--data"),
    (["train", "--model", "niim", "--data", "{d}/A.npz", "--out", "{d}/m.npz", "--out", "{d}/n.npz"], "--out"),
    (["train", "--model", "niim", "--model", "iim", "--data", "{d}/A.npz", "--out", "{d}/m.npz"], "--model"),
    (["train", "--model", "niim", "--hidden", "3", "4", "--data", "{d}/A.npz", "--hidden", "2",
      "--out", "{d}/m.npz"], "--hidden"),
    (["simulate", "--preset", "paper-train", "--preset", "paper-test", "--out", "{d}/x.npz"], "--preset"),
    (["simulate", "--preset", "paper-train", "--seed", "1", "--seed=2", "--out", "{d}/x.npz"], "--seed"),
    (["evaluate", "--model", "{d}/m.npz", "--data", "{d}/A.npz", "--robot", "puma560", "--robot", "planar2"],
     "--robot"),
    (["predict", "--model", "{d}/m.npz", "--model", "{d}/n.npz", "--data", "{d}/A.npz", "--out", "{d}/p.csv"],
     "--model"),
    (["excite", "--robot", "planar2", "--period", "2", "--period", "3", "--out", "{d}/t.json"], "--period"),
    (["reproduce", "--out", "{d}/r", "--seeds", "1", "--seeds", "2"], "--seeds"),
])
def test_an_option_given_twice_is_refused_with_one_line_naming_it(capsys, tmp_path, argv, option):
    argv = [a.format(d=tmp_path) for a in argv]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("robodyn: error:"), err
    assert f"{option} is given twice" in err and f"fix: give {option} once" in err
    assert not list(tmp_path.iterdir()), "a file was written"


def test_a_flag_given_twice_means_the_flag_and_an_option_given_once_is_taken(capsys):
    parser = _verb_parsers()["evaluate"]
    args = parser.parse_args(["--model", "m.npz", "--data", "d.npz", "--closed-loop", "--closed-loop"])
    assert args.closed_loop is True and args.model == "m.npz" and args.data == "d.npz"
    # the check is per command: parsing again with the same parser starts afresh
    root = build_parser()
    for data in ("a.npz", "b.npz"):
        args = root.parse_args(["train", "--model", "iim", "--data", data, "--out", "m.npz"])
        assert (args.model, args.data, args.out) == ("iim", [data], "m.npz")  # train takes several runs
