"""The consistent solve two ways: the SDP (cvxpy + Clarabel) against a log-Cholesky chart
fitted by robodyn's Levenberg–Marquardt. Run on demand::

    python benchmarks/log_cholesky.py --tiago-csv tiago.csv --tiago-urdf tiago_no_hand.urdf

The chart (Rucker and Wensing 2022): each body's scaled pseudo-inertia ``J = L Lᵀ + ε1``,
L lower triangular with ``L_aa = exp(θ_aa)``; each bounded drive coefficient ``z = θ²``; the
free ones as they are. Every θ is consistent, so the constrained problem becomes an
unconstrained least squares: the residual ``[T z(θ) − t; √ρ (z(θ) − z₀)]`` with its exact
Jacobian, started from the prior. The same problem (the same T, t, z₀ and ρ, captured from the
rigid-body fit on the TIAGo protocol of ``benchmarks/real_logs.py``) is then solved both ways:
the objective reached, the solve time and the held-out torque error of the resulting model.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from robodyn.identification import consistent
from robodyn.identification.pseudo_inertia import from_pseudo_inertia, pseudo_inertia
from robodyn.lm import DenseProblem, LMSettings, levenberg_marquardt

LOWER = np.tril_indices(4)


def chart(theta: np.ndarray, nb: int, bounded: np.ndarray, p: int) -> tuple[np.ndarray, np.ndarray]:
    """z(θ) (p,) and dz/dθ (p, p): 10 θ per body (L's lower triangle), one per drive entry."""
    z, D = np.zeros(p), np.zeros((p, p))
    for i in range(nb):
        th = theta[10 * i:10 * i + 10]
        L = np.zeros((4, 4))
        L[LOWER] = th
        diag = np.arange(4)
        L[diag, diag] = np.exp(L[diag, diag])
        z[10 * i:10 * i + 10] = from_pseudo_inertia(L @ L.T + consistent.MARGIN * 2 * np.eye(4))
        for k, (a, b) in enumerate(zip(*LOWER)):
            E = np.zeros((4, 4))
            E[a, b] = L[a, b] if a == b else 1.0  # d L / d θ_k (exp on the diagonal)
            D[10 * i:10 * i + 10, 10 * i + k] = from_pseudo_inertia(E @ L.T + L @ E.T)
    rest = np.arange(10 * nb, p)
    z[rest] = np.where(bounded[rest], theta[rest] ** 2, theta[rest])
    D[rest, rest] = np.where(bounded[rest], 2 * theta[rest], 1.0)
    return z, D


def start(z0: np.ndarray, nb: int, bounded: np.ndarray) -> np.ndarray:
    """θ of the prior (made strictly consistent; bounded entries at least 0.1² off zero)."""
    theta = np.array(z0, dtype=float)
    for i in range(nb):
        w, V = np.linalg.eigh(pseudo_inertia(z0[10 * i:10 * i + 10]))
        L = np.linalg.cholesky((V * np.maximum(w, 1e-2)) @ V.T)
        diag = np.arange(4)
        L[diag, diag] = np.log(L[diag, diag])
        theta[10 * i:10 * i + 10] = L[LOWER]
    rest = np.arange(10 * nb, len(z0))
    theta[rest] = np.where(bounded[rest], np.sqrt(np.maximum(z0[rest], 1e-2)), z0[rest])
    return theta


def solve_lm(data, rho, z0, nb, bounded, epochs=500):
    """The chart's LM solve: z (p,), epochs used, stop reason."""
    p = len(z0)

    def residual(w):
        z, _ = chart(w[0], nb, bounded, p)
        return np.concatenate([data.T @ z - data.t, np.sqrt(rho) * (z - z0)])[None]

    def jacobian(w):
        _, D = chart(w[0], nb, bounded, p)
        return np.vstack([data.T @ D, np.sqrt(rho) * D])[None]

    result = levenberg_marquardt(DenseProblem(residual, jacobian), start(z0, nb, bounded)[None],
                                 LMSettings(epochs=epochs, min_grad=1e-14, goal=0.0))
    return chart(result.w[0], nb, bounded, p)[0], int(result.n_epochs[0]), str(result.stop_reason[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tiago-csv", required=True)
    parser.add_argument("--tiago-urdf", required=True)
    args = parser.parse_args()
    from real_logs import TIAGO_EFFORTS, load_tiago, model_scores, variants

    from robodyn.models.rigid_body import RigidBody

    robot, train, test = load_tiago(args.tiago_csv, args.tiago_urdf)
    original = consistent.fit_consistent
    for name in ("defaults", "butterworth + zoh + window + wls + signs + offset"):
        settings = variants()[name]
        captured = {}

        def capture(train_ls, held, everything, z0, nb, bounded, rho=None):
            solution = original(train_ls, held, everything, z0, nb, bounded, rho)
            captured.update(everything=everything, z0=z0, nb=nb, bounded=bounded, rho=solution.rho)
            started = time.perf_counter()
            consistent.Program(len(z0), nb, bounded).solve(everything, solution.rho, z0)
            captured["sdp_s"] = time.perf_counter() - started
            started = time.perf_counter()
            z, epochs, reason = solve_lm(everything, solution.rho, z0, nb, bounded)
            captured.update(lm_s=time.perf_counter() - started, lm_epochs=epochs, lm_reason=reason, z_lm=z,
                            z_sdp=solution.z)
            return consistent.ConsistentSolution(z=z, rho=solution.rho, method="log-Cholesky LM")

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sdp = RigidBody(robot=robot, **settings).fit(train)
            consistent.fit_consistent = capture
            try:
                lm = RigidBody(robot=robot, **settings).fit(train)
            finally:
                consistent.fit_consistent = original
        c = captured
        program = consistent.Program(len(c["z0"]), c["nb"], c["bounded"])
        objective = {k: program.objective(c["everything"], c["rho"], c["z0"], c[k]) for k in ("z_sdp", "z_lm")}
        for label, model in (("SDP (Clarabel)", sdp), ("log-Cholesky LM", lm)):
            err, pd, _ = model_scores(model, test, TIAGO_EFFORTS)
            key = "z_sdp" if label.startswith("SDP") else "z_lm"
            took = c["sdp_s"] if key == "z_sdp" else c["lm_s"]
            extra = "" if key == "z_sdp" else f", {c['lm_epochs']} epochs ({c['lm_reason']})"
            print(f"{name} | {label}: objective {objective[key]:.6g}, one solve {took:.2f} s{extra}; held-out error "
                  f"{' / '.join(f'{e:.1f}' for e in err)} %, M PD {100 * pd:.0f} %")


if __name__ == "__main__":
    main()
