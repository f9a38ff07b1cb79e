"""Levenberg-Marquardt with the behaviour of MATLAB's ``trainlm``, batched over problems.

robodyn trains one small network per joint; the ``B`` networks are independent
least-squares problems that are solved together as one batch. Each problem keeps its own
damping ``mu``, its own stopping state and (optionally) its own validation bookkeeping;
the batch only shares the NumPy calls.

Conventions
-----------
- ``w`` has shape ``(B, P)``: one row of ``P`` parameters per problem.
- The residual is ``e = model - target`` with ``N`` samples per problem, ``J = de/dw``.
- The loss is MATLAB's ``mse`` performance: ``mean(e**2)`` over the ``N`` samples, in the
  squared units of the residual.
- ``JtJ = J^T J`` and ``Jte = J^T e`` are sums over samples (not divided by ``N``), so
  ``Jte`` is half the gradient of the sum of squared residuals.

Speed: ``JtJ`` and ``Jte`` are formed once per epoch and reused by every damping trial of
that epoch; a trial costs one batched Cholesky factorisation, two triangular solves and
one loss evaluation.

Modules: :mod:`.settings` (LMSettings, StopReason), :mod:`.problems` (the problem protocol,
DenseProblem), :mod:`.solver` (the solver in named steps).
"""

from .problems import DenseProblem, LeastSquaresProblem
from .settings import MU_FLOOR, LMSettings, StopReason
from .solver import LMResult, _damped_steps, levenberg_marquardt  # noqa: F401 (tests and the benchmark time it)

__all__ = ["DenseProblem", "LMResult", "LMSettings", "LeastSquaresProblem", "MU_FLOOR", "StopReason",
           "levenberg_marquardt"]
