"""run_batch(metrics_only=True) runs a large group in smaller calls (bounded peak memory,
issue 24): the split changes no number."""
from __future__ import annotations

import json

import mjdob
from mjdob import batch


def _members(n: int) -> list:
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), ["horizon=1.0"])
    return [mjdob.apply_overrides(sc, [f"seed={i}", f"mismatch.m={0.01 * i - 0.05}"])
            for i in range(n)]


def test_metrics_only_splits_a_group_into_calls_and_gives_the_same_numbers(monkeypatch):
    members = _members(24)
    whole = mjdob.run_batch(members, metrics_only=True)
    calls = []
    real = batch._run_group

    def spy(scs, *args):
        calls.append(len(scs))
        return real(scs, *args)
    monkeypatch.setattr(batch, "_run_group", spy)
    sc = members[0]
    per_member = ((sc.n_ticks + 1) // sc.record_every + 2) * 8 * 64
    monkeypatch.setattr(batch, "MAX_METRICS_RECORD_BYTES", 10 * per_member)
    split = mjdob.run_batch(members, metrics_only=True)
    assert calls == [10, 10, 4]
    assert [json.dumps(r.metrics, sort_keys=True) for r in split] == \
        [json.dumps(r.metrics, sort_keys=True) for r in whole]
    assert [r.status for r in split] == [r.status for r in whole]
    calls.clear()
    full = mjdob.run_batch(members[:12])          # full records: the larger limit
    assert calls == [12] and all(len(r.t) == sc.n_ticks + 1 for r in full)
