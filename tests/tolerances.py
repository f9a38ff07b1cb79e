"""Tolerances derived from a problem's conditioning, not from one machine's last bits.

Two builds of NumPy/BLAS (or two CPUs: FMA or not, another blocking of a matrix product)
round differently, so a number computed twice agrees only to what the problem's
conditioning lets rounding move it. These helpers turn that into a bound a test can assert.

EPS is the double-precision machine epsilon (2.2e-16).
"""

from __future__ import annotations

import numpy as np

EPS = float(np.finfo(float).eps)

#: A safety factor on first-order perturbation bounds: they hold up to a modest constant that
#: depends on the algorithm (Householder QR: a small multiple of the problem's dimensions),
#: and the data themselves (regressor, discretised signals) carry a few ulps of their own.
SAFETY = 100.0


def lstsq_rtol(condition_number: float, residual_norm: float = 0.0, rhs_norm: float = 1.0) -> float:
    """Relative norm-wise change ‖Δx‖/‖x‖ of a least-squares solution that rounding can cause.

    The first-order bound for min ‖A x − b‖ with A, b perturbed at relative size ε (Golub &
    Van Loan, *Matrix Computations*, §5.3.7): ‖Δx‖/‖x‖ ≲ ε (2κ + κ² tan φ), with κ the
    condition number of A and sin φ = ‖r‖/‖b‖ the residual's share of the right-hand side.
    Here ε = SAFETY · EPS.

    Parameters
    ----------
    condition_number : float
        κ(A) = σ_max / σ_min of the (weighted) least-squares matrix.
    residual_norm, rhs_norm : float
        ‖r‖ and ‖b‖ at the solution, in the same units (any scale: only the ratio counts).
    """
    sin = min(residual_norm / rhs_norm, 1.0 - 1e-12) if rhs_norm > 0 else 0.0
    tan = sin / np.sqrt(1.0 - sin**2)
    return SAFETY * EPS * (2.0 * condition_number + condition_number**2 * tan)


def flat_minimum_atol(residual_norm: float, sigma_min: float, safety: float = 10.0) -> float:
    """How far from the exact minimiser an iterative solver may stop on min ‖A x − b‖².

    A solver that stops when no step lowers the loss in floating point cannot see a step
    Δx once ‖A Δx‖² ≤ ε‖r*‖² (the loss ‖r‖² is only known to relative ε): so
    ‖Δx‖ ≤ √ε ‖r*‖ / σ_min(A). `safety` multiplies √ε.
    """
    return safety * np.sqrt(EPS) * residual_norm / sigma_min
