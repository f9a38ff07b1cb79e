"""``robodyn train --model hybrid``: the hybrid model from the command line's options.

The rigid-body part takes the rigid-body options (``--robot`` and its drive options,
``--weighting``, ``--no-friction``, ``--coulomb-column``, ``--filter``, ``--discretisation``);
the residual network takes ``--hidden`` (widths), ``--epochs``, ``--seed`` and
``--residual-inputs``; ``--val`` / ``--val-fraction`` / ``--val-episodes`` give the data of
its early stopping (default: the last 20 % of every training episode).
"""

from __future__ import annotations

from typing import Any

__all__ = ["hybrid_from_args"]


def hybrid_from_args(args: Any, rigid_body: Any) -> Any:
    """A :class:`~robodyn.models.hybrid.Hybrid` estimator on ``rigid_body`` (a RigidBody
    built from the same options)."""
    from ..models.hybrid import Hybrid  # deferred: numpy, kept out of the CLI's start

    options: dict[str, Any] = {"rigid_body": rigid_body, "seed": args.seed or 0, "epochs": args.epochs}
    if args.hidden:
        options["hidden"] = tuple(args.hidden)
    if args.residual_inputs is not None:
        options["inputs"] = args.residual_inputs
    return Hybrid(**options)
