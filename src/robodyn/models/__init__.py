"""Identified robot models: the paper's structured networks (NIIM, IIM) and their files.

Layout: :mod:`.network` (sub-networks and analytic Jacobians, :mod:`._kernels` compiled),
:mod:`.problem` (the least-squares problem built from a dataset), :mod:`.training` (LM on
every joint, in parallel), :mod:`.base` (what every estimator shares), :mod:`.structured`
(NIIM, IIM), :mod:`.rigid_body` (the rigid-body least-squares model, the reference),
:mod:`.cholesky` (PDNIIM, PDIIM: the paper's forms with a positive definite inertia),
:mod:`.lagrangian` (Lagrangian: M, Coriolis and gravity tied by physics), :mod:`.hybrid`
(Hybrid: the rigid-body model plus a bounded residual network on its torque), :mod:`.neural`
and :mod:`.episodes` (what those share), :mod:`.registry` (kinds by name, ``load_model``).
"""

from ..io.model_files import FORMAT_VERSION
from .base import IdentifiedModel
from .cholesky import PDIIM, PDNIIM
from .hybrid import Hybrid
from .lagrangian import Lagrangian
from .network import StructuredNetwork
from .registry import CLI_NAMES, MODEL_KINDS, load_model, model_class
from .rigid_body import RigidBody
from .structured import IIM, NIIM, SingularInertiaWarning, StructuredModel


def save_model(model: IdentifiedModel, path) -> None:
    """Write a fitted model to ``path`` (.npz), atomically: ``model.save(path)``."""
    model.save(path)


__all__ = ["NIIM", "IIM", "RigidBody", "Hybrid", "PDNIIM", "PDIIM", "Lagrangian", "CLI_NAMES", "IdentifiedModel", "StructuredModel", "StructuredNetwork",
           "SingularInertiaWarning", "MODEL_KINDS", "load_model", "model_class", "save_model",
           "FORMAT_VERSION"]
