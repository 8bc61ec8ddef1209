"""The compiled OU recursion (mjdob/kernels/filters.py) is scipy.signal.lfilter's (the same
operations in the same order: the same bits, unless one of the two builds fuses a multiply
and add), and the OU term falls back to lfilter where numba cannot run."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import lfilter

from mjdob import disturbances
from mjdob.kernels import filters, jitcache


def _lfilter(white, a, b):
    out = np.empty_like(white)
    out[0] = white[0]
    if len(white) > 1:
        out[1:] = lfilter([b], [1.0, -a], white[1:], axis=0, zi=(a * white[0])[None, :])[0]
    return out


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 400), ch=st.integers(1, 4), a=st.floats(-0.999, 0.999),
       b=st.floats(1e-6, 10.0), seed=st.integers(0, 2**32 - 1))
def test_the_compiled_recursion_is_lfilter_s(n, ch, a, b, seed):
    """Within what one fused multiply-add per step can change: a rounding u of the step's
    terms, carried on with gain 1 / (1 - |a|), for n steps (4x of that)."""
    white = np.random.default_rng(seed).standard_normal((n, ch))
    got, want = filters.first_order(white, a, b), _lfilter(white, a, b)
    scale = np.max(np.abs(want)) + b * np.max(np.abs(white))
    tol = 4 * n * np.finfo(float).eps * scale / (1 - abs(a))
    np.testing.assert_allclose(got, want, rtol=0, atol=tol)


def test_the_recursion_is_the_stationary_ou_formula():
    """Independent of both implementations: out[k] against the closed form
    a^k w0 + sum_j a^(k-j) b w_j on a short sequence (rounding only)."""
    white = np.random.default_rng(3).standard_normal((30, 2))
    a, b = 0.9, 0.3
    out = filters.first_order(white, a, b)
    for k in range(30):
        want = a**k * white[0] + sum(a**(k - j) * b * white[j] for j in range(1, k + 1))
        np.testing.assert_allclose(out[k], want, rtol=1e-12, atol=1e-14)


def test_without_numba_the_ou_term_uses_lfilter(monkeypatch):
    white = np.random.default_rng(5).standard_normal((500, 3))

    def unavailable(*args):
        raise jitcache.KernelUnavailable("numba is broken here")
    monkeypatch.setattr(filters, "first_order", unavailable)
    assert np.array_equal(disturbances._ou_recursion(white, 0.95, 0.2),
                          _lfilter(white, 0.95, 0.2))   # it is lfilter: the same bits


@pytest.mark.parametrize("n", [1, 2])
def test_short_sequences(n):
    white = np.arange(3.0 * n).reshape(n, 3)
    np.testing.assert_allclose(disturbances._ou_recursion(white, 0.5, 2.0),
                               _lfilter(white, 0.5, 2.0), rtol=1e-15, atol=0)
