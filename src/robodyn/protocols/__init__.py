"""Protocols that judge an identified model beyond one-step prediction.

Units: SI and radians inside; degrees only in the reported errors (``*_deg``), times in s,
torque errors in percent.

Each protocol is a pure function returning a JSON-ready dict of per-joint lists
(non-finite numbers are left as they are: :func:`robodyn.io.meta.dumps_json` writes them
as null); arrays for figures come under ``"series"`` with ``keep_series=True``.

- :func:`skill`: Qav / naive Qav per joint.
- :func:`torque_error`: relative RMS error of τ̂ = M̂γ + Ĥ along the data.
- :func:`partial_prediction`: the one-step prediction of the joints whose effort is
  recorded, where the data record efforts on some joints only.
- :func:`free_run`: the recorded torque replayed open loop (diverges under gravity even for
  the true model: ``docs/paper.md``, finding 5).
- :func:`closed_loop`: the model as the plant under the data's controller and reference.
- :func:`computed_torque_tracking`: the true robot under computed torque with the model,
  beside the true model and PD only.
- :func:`inertia_errors`: M̂ against the true M (SPD, distance, conditioning).
- :func:`reference_from_meta`, :func:`controller_from_meta`: the data's reference and
  controller from its untrusted meta.

:class:`ModelPlant` makes any identified model a plant for :func:`robodyn.simulate`.
"""

from .from_meta import controller_from_meta, reference_from_meta
from .inertia import inertia_errors
from .multi_step import DecoupledPD, closed_loop, closed_loop_floor, computed_torque_tracking, free_run
from .one_step import skill, torque_error
from .partial_effort import partial_gamma, partial_prediction
from .plant import ModelPlant, ReplayTorque, initial_velocity

__all__ = [
    "DecoupledPD",
    "ModelPlant",
    "ReplayTorque",
    "closed_loop",
    "closed_loop_floor",
    "computed_torque_tracking",
    "controller_from_meta",
    "free_run",
    "inertia_errors",
    "initial_velocity",
    "partial_gamma",
    "partial_prediction",
    "reference_from_meta",
    "skill",
    "torque_error",
]
