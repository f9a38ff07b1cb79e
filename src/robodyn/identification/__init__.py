"""Identification: the joint-torque regressor, base parameters and excitation trajectories.

Units: SI and radians (rad, rad/s, rad/s², N·m, s).

Modules: :mod:`.regressor` (``tau = Y @ pi``, base parameters, condition number),
:mod:`.fourier` (periodic Fourier trajectories, the limits box), :mod:`.excitation`
(optimised excitation), :mod:`.coverage` (many short random episodes across the box),
:mod:`.trajectory_file` (``TRAJ.json`` files, read as untrusted).

The function :func:`robodyn.identification.regressor.regressor` is not re-exported here:
its name would shadow its own module (the package keeps module and function names apart).

>>> import robodyn as rd
>>> from robodyn.identification.regressor import regressor
>>> Y = regressor(rd.robots.puma560(), [0.1] * 6, [0.2] * 6, [0.3] * 6)
>>> Y.shape                                   # (n, p): 6 joints, 60 rigid + 18 drive columns
(6, 78)
"""

from .coverage import episode_excitations, random_excitation
from .excitation import (
    ExcitationInfo,
    optimise_excitation,
    structural_base,
    trajectory_condition_number,
)
from .fourier import (
    ExcitationLimits,
    FourierTrajectory,
    fourier_basis,
    limits_from_robot,
    paper_box,
)
from .regressor import (
    BaseParameters,
    base_parameters,
    condition_number,
    parameter_names,
    parameter_vector,
    pinocchio_model,
)
from .trajectory_file import load_trajectories, load_trajectory, save_episodes, save_trajectory

__all__ = [
    "BaseParameters",
    "ExcitationInfo",
    "ExcitationLimits",
    "FourierTrajectory",
    "base_parameters",
    "condition_number",
    "episode_excitations",
    "fourier_basis",
    "limits_from_robot",
    "load_trajectories",
    "load_trajectory",
    "optimise_excitation",
    "paper_box",
    "parameter_names",
    "parameter_vector",
    "pinocchio_model",
    "random_excitation",
    "save_episodes",
    "save_trajectory",
    "structural_base",
    "trajectory_condition_number",
]
