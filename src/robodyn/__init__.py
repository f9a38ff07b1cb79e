"""robodyn: identify a manipulator's Lagrange–Euler model from joint data.

Units: SI and radians everywhere inside the package; degrees only in reports.

>>> import robodyn as rd
>>> robot = rd.robots.puma560()
>>> train = rd.simulate(robot, rd.paper.train_trajectory(), rd.SlidingMode(robot))  # doctest: +SKIP
>>> model = rd.NIIM(seed=0).fit(train)                                              # doctest: +SKIP
"""

__version__ = "0.1.0"

from . import paper, robots  # noqa: E402
from .control import ComputedTorque, SlidingMode  # noqa: E402
from .data import Dataset, load_dataset  # noqa: E402
from .errors import DataError, ModelFileError, RobodynError  # noqa: E402
from .evaluation import evaluate  # noqa: E402
from .lm import LMSettings, levenberg_marquardt  # noqa: E402
from .models import IIM, NIIM, load_model  # noqa: E402
from .simulation import Measurement, simulate  # noqa: E402
from .trajectories import CosineTrajectory  # noqa: E402

__all__ = [
    "robots", "paper", "SlidingMode", "ComputedTorque", "Dataset", "load_dataset",
    "DataError", "ModelFileError", "RobodynError", "evaluate", "LMSettings",
    "levenberg_marquardt", "NIIM", "IIM", "load_model", "Measurement", "simulate",
    "CosineTrajectory", "__version__",
]
