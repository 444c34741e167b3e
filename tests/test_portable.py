"""eospp.portable: numpy's functions to within a few ulp, their special values, and one
result whichever path computes it (the vectorised array loops, the ufuncs, the scalars that
compiled code calls)."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from eospp import portable

RNG = np.random.default_rng(7)


def _ulps(got: np.ndarray, want: np.ndarray) -> float:
    """Largest difference in units of the last place of the reference."""
    finite = np.isfinite(want)
    scale = np.spacing(np.maximum(np.abs(want[finite]), np.finfo(float).tiny))
    return float(np.max(np.abs(got[finite] - want[finite]) / scale, initial=0.0))


UNARY = {  # name: (arguments, ulp bound against numpy)
    "exp": (np.concatenate([RNG.uniform(-30, 30, 50_000), RNG.uniform(-745, 709, 20_000),
                            RNG.uniform(-1e-9, 1e-9, 1_000)]), 2),
    "log": (np.concatenate([RNG.uniform(0, 100, 50_000), 10 ** RNG.uniform(-300, 300, 20_000),
                            RNG.uniform(0.99, 1.01, 10_000)]), 2),
    "log1p": (np.concatenate([RNG.uniform(-0.9999, 50, 50_000), RNG.uniform(-1e-12, 1e-12, 1_000),
                              -RNG.random(20_000)]), 4),
    "sin": (np.concatenate([RNG.uniform(-20, 20, 50_000), RNG.uniform(-1e-7, 1e-7, 1_000)]), 2),
    "cos": (RNG.uniform(-20, 20, 50_000), 2),
    "arcsin": (RNG.uniform(-1, 1, 50_000), 4),
    "arccos": (RNG.uniform(-1, 1, 50_000), 4),
}


@pytest.mark.parametrize("name", sorted(UNARY))
def test_a_function_is_numpys_to_a_few_ulp(name: str) -> None:
    x, bound = UNARY[name]
    assert _ulps(getattr(portable, name)(x), getattr(np, name)(x)) <= bound


def test_arctan2_is_numpys_to_a_few_ulp() -> None:
    y = RNG.normal(size=50_000) * 10 ** RNG.uniform(-6, 6, 50_000)
    x = RNG.normal(size=50_000) * 10 ** RNG.uniform(-6, 6, 50_000)
    assert _ulps(portable.arctan2(y, x), np.arctan2(y, x)) <= 4


def test_logaddexp_is_numpys_to_a_few_ulp_of_its_larger_argument() -> None:
    a, b = RNG.uniform(-50, 50, (2, 50_000))
    got, want = portable.logaddexp(a, b), np.logaddexp(a, b)
    scale = np.spacing(np.maximum(np.abs(a), np.abs(b)))
    assert np.max(np.abs(got - want) / scale) <= 4


SPECIAL = [0.0, -0.0, 1.0, -1.0, 2.0, -2.0, 0.5, np.inf, -np.inf, np.nan, 5e-324, -5e-324,
           1e-310, 1e308, -1e308, 709.78, 709.79, -745.13, -745.14, 1e-20, -1e-20,
           np.pi, np.pi / 2, 3 * np.pi / 2, -np.pi / 2, 2 * np.pi, 100 * np.pi]  # near the zeros


@pytest.mark.parametrize("name", ["exp", "log", "log1p", "sin", "cos", "arcsin", "arccos"])
def test_special_values_are_numpys(name: str) -> None:
    x = np.array(SPECIAL)
    with np.errstate(all="ignore"):
        got, want = getattr(portable, name)(x), getattr(np, name)(x)
    if name in ("sin", "cos"):  # beyond 2**19 π/2 the reduction loses accuracy, by design
        keep = np.abs(x) < 1e6
        got, want = got[keep], want[keep]
    assert np.array_equal(np.isnan(got), np.isnan(want))
    ok = ~np.isnan(want)
    assert np.allclose(got[ok], want[ok], rtol=4e-16, atol=0.0)
    zero = want[ok] == 0  # the sign of a zero result, as numpy gives it (log1p(-0.0) = -0.0)
    assert np.array_equal(np.signbit(got[ok][zero]), np.signbit(want[ok][zero]))


@pytest.mark.parametrize("name", ["arctan2", "logaddexp"])
def test_binary_special_values_are_numpys(name: str) -> None:
    values = np.array([0.0, -0.0, 1.0, -1.0, np.inf, -np.inf, np.nan])
    a, b = np.meshgrid(values, values)
    with np.errstate(all="ignore"):
        got, want = getattr(portable, name)(a, b), getattr(np, name)(a, b)
    assert np.array_equal(np.isnan(got), np.isnan(want))
    ok = ~np.isnan(want)
    assert np.allclose(got[ok], want[ok], rtol=4e-16, atol=0.0)
    assert np.array_equal(np.signbit(got[ok]), np.signbit(want[ok]))


def test_sin_and_cos_of_huge_arguments_stay_in_range() -> None:
    x = np.array([1e10, -3e15, 1e300, -1e308])
    s, c = portable.sin(x), portable.cos(x)
    assert np.all(np.abs(s) <= 1.0) and np.all(np.abs(c) <= 1.0)
    assert np.allclose(s * s + c * c, 1.0, rtol=1e-15)


@pytest.mark.parametrize("name", ["exp", "log1p"])
def test_the_vectorised_array_path_is_the_scalar_path(name: str) -> None:
    x = np.concatenate([UNARY[name][0], SPECIAL, -1 - np.array([0.0, 1e-300]), [-1 + 1e-17]])
    scalar = getattr(portable, f"_{name}_ufunc")
    with np.errstate(all="ignore"):
        want = scalar(x)
        got = getattr(portable, name)(x)
        in_place = x.copy()
        getattr(portable, name)(in_place, out=in_place)
        strided = getattr(portable, name)(np.repeat(x, 2)[::2])
    assert np.array_equal(got, want, equal_nan=True)
    assert np.array_equal(in_place, want, equal_nan=True)
    assert np.array_equal(strided, want, equal_nan=True)


def test_the_ufuncs_take_scalars_broadcast_and_write_out() -> None:
    assert portable.cos(0.0) == 1.0 and isinstance(portable.exp(0.0), float)
    out = np.empty((2, 3))
    portable.arctan2(np.ones((2, 1)), np.array([1.0, -1.0, 0.0]), out=out)
    assert np.allclose(out, np.arctan2(np.ones((2, 1)), np.array([1.0, -1.0, 0.0])))
    assert portable.log1p([0.0, 1.0]).tolist() == [0.0, float(portable.log(2.0))]


@njit
def _compiled_sincos(x):
    s, c = portable.sincos(x)
    return s, c, portable.exp_scalar(x), portable.atan2_scalar(x, 1.0)


def test_compiled_code_gets_the_ufuncs_results() -> None:
    for x in (0.3, -2.5, 7.0, 700.5, 1e5):
        s, c, e, a = _compiled_sincos(x)
        with np.errstate(over="ignore"):
            assert (s, c, e, a) == (portable.sin(x), portable.cos(x), portable.exp(x),
                                    portable.arctan2(x, 1.0))
