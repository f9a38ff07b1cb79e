"""One default per setting, defined once (robodyn.defaults): the kinds' signatures and the
command line read it there; the paper's networks keep the paper's discretisation."""

from __future__ import annotations

import inspect

import pytest

from robodyn import defaults
from robodyn.cli.commands import build_parser
from robodyn.cli.train import _make_model
from robodyn.models import CLI_NAMES, MODEL_KINDS


def signature_default(cls, name):
    return inspect.signature(cls.__init__).parameters[name].default


@pytest.mark.parametrize("kind", sorted(MODEL_KINDS))
def test_each_kinds_discretisation_default_is_the_one_defined(kind):
    expected = "paper" if kind in ("NIIM", "IIM") else "zoh"  # Table 2 is made with "paper"
    assert defaults.discretisation_default(kind) == expected
    cls = MODEL_KINDS[kind]
    if kind == "Hybrid":  # its signals are its rigid-body part's
        assert cls(robot="planar2").discretisation == expected
        return
    assert signature_default(cls, "discretisation") == expected


@pytest.mark.parametrize("name", sorted(CLI_NAMES))
def test_train_without_options_builds_the_kinds_own_defaults(name):
    """The command line states no default of its own: what it leaves out, the kind decides."""
    extra = ["--robot", "planar2"] if name in ("rigid-body", "hybrid") else []
    args = build_parser().parse_args(["train", "--model", name, "--data", "d.npz", "--out", "m.npz", *extra])
    model = _make_model(args)
    cls = MODEL_KINDS[CLI_NAMES[name]]
    parts = [(model, cls)]
    if name == "hybrid":  # its rigid-body part is built as the rigid-body kind is
        parts.append((model.rigid_body, type(model.rigid_body)))
    for part, kind in parts:
        for key, value in part.get_params(deep=False).items():
            if key in ("robot", "n_jobs", "viscous", "coulomb", "rigid_body"):  # given by the command line on purpose
                continue
            assert value == signature_default(kind, key), key


def test_the_help_states_the_defaults_from_their_one_definition(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert defaults.discretisation_help() in text
    assert f"default {defaults.PAPER_EPOCHS}, the paper's" in text and f"{defaults.STRUCTURED_EPOCHS} for" in text
    assert (f"(default {defaults.LOG_RECIPE['weighting']} for a measured log, {defaults.RIGID_BODY_WEIGHTING} "
            "for robodyn's own datasets)") in text
    assert (f"default {defaults.LOG_RECIPE['coulomb_column']} for a measured log, "
            f"{defaults.RIGID_BODY_COULOMB_COLUMN} for robodyn's own datasets") in text
