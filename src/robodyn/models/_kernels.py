"""Compiled kernels for the structured network, used where numba is installed.

Training spends most of an epoch in BLAS (JᵀJ) and LAPACK (the damped Cholesky solves);
of the rest, forming the Jacobian is the largest part. In NumPy it takes about a dozen
passes over arrays of the Jacobian's size; the kernel here writes every entry once, with
the same floating-point operations in the same order, so its Jacobian is equal bit for
bit to the NumPy code's (``tests/test_kernels.py``). Measured on the paper's NIIM (3
joints, P = 131, N = 998): 160 µs against 330 µs, and an LM epoch about 10% shorter.

numba is optional (``pip install 'robodyn[fast]'``): without it, or with the environment
variable ``ROBODYN_NUMBA=0``, the NumPy code runs. numba is imported, and the kernel
compiled (or loaded from numba's cache), on first use only, so importing robodyn stays
quick.
"""

from __future__ import annotations

import os

__all__ = ["one_layer_jacobian"]

_compiled = None  # the kernel, once compiled; False if numba could not be imported


def _compile():
    try:
        import numba  # deferred: numba (optional), compiled only when a fit starts
    except ImportError:
        return False

    # The offsets below are robodyn.models.network._SubnetLayout's for one hidden layer
    # (W, b, c, d per sub-network); tests/test_kernels.py compares the whole J with NumPy's.
    def jacobian(dest, theta_f, theta_g, x, z, u, f_act, g_act, gain):
        b, n_u, p_f = theta_f.shape
        h = f_act.shape[2]
        n_x, n_samples = x.shape
        n_z = z.shape[0]
        for i in range(b):
            for j in range(n_u):
                base = j * p_f  # f_ij's block: W (h×n_x), b (h), c (h), d (1)
                for k in range(h):
                    c = theta_f[i, j, h * n_x + h + k] * gain
                    row_w, row_b, row_c = base + k * n_x, base + h * n_x + k, base + h * n_x + h + k
                    for n in range(n_samples):
                        a = f_act[i, j, k, n]
                        dest[i, row_b, n] = c * (1.0 - a * a) * u[j, n]  # the delta, ∂y/∂b
                        dest[i, row_c, n] = a * u[j, n]
                    for m in range(n_x):
                        for n in range(n_samples):
                            dest[i, row_w + m, n] = dest[i, row_b, n] * x[m, n]
                row_d = base + h * n_x + 2 * h
                for n in range(n_samples):
                    dest[i, row_d, n] = u[j, n]
            base = n_u * p_f  # g_i's block
            for k in range(h):
                c = theta_g[i, h * n_z + h + k] * gain
                row_w, row_b, row_c = base + k * n_z, base + h * n_z + k, base + h * n_z + h + k
                for n in range(n_samples):
                    a = g_act[i, k, n]
                    dest[i, row_b, n] = c * (1.0 - a * a)
                    dest[i, row_c, n] = a
                for m in range(n_z):
                    for n in range(n_samples):
                        dest[i, row_w + m, n] = dest[i, row_b, n] * z[m, n]
            row_d = base + h * n_z + 2 * h
            for n in range(n_samples):
                dest[i, row_d, n] = 1.0

    # Only ``dest`` is written; every input is typed read-only, so that the arrays joblib
    # memory-maps read-only into worker processes (those above its ``max_nbytes``) are taken
    # as they are. numba passes a writable array to a read-only parameter as it is (a safe
    # conversion), so one compiled version serves both.
    def c_array(ndim: int, readonly: bool = True):
        return numba.types.Array(numba.float64, ndim, "C", readonly=readonly)

    signature = numba.void(c_array(3, readonly=False), c_array(3), c_array(2), c_array(2), c_array(2),
                           c_array(2), c_array(4), c_array(3), numba.float64)
    # no fastmath: LLVM must not contract a*b + c into an FMA (the NumPy code rounds twice)
    try:
        return numba.njit(signature, cache=True)(jacobian)
    except Exception:  # no writable cache folder anywhere: compile for this process only
        return numba.njit(signature, cache=False)(jacobian)


def one_layer_jacobian():
    """The compiled Jacobian kernel of networks with one hidden layer, or None.

    None where numba is not installed or ``ROBODYN_NUMBA=0`` is set (read at every call).
    The kernel's arguments, all float64 and C-ordered, read-only or writable alike but
    ``dest``, which must be writable: ``dest`` (b, ≥P, N) whose first P rows it fills
    with ∂y/∂w; ``theta_f`` (b, n_u, p_f); ``theta_g`` (b, p_g); the inputs
    ``x`` (n_x, N), ``z`` (n_z, N), ``u`` (n_u, N); the hidden activations ``f_act``
    (b, n_u, h, N) and ``g_act`` (b, h, N); the activation's input gain.
    """
    global _compiled
    if os.environ.get("ROBODYN_NUMBA", "1").strip() == "0":
        return None
    if _compiled is None:
        _compiled = _compile()
    return _compiled or None
