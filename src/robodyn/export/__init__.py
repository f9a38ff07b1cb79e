"""Export an identified rigid-body model: consistent standard parameters and a URDF.

- :func:`physical_parameters`: the physically consistent standard parameters nearest a
  prior that reproduce a :class:`~robodyn.models.rigid_body.RigidBody`'s base parameters.
- :func:`export_urdf`: a URDF with those parameters in its ``<inertial>`` and
  ``<dynamics>`` elements.
"""

from .physical import PhysicalParameters, physical_parameters
from .urdf_export import ExportReport, export_urdf

__all__ = ["ExportReport", "PhysicalParameters", "export_urdf", "physical_parameters"]
