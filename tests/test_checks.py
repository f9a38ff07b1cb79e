"""robodyn.checks: the one family of checks for settings and arrays (issue 18)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robodyn import checks, errors
from robodyn.checks import (check_array, check_bool, check_choice, check_int, check_real, finite_positive,
                            in_range, is_int, is_real)
from robodyn.errors import DataError, RobotError, SettingsError


def test_is_int_takes_integers_and_refuses_bools_and_floats():
    assert is_int(3) and is_int(np.int64(3)) and is_int(-1)
    assert not is_int(True) and not is_int(False) and not is_int(3.0) and not is_int("3")
    assert not is_int(np.int64(3), numpy=False) and is_int(3, numpy=False)


def test_is_real_takes_ints_and_floats_and_refuses_bools_and_strings():
    assert is_real(1) and is_real(1.5) and is_real(float("nan")) and is_real(np.float64(2.0))
    assert not is_real(True) and not is_real("1.0") and not is_real(None)
    assert not is_real(np.float32(1.0)) and is_real(np.float32(1.0), numpy=True)
    assert not is_real(np.int64(1)) and is_real(np.int64(1), numpy=True)


def test_finite_positive():
    assert finite_positive(1e-9) and finite_positive(np.float32(2)) and finite_positive(3)
    assert not any(finite_positive(v) for v in (0, -1.0, math.inf, math.nan, True, "1"))


def test_in_range_bounds_open_and_closed_and_nan_never_inside():
    assert in_range(0, 0) and not in_range(0, 0, low_open=True)
    assert in_range(1, None, 1) and not in_range(1, None, 1, high_open=True)
    assert in_range(math.inf, 0) and not in_range(math.inf, 0, finite=True)
    assert not in_range(math.nan) and not in_range(math.nan, 0) and not in_range(math.nan, None, 1)
    assert not in_range(-math.inf, 0)


def test_check_int_returns_the_value_as_given():
    value = np.int64(7)
    assert check_int(value, "unused", low=1, high=10) is value


@pytest.mark.parametrize("bad", [True, 0, 11, 2.0, "3", None])
def test_check_int_refuses_with_the_callers_message(bad):
    with pytest.raises(SettingsError, match=r"^n: must be 1 … 10; fix: give n = 3$"):
        check_int(bad, "n: must be 1 … 10; fix: give n = 3", low=1, high=10)


def test_check_int_without_numpy_refuses_numpy_integers_and_raises_the_callers_type():
    with pytest.raises(DataError, match="plain"):
        check_int(np.int64(3), "plain int only", numpy=False, error=DataError)


def test_check_real_accepts_in_range_and_refuses_nan_inf_bool_and_bounds():
    assert check_real(0.5, "x", low=0, high=1) == 0.5
    assert check_real(0, "x", low=0) == 0
    for bad in (math.nan, math.inf, True, -0.1, "0.5", None):
        with pytest.raises(SettingsError, match="^x must be >= 0$"):
            check_real(bad, "x must be >= 0", low=0)
    with pytest.raises(SettingsError):
        check_real(0, "x", low=0, low_open=True)
    with pytest.raises(SettingsError):
        check_real(1, "x", high=1, high_open=True)


def test_check_real_with_infinities_allowed_still_refuses_nan():
    assert check_real(math.inf, "gap", low=0, low_open=True, finite=False) == math.inf
    with pytest.raises(SettingsError, match="gap"):
        check_real(math.nan, "gap", low=0, low_open=True, finite=False)


def test_check_real_numpy_switch():
    with pytest.raises(SettingsError):
        check_real(np.float32(1), "x")
    assert check_real(np.float32(1), "x", numpy=True) == 1


def test_check_bool():
    assert check_bool(True, "b") is True and check_bool(np.bool_(False), "b") == np.False_
    for bad in (0, 1, "yes", None):
        with pytest.raises(SettingsError, match="^flag must be True or False$"):
            check_bool(bad, "flag must be True or False")


def test_check_choice_is_the_one_of_errors():
    assert checks.check_choice is errors.check_choice
    assert check_choice("a", ("a", "b"), "kind", "a or b") == "a"
    with pytest.raises(SettingsError, match=r"^<settings>: kind must be one of \['a', 'b'\], got 'c'; fix: a or b$"):
        check_choice("c", ("a", "b"), "kind", "a or b")


def test_check_array_converts_and_checks_the_shape():
    out = check_array([[1, 2], [3, 4]], "bad", shape=(None, 2))
    assert out.dtype == np.float64 and out.shape == (2, 2)
    given = np.ones(3)
    assert check_array(given, "bad") is given and check_array(given, "bad", copy=True) is not given
    with pytest.raises(SettingsError, match=r"^shape \(3,\)$"):
        check_array(given, "values", shape_message=lambda a: f"shape {a.shape}", shape=(None, 2))
    with pytest.raises(SettingsError, match="^values$"):
        check_array(given, "values", ndim=2)
    with pytest.raises(SettingsError, match="^empty$"):
        check_array([], "values", shape_message="empty", nonempty=True)


def test_check_array_refuses_nan_inf_and_negatives_with_the_callers_message_and_type():
    with pytest.raises(RobotError, match=r"^got \[1.0, nan\]$"):
        check_array([1, np.nan], lambda a: f"got {a.tolist()}", error=RobotError)
    with pytest.raises(SettingsError, match="finite"):
        check_array([np.inf], "finite")
    assert check_array([np.inf], "x", finite=False)[0] == np.inf
    with pytest.raises(SettingsError, match="negative"):
        check_array([-1.0], "negative", nonnegative=True)


def test_check_array_not_numeric():
    with pytest.raises(SettingsError, match="^not numeric$"):
        check_array(["a"], "values", type_message="not numeric")
    with pytest.raises(ValueError):
        check_array(["a"], "values")  # without a type message, numpy's own error
