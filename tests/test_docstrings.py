"""Docstrings that state a default or a method say what the code does."""

from __future__ import annotations

import re

from robodyn.signals.filtering import DEFAULT_ORDER, FilterSettings


def test_filter_settings_states_the_orders_it_uses():
    doc = " ".join(FilterSettings.__doc__.split())
    stated = dict(zip(("butterworth", "savgol"), map(int, re.findall(r"\(default (\d+)\)", doc)[:2]), strict=True))
    assert stated == DEFAULT_ORDER
    for kind in ("butterworth", "savgol"):
        assert FilterSettings(kind).resolve(0.01, 1000).order == stated[kind]


def test_pdniim_inverse_inertia_says_how_it_inverts():
    from robodyn.models.cholesky import PDNIIM

    doc = PDNIIM.inverse_inertia.__doc__
    assert "np.linalg.inv" in doc and "Cholesky" not in doc  # it calls inv, and says so
