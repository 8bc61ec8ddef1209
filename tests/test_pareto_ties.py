"""The Pareto front of events.pareto with ties (issue 23, item 8, class 2). The rule
(events.pareto's docstring): a row is on the front unless another row has fewer or equal
events *and* a smaller or equal error, one of them strictly. So duplicates are both on
the front, a row equal to another in one objective and worse in the other is off, and a
failed run (no numbers) is never on it nor dominates. The batch is replaced by stand-in
results whose event counts and RMS errors are chosen here; the expected flags are the
rule applied by hand."""
from types import SimpleNamespace

import numpy as np
import pytest

import mjdob
from mjdob import batch, events


def stand_in(n_events, rms=None):
    """A result with ``n_events`` events and an RMS position error ``rms`` (m) over the
    second half (both outputs off by rms / sqrt(2)); None: a failed run."""
    if n_events is None:
        return SimpleNamespace(ok=False)
    t = np.linspace(0.0, 1.0, 5)
    ev = np.zeros(5)
    ev[1] = n_events
    z = np.zeros((5, 3))
    z[:, :2] = rms / np.sqrt(2.0)
    return SimpleNamespace(ok=True, t=t, z=z, y_ref=np.zeros((5, 3)), event=ev)


def front(monkeypatch, points):
    """pareto over len(points) eps values and one K, the runs replaced by ``points``."""
    monkeypatch.setattr(batch, "run_batch", lambda scs: [stand_in(*p) for p in points])
    rows = events.pareto(mjdob.get_scenario("ucat-paper"),
                         [0.01 * (i + 1) for i in range(len(points))], [2.0])
    for r, p in zip(rows, points):
        assert (r["n_events"], r["tracking"] is None) == (p[0], p[0] is None)
        if p[0] is not None:
            assert r["tracking"] == pytest.approx(p[1], rel=1e-12)
    return [r["pareto"] for r in rows]


def test_duplicates_are_both_on_the_front(monkeypatch):
    assert front(monkeypatch, [(5, 0.25), (5, 0.25)]) == [True, True]
    assert front(monkeypatch, [(5, 0.25), (5, 0.25), (3, 0.5)]) == [True, True, True]
    # duplicates dominated by a third row are both off
    assert front(monkeypatch, [(5, 0.25), (5, 0.25), (4, 0.125)]) == [False, False, True]


def test_equal_in_one_objective_the_worse_other_loses(monkeypatch):
    # same events, larger error: off; same error, more events: off
    assert front(monkeypatch, [(5, 0.25), (5, 0.5)]) == [True, False]
    assert front(monkeypatch, [(5, 0.25), (7, 0.25)]) == [True, False]
    # one ulp is enough
    assert front(monkeypatch, [(5, 0.25), (5, np.nextafter(0.25, 1.0))]) == [True, False]


def test_a_trade_off_keeps_both_and_strict_dominance_removes(monkeypatch):
    assert front(monkeypatch, [(3, 0.5), (8, 0.125), (8, 0.5), (2, 1.0)]) == \
        [True, True, False, True]


def test_failed_runs_are_off_the_front_and_dominate_nothing(monkeypatch):
    assert front(monkeypatch, [(None,), (5, 0.25), (None,)]) == [False, True, False]
    assert front(monkeypatch, [(None,)]) == [False]
