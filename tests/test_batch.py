"""run_batch against mjdob.run over the whole registry: a batch of one and every member
of a mixed batch match the generic loop of the same scenario (states within the
tolerance tests/equivalence.py derives, same status, rows and event ticks); grouping, order, recording options."""
import dataclasses

import numpy as np
import pytest

import mjdob
from mjdob.batch import group_key
from mjdob.scenarios import names
from equivalence import assert_same_run

#: horizons that keep each plant's case to about a second
SHORT = {"hvac": 600.0, "amb": 0.03, "ucat": 3.0}


def short(name: str, *overrides: str):
    sc = mjdob.get_scenario(name)
    return mjdob.apply_overrides(sc, [f"horizon={SHORT[sc.plant]}", *overrides])


@pytest.mark.parametrize("name", names())
def test_batch_of_one_matches_run(name):
    sc = short(name)
    (got,) = mjdob.run_batch([sc])
    assert_same_run(got, mjdob.run(sc, engine="numpy"))


def _mixed(name: str) -> list:
    """Three members of one group that differ in seed, mismatch, gains and noise."""
    sc = short(name)
    poles = [p * f for p, f in zip(sc.observer.poles, (1.3, 1.1, 1.2, 1.05))]
    variants = [[], [f"seed={sc.seed + 7}", f"mismatch.{_float_param(sc)}=0.1"],
                [f"observer.poles={poles}" if poles else "seed=3", "seed=11"]]
    return [mjdob.apply_overrides(sc, v) for v in variants]


def _float_param(sc) -> str:
    return next(f.name for f in dataclasses.fields(sc.params)
                if isinstance(getattr(sc.params, f.name), float)
                and getattr(sc.params, f.name) != 0.0)


@pytest.mark.parametrize("name", ["hvac-paper", "amb-paper", "ucat-paper", "ucat-paper-events"])
def test_every_member_of_a_mixed_batch_matches_its_own_run(name):
    scs = _mixed(name)
    assert len({group_key(sc) for sc in scs}) == 1  # one lockstep group
    results = mjdob.run_batch(scs)
    for sc, got in zip(scs, results):
        assert_same_run(got, mjdob.run(sc, engine="numpy"))
    # and the members really differ (a batch that copied member 0 would fail above)
    assert not np.array_equal(results[0].x, results[1].x)


def test_results_come_back_in_input_order_across_groups():
    scs = [short("ucat-paper"), short("hvac-paper"), short("ucat-paper", "seed=5")]
    results = mjdob.run_batch(scs)
    assert [r.spec["plant"] for r in results] == ["ucat", "hvac", "ucat"]
    assert [r.spec["seed"] for r in results] == [0, 0, 5]


def test_record_every_keeps_every_kth_tick_and_the_last():
    sc = short("ucat-paper-nodob")
    full = mjdob.run(sc, engine="numpy")
    (thin,) = mjdob.run_batch([sc], record_every=7)
    ticks = np.append(np.arange(0, len(full.t), 7), len(full.t) - 1)
    ticks = np.unique(ticks)
    assert np.array_equal(thin.t, full.t[ticks])
    assert np.allclose(thin.x, full.x[ticks], rtol=1e-9, atol=1e-12)
    # a thinned record still counts every event (each row counts those since the last)
    assert thin.metrics["n_events"] == full.metrics["n_events"] > 0


def test_metrics_only_keeps_status_and_metrics_not_rows():
    sc = short("amb-paper")
    (res,) = mjdob.run_batch([sc], metrics_only=True)
    assert res.status == "ok" and len(res.t) == 0
    want = mjdob.run(sc, engine="numpy").metrics
    assert np.allclose(res.metrics["rms_tracking_error"], want["rms_tracking_error"],
                       rtol=1e-9)


def test_bad_items_are_refused_with_one_line():
    with pytest.raises(mjdob.ConfigError, match="item 1 is a str"):
        mjdob.run_batch([short("hvac-paper"), "hvac-paper"])
    with pytest.raises(mjdob.ConfigError, match="record_every"):
        mjdob.run_batch([short("hvac-paper")], record_every=0)


@pytest.mark.parametrize("name", ["hvac-paper", "amb-unbalance", "ucat-paper-events"])
def test_the_batch_path_is_bit_for_bit_deterministic(name):
    scs = _mixed(name)
    a, b = mjdob.run_batch(scs), mjdob.run_batch(scs)
    for ra, rb in zip(a, b):
        assert ra.status == rb.status
        for key, arr in ra.arrays.items():
            assert np.array_equal(arr, rb.arrays[key], equal_nan=True), key


def test_engine_numpy_runs_a_large_group_in_numpy_lockstep(monkeypatch):
    """engine='numpy' with >= MIN_NUMPY_BATCH members takes batch_loop, member for member
    the same as the generic loop."""
    import mjdob.batch as batch
    import mjdob.batch_loop as batch_loop
    calls = []
    real = batch_loop.run_loop_batch
    monkeypatch.setattr(batch_loop, "run_loop_batch",
                        lambda scs, parts, **kw: calls.append(len(scs)) or real(scs, parts, **kw))
    sc = short("ucat-paper-events")
    scs = [mjdob.apply_overrides(sc, [f"seed={i}"]) for i in range(batch.MIN_NUMPY_BATCH)]
    results = mjdob.run_batch(scs, engine="numpy")
    assert calls == [len(scs)]
    for s, got in zip(scs[:2], results[:2]):
        assert_same_run(got, mjdob.run(s, engine="numpy"))
