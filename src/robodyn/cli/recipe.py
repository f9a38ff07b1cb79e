"""The real-log recipe on the command line: ``train``'s rigid-body settings for a measured log.

``robodyn train --model rigid-body --robot URDF --data LOG --columns MAP`` with nothing else
fits a measured log with :data:`robodyn.defaults.LOG_RECIPE` (filter, Coulomb column,
weighting, offset, effort delay, source of γ, velocity check, stick–slip prediction); every
option given on the command line wins over the recipe, and a note names what the recipe
chose, with the option that changes each. robodyn's own dataset files
(``.npz``, or a CSV in robodyn's layout) are not logs: their defaults stay the estimator's own.
"""

from __future__ import annotations

import sys

from .. import defaults
from .data import is_log

__all__ = ["apply_log_recipe", "log_recipe", "recipe_note"]

#: recipe setting -> (the attribute of the parsed arguments, the flag a user writes to undo it)
_UNDO = {"filter": ("filter", "--filter none"), "coulomb_column": ("coulomb_column", "--coulomb-column sign"),
         "weighting": ("weighting", "--weighting ols"), "offset": ("offset", "--no-offset"),
         "effort_delay": ("effort_delay", "--effort-delay none"),
         "acceleration": ("acceleration", "--acceleration position"), "velocity": ("velocity", "--velocity measured"),
         "stick_slip": ("stick_slip", "--no-stick-slip")}


def log_recipe(args, is_log: bool) -> tuple[dict, str | None]:
    """The recipe's settings for the options ``args`` leaves unset, and the note that names them.

    Parameters
    ----------
    args : argparse.Namespace
        ``train``'s parsed options (rigid-body or hybrid).
    is_log : bool
        Whether ``--data`` is a measured log (read through the log readers).

    Returns
    -------
    settings : dict
        Estimator keyword arguments (``filter`` as its text, parsed by the caller).
    note : str or None
        One line for the user, or None when the recipe set nothing.
    """
    if not is_log:
        return {}, None
    chosen = {}
    for name, value in defaults.LOG_RECIPE.items():
        attribute, _ = _UNDO[name]
        if getattr(args, attribute, None) is not None:
            continue
        if name in ("offset", "effort_delay", "acceleration", "velocity", "stick_slip") and args.model != "rigid-body":
            continue  # the hybrid model's residual network takes what an offset would; its γ reads efforts undelayed
        if name == "coulomb_column" and getattr(args, "no_friction", False):
            continue  # no friction columns to shape
        chosen[name] = value
    if not chosen:
        return {}, None
    said = ", ".join(_described(name, value) for name, value in chosen.items())
    undo = ", ".join(_UNDO[name][1] for name in chosen)
    return chosen, (f"robodyn: note: {str(args.data)[:80]} is a measured log: the real-log recipe sets {said} "
                    f"(docs/real_robots.md); to change one: {undo}")


def _described(name: str, value) -> str:
    if name == "filter":
        return f"--filter {value} (cut-off min(10 Hz, 0.4 x Nyquist))"
    if name in ("offset", "stick_slip"):
        return "--" + name.replace("_", "-")
    return f"--{name.replace('_', '-')} {value}"


def apply_log_recipe(args, given: dict, extra: dict) -> tuple[dict, dict]:
    """``given`` (the estimator options set on the command line) and ``extra`` (the filter)
    with the recipe's settings for what they leave unset, when ``--data`` is a measured log
    (:func:`recipe_note` names them once the fit has succeeded)."""
    recipe, note = log_recipe(args, is_log(args.data, args))
    if "filter" in recipe:
        from ..signals.filtering import FilterSettings  # deferred: numpy, kept out of the CLI's start

        extra = {**extra, "filter": FilterSettings.parse(recipe.pop("filter"))}
    return {**recipe, **given}, extra


def recipe_note(args) -> None:
    """Print on stderr the note naming what the recipe set for ``args`` (nothing if none)."""
    _, note = log_recipe(args, is_log(args.data, args))
    if note:
        print(note, file=sys.stderr)
