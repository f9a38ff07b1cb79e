"""One default per setting, defined once: the model kinds' signatures and the command line
(``robodyn train``'s options and their help) read them here, and nowhere restates them.

Units: epochs are counts; the discretisation is a name (:mod:`robodyn.signals.discretisation`).

Where the kinds legitimately differ, it is said here once:

- The discretisation: the paper's networks (NIIM, IIM) keep the paper's own, ``"paper"``
  (eqs. 7 and 13 with τ(k)); the reproduction of Table 2 depends on it. Every kind
  beyond the paper (rigid-body, PDNIIM, PDIIM, Lagrangian) takes the torque held over
  each sample, ``"zoh"`` ((τ(k−1) + τ(k))/2), which the README recommends for logs:
  with ``"paper"`` the identified M came out 5 % too large on the own-robot example
  (``docs/noise.md``), 1.2 % with ``"zoh"``.
- The LM epoch limit: the paper's 1000 for NIIM and IIM, 200 for the physically
  structured networks (early stopping on validation data ends them sooner).

The rigid-body model's settings for real logs (weighting, friction columns, filter) live
here too, beside these: one place to change a default.
"""

from __future__ import annotations

__all__ = ["DISCRETISATION", "PAPER_DISCRETISATION", "PAPER_KINDS", "discretisation_default",
           "discretisation_help"]

#: The paper's networks, which keep the paper's discretisation and epoch limit.
PAPER_KINDS = ("NIIM", "IIM")
#: Their discretisation: eq. 7/13 with τ(k).
PAPER_DISCRETISATION = "paper"
#: Every other kind's: the torque held over each sample, (τ(k−1) + τ(k))/2.
DISCRETISATION = "zoh"

#: LM epoch limit of NIIM and IIM (the paper's), and of the physically structured kinds.
PAPER_EPOCHS = 1000
STRUCTURED_EPOCHS = 200
#: Early-stopping patience of the physically structured kinds, validation failures in a row:
#: LM's first epochs often raise the validation loss for a while (trainlm's 6 stopped PUMA
#: fits at 9 epochs, far from their minimum).
STRUCTURED_MAX_FAIL = 25
#: Seed of every network's initial weights.
SEED = 0
#: Hidden layer widths of each paper sub-network.
PAPER_HIDDEN = (2,)
#: PDNIIM, PDIIM, Lagrangian: widths of the inertia's factor L(q), and of the second network
#: (h or p for PDNIIM/PDIIM, the potential V(q) for Lagrangian); the stride of the samples fitted.
STRUCTURED_HIDDEN = (16,)
STRUCTURED_HIDDEN_BIAS = (32,)
STRIDE = 1
#: Lagrangian: its friction terms and what it fits (the inverse dynamics).
LAGRANGIAN_FRICTION_LAW = "none"
LAGRANGIAN_TARGET = "torque"

#: The rigid-body model (:class:`robodyn.models.rigid_body.RigidBody`).
RIGID_BODY_DISCRETISATION = DISCRETISATION
RIGID_BODY_WEIGHTING = "ols"
RIGID_BODY_COULOMB_COLUMN = "sign"
#: Its consistent solve: None = on for a URDF robot (whose inertials are the prior), off for
#: a built-in one (whose inertial data the estimator must not use); the prior's weight: None
#: = chosen on held-out data (robodyn.identification.consistent).
RIGID_BODY_CONSISTENT = None
RIGID_BODY_PRIOR_WEIGHT = None
#: A per-joint effort gain identified with the consistent solve (robodyn.models.rigid_body_gain).
RIGID_BODY_EFFORT_GAIN = True

#: The real-log recipe: the rigid-body model's settings (and the hybrid model's rigid part's, but
#: the offset, the delay, the choice of γ and the velocity check) when the training data are a measured log (a
#: file read through ``--columns``, a Parquet file, a ROS 2 bag) and the option is not given. Measured q and τ carry noise that the
#: second difference amplifies by 4/Tp² (a 7-joint arm's log at 1 kHz: held-out torque error
#: 23–108 % per joint with none of the recipe, 2.0–15 % with it); joints stand still for
#: seconds, where the sign of a noise-sized velocity would flip the Coulomb torque (the TIAGo
#: log's arm_1: 55.9 % held out with the window column, 37.4 % with the smooth one); efforts
#: carry a constant bias per joint (the offset); the noise differs between joints (weighted
#: least squares); a torque sensor's filter delays the effort (the Panda's joint 7: 32 ms, held-out
#: error 20.9 -> 15.1 %); whether γ is better from the positions or the measured velocity
#: differs between logs (chosen on the data's last 20 %); a logged velocity may lag the positions
#: (the TIAGo's by 140–190 ms: used only where it is their derivative within 5 %); a joint at rest is held
#: by its friction (stick–slip one-step prediction: the TIAGo's skill at rest 17–68 -> about 1). robodyn's own datasets (simulations,
#: exact to the integration error) keep the plain settings above. Measured in docs/real_robots.md.
LOG_RECIPE = {"filter": "butterworth", "coulomb_column": "smooth", "weighting": "wls", "offset": True,
              "effort_delay": "auto", "acceleration": "auto", "velocity": "auto", "stick_slip": True}


def discretisation_default(kind: str) -> str:
    """The default discretisation of a model kind (its name in model files, e.g. ``"NIIM"``)."""
    return PAPER_DISCRETISATION if kind in PAPER_KINDS else DISCRETISATION


def discretisation_help() -> str:
    """The sentence the command line's help gives for ``--discretisation``."""
    return (f"torque input of the discrete model: paper = tau(k) (eqs. 7, 13), zoh = (tau(k-1) + tau(k))/2; "
            f"default {PAPER_DISCRETISATION} for the paper's networks niim, iim (Table 2 depends on it), "
            f"{DISCRETISATION} for every other kind")
