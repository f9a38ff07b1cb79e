"""The signal pipeline every model kind takes its signals from, in one direction.

Units: q in rad, q̇ in rad/s, γ in rad/s², τ in N·m, Tp in s, cut-offs in Hz.

From a uniform record (a log is made uniform first by :mod:`robodyn.logs`: stale rows
dropped, jittery stamps resampled, dense logs decimated) to what a model is fitted on:

1. :mod:`.filtering`: the zero-phase low-pass of q and τ (and of a measured q̇), set by
   :class:`~.filtering.FilterSettings` (none, Butterworth, Savitzky–Golay);
2. :mod:`.discretisation`: the discrete model's velocity q̇(k), acceleration γ(k) and torque
   input ("paper" or "zoh"), :func:`~.filtering.filtered_signals` giving all four after the
   filter;
3. :mod:`.friction`: the Coulomb columns (sign, the window mean of the sign, the smooth
   tanh law) through the same filter, and the law a fitted model holds at a velocity.

The models (:mod:`robodyn.models`), the protocols and the evaluation import from here; nothing
here imports them.
"""
