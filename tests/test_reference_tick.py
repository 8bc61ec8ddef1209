"""The shared ticks of issue 24 for references and conditioning, as plain Python and
jitted, against the numpy classes they were packed from: the pose references' rows
(mjdob/reference_tick.py) against references.Transfer and references.Circle at times in
every piece (before, inside and after each quintic, on the circle), and observer
conditioning (controllers/conditioning_tick.py) against Conditioned.condition. Both are
the same operations in the same order, so the comparison is exact."""
import math

import numpy as np
import pytest

from mjdob import reference_tick
from mjdob.controllers import conditioning_tick
from mjdob.controllers.conditioning import Conditioned
from mjdob.references import Circle, CircleParams, Transfer, TransferParams

TRANSFERS = [TransferParams(),   # the defaults: held start, turn, move, circle
             TransferParams((-4.0, 4.0, 0.0), 2.0, (0.0, 0.0), 0.08, 3.565623693080534,
                            math.pi / 2, 10.0, 0.0, 40.0),
             TransferParams((3.0, -1.0, 2.5), 1.5, (0.5, -0.5), -0.1, 0.3, -math.pi / 2,
                            4.0, 2.0, 12.0)]   # clockwise, a late move, a wrapped heading
CIRCLES = [CircleParams(), CircleParams(1.5, 0.3, 0.1, (0.5, -0.5), 0.2, -1.0, 3.0)]


def _times(duration):
    return np.concatenate([np.linspace(0.0, duration + 20.0, 301), [duration, 2.0, 4.0,
                                                                     8.0, 10.0, 12.0]])


def _pose_rows():
    yield "plain", reference_tick.pose_rows
    pytest.importorskip("numba")
    from mjdob.kernels import ticks
    yield "jitted", ticks.pose_rows


@pytest.mark.parametrize("how", ["plain", "jitted"])
def test_pose_rows_are_the_references_rows(how):
    rows = dict(_pose_rows())
    if how not in rows:
        pytest.skip("numba not installed")
    refs = [Transfer(p) for p in TRANSFERS] + [Circle(p) for p in CIRCLES]
    P = reference_tick.pack(refs)
    R = np.empty((3, 3))
    for b, ref in enumerate(refs):
        horizon = getattr(ref.p, "duration", getattr(ref.p, "psi_duration", 0.0))
        for t in _times(horizon):
            rows[how](P, b, float(t), R)
            want = ref.derivatives(float(t), 2)
            assert np.array_equal(R, want), (how, b, t, R - want)


def _condition():
    yield "plain", conditioning_tick.condition_command
    pytest.importorskip("numba")
    from mjdob.kernels import ticks
    yield "jitted", ticks.condition_command


@pytest.mark.parametrize("how", ["plain", "jitted"])
@pytest.mark.parametrize("du_max", [(np.inf,) * 3, (4.0, np.inf, 0.5), (2.0, 2.0, 1.0)])
def test_condition_command_is_conditioned(how, du_max):
    fns = dict(_condition())
    if how not in fns:
        pytest.skip("numba not installed")
    rng = np.random.default_rng(5)
    u_max = np.array([3.6, 3.6, 0.72])
    ref = Conditioned(None, u_max, du_max)
    ref.u_prev, ref.t_prev = None, 0.0
    rate = bool(np.any(np.isfinite(du_max)))
    c_prev, T = np.zeros(3), 0.01
    for k in range(200):
        t = k * T
        u = rng.normal(0.0, 3.0, 3) * np.array([1.0, 1.0, 0.2])
        if k == 50:
            u[1] = np.nan
        want = ref.condition(t, u)
        ref.u_prev, ref.t_prev = want, t
        got = u.copy()
        fns[how](got, u_max, np.asarray(du_max, float), rate, k == 0, c_prev,
                 t - (k - 1) * T)
        assert np.array_equal(got, want, equal_nan=True), (k, got, want)
        c_prev = got
        if k == 50:   # a NaN command stays NaN (the loop reports it), then restarts
            c_prev = np.zeros(3)
            ref.u_prev = c_prev.copy()
