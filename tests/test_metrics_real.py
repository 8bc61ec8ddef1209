"""Every metric of mjdob/metrics.py on real runs, against an independent computation here:
AMB with the order-2 BDO (w_hat has the columns w, w'; only the first estimates w), HVAC
with a thinned record (rows 10 s apart on a 0.1-s loop) and time at the lower input
limit, U-CAT with events. Columns are taken by label, windows by their own masks."""
import numpy as np
import pytest

import mjdob
from mjdob import metrics


def scenario(name, horizon, *sets):
    return mjdob.apply_overrides(mjdob.get_scenario(name), [f"horizon={horizon}", *sets])


@pytest.fixture(scope="module")
def runs():
    out = {
        "amb": mjdob.run(scenario("amb-paper", 0.3)),
        "hvac": mjdob.run(scenario("hvac-paper-nodob", 3600.0)),
        "hvac-eso": mjdob.run(scenario("hvac-paper", 3600.0)),
        "ucat": mjdob.run(scenario("ucat-paper-events", 15.0)),
    }
    for res in out.values():
        assert res.ok, res.failure
    return out


def weights(res):
    """Seconds each row stands for: the time to the next row (input held), one period
    after the last."""
    T = res.spec["dt_control"]
    t = res.t
    return np.r_[t[1:] - t[:-1], T]


def expected(res, lo=None, hi=None):
    t = res.t
    m = np.ones(len(t), bool)
    if lo is not None:
        m &= t >= lo - 1e-9
    if hi is not None:
        m &= t <= hi + 1e-9
    wt = weights(res)[m]
    labels_z = res.signals["z"].labels
    e = np.column_stack([res.column("z", lab) - res.column("y_ref", lab + "_ref")
                         if lab + "_ref" in res.signals["y_ref"].labels else
                         res.arrays["z"][:, i] - res.arrays["y_ref"][:, i]
                         for i, lab in enumerate(labels_z)])[m]
    w_labels = res.signals["w"].labels
    out = {
        "rms_tracking_error": np.sqrt(np.sum(e ** 2, 0) / m.sum()),
        "iae_tracking_error": np.sum(np.abs(e) * wt[:, None], 0),
        "control_energy": np.sum(res.u[m] ** 2 * wt[:, None], 0),
        "peak_input": np.abs(res.u[m]).max(0),
        "time_saturated": np.sum((res.saturated[m] > 0) * wt[:, None], 0),
        "n_events": int(np.sum(res.event[m])),
    }
    if res.w_hat.shape[1]:
        # the BDO labels its estimates "w_hat", "w_hat'", the ESO its states "w", "w'"
        hat = res.signals["w_hat"].labels
        w_hat = np.column_stack([res.column("w_hat", f"{lab}_hat" if f"{lab}_hat" in hat
                                            else lab) for lab in w_labels])
        out["rms_estimation_error"] = np.sqrt(np.mean((w_hat[m] - res.w[m]) ** 2, 0))
    return out


@pytest.mark.parametrize("name", ["amb", "hvac", "hvac-eso", "ucat"])
def test_every_metric_on_a_real_run(runs, name):
    res = runs[name]
    t = res.t
    windows = [(None, None), (t[len(t) // 3], None), (None, t[len(t) // 2]),
               (t[len(t) // 4], t[3 * len(t) // 4])]
    assert set(metrics.ALL) >= set(expected(res)) - {"rms_estimation_error"}
    for lo, hi in windows:
        want = expected(res, lo, hi)
        for key, fn in metrics.ALL.items():
            got = fn(res, t_from=lo, t_to=hi)
            if key not in want:          # no observer estimate of w
                assert np.all(np.isnan(got)), key
                continue
            np.testing.assert_allclose(got, want[key], rtol=1e-10, atol=1e-300,
                                       err_msg=f"{name} {key} window {lo}..{hi}")
    # the summary written with the result is every metric over the whole run
    summary = metrics.compute_all(res)
    assert set(summary) == set(metrics.ALL)
    for key, value in expected(res).items():
        np.testing.assert_allclose(summary[key], value, rtol=1e-10)
        np.testing.assert_allclose(res.metrics[key], value, rtol=1e-10)


def test_the_real_runs_exercise_every_metric(runs):
    """Guards the test above against trivial inputs: thinned rows, saturation, events, an
    estimate with more columns than w, nonzero errors."""
    hv, amb, uc = runs["hvac"], runs["amb"], runs["ucat"]
    assert np.all(np.diff(hv.t) == pytest.approx(10.0)) and hv.spec["dt_control"] == 0.1
    assert 0 < metrics.time_saturated(hv)[0] <= 3600.0 + 0.1
    assert amb.w_hat.shape[1] == 2 and amb.w.shape[1] == 1
    # w' is not an estimate of w: the wrong column would give another number
    wrong = np.sqrt(np.mean((amb.w_hat[:, 1] - amb.w[:, 0]) ** 2))
    assert abs(wrong - metrics.rms_estimation_error(amb)[0]) > 0.1
    assert metrics.n_events(uc) >= 3
    assert np.all(metrics.rms_tracking_error(amb) > 0)
