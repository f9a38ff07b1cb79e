"""A log whose logger wrote some rows twice is the same log.

Two ways it happens: the row again under a new stamp between two samples (a reader polling
faster than the state changes), and the row again under its own stamp (a writer that flushed
it twice). Either way, resampling onto the 'auto' grid gives what the clean log gives, bit
for bit: the copies' stamps are not the logger's samples (they decide neither the grid's step
nor its "coarser than the log" check) and the copies' positions are not used.

Units: t in s, q in rad, q̇ in rad/s, τ in N·m.
"""

from __future__ import annotations

import numpy as np

from test_log_columns import MAP, named_csv, quiet_load, signals


def _with_copies(t, q, qd, tau, rows, *, new_stamp: bool):
    """The log with each row of ``rows`` written once more right after itself."""
    t_out, q_out, qd_out, tau_out = [], [], [], []
    for k in range(len(t)):
        for _ in range(2 if k in rows else 1):
            t_out.append(t[k])
            q_out.append(q[k])
            qd_out.append(qd[k])
            tau_out.append(tau[k])
        if k in rows and new_stamp:  # the copy half a step later
            t_out[-1] = t[k] + 0.5 * (t[k + 1] - t[k])
    return np.array(t_out), np.array(q_out), np.array(qd_out), np.array(tau_out)


def test_rows_written_twice_leave_the_resampled_log_as_it_was(tmp_path):
    t, q, qd, tau = signals(400)
    t = t + np.random.default_rng(1).uniform(-1e-4, 1e-4, len(t))  # a jittery logger: 'auto' resamples
    t[0] = 0.0
    named_csv(tmp_path / "clean.csv", t, q, qd, tau)
    clean = quiet_load(tmp_path / "clean.csv", mapping=MAP, resample="auto")[0][0]
    rows = set(np.random.default_rng(2).choice(np.arange(5, 390), 40, replace=False).tolist())  # 10 %
    for new_stamp in (True, False):
        path = tmp_path / f"copies_{new_stamp}.csv"
        named_csv(path, *_with_copies(t, q, qd, tau, rows, new_stamp=new_stamp))
        copied, said = quiet_load(path, mapping=MAP, resample="auto")
        assert copied[0].Tp == clean.Tp and abs(clean.Tp - 0.01) < 1e-12
        np.testing.assert_array_equal(copied[0].t, clean.t)
        np.testing.assert_array_equal(copied[0].q, clean.q)
        np.testing.assert_array_equal(copied[0].qd, clean.qd)
        np.testing.assert_array_equal(copied[0].tau, clean.tau)
        counted = copied[0].meta["resampling"]["repeated_rows"]
        assert counted == (40 if new_stamp else 0), said  # one stamp twice is a duplicate stamp, not a read
