"""Identified robot models, each kind in a module named for what it holds, and their files.

Layout:

- the paper's networks: :mod:`.paper_networks` (NIIM, IIM), built from :mod:`.network`
  (sub-networks and analytic Jacobians, :mod:`._kernels` compiled), :mod:`.problem` (the
  least-squares problem made from a dataset) and :mod:`.training` (LM on every joint, in
  parallel);
- the physically structured networks: :mod:`.cholesky` (PDNIIM, PDIIM: the paper's forms
  with a positive definite inertia) and :mod:`.lagrangian` (Lagrangian: M, Coriolis and
  gravity tied by physics), on their shared base :mod:`.physical_networks`, with
  :mod:`.network_scales` (the scales and initial values they share) and :mod:`.episodes`;
- the rigid-body model: :mod:`.rigid_body` (least squares, consistent by default with a
  URDF, the reference) and :mod:`.hybrid` (Hybrid: the rigid-body model plus a bounded
  residual network on its torque);
- :mod:`.base` (what every estimator shares), :mod:`.registry` (kinds by name,
  ``load_model``).
"""

from ..io.model_files import FORMAT_VERSION
from .base import IdentifiedModel
from .cholesky import PDIIM, PDNIIM
from .hybrid import Hybrid
from .lagrangian import Lagrangian
from .network import StructuredNetwork
from .registry import CLI_NAMES, MODEL_KINDS, load_model, model_class
from .paper_networks import IIM, NIIM, SingularInertiaWarning, StructuredModel
from .rigid_body import RigidBody


def save_model(model: IdentifiedModel, path) -> None:
    """Write a fitted model to ``path`` (.npz), atomically: ``model.save(path)``."""
    model.save(path)


__all__ = ["NIIM", "IIM", "RigidBody", "Hybrid", "PDNIIM", "PDIIM", "Lagrangian", "CLI_NAMES", "IdentifiedModel", "StructuredModel", "StructuredNetwork",
           "SingularInertiaWarning", "MODEL_KINDS", "load_model", "model_class", "save_model",
           "FORMAT_VERSION"]
