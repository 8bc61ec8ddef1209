"""Run a group of members through a compiled kernel, chunk by chunk, and return Results.

The driver owns everything that is the same for every plant: disturbance and noise
blocks (the seeded streams of the generic loop), the recorded d and d_dot columns,
progress, and turning a member's rows, status and failure into a :class:`Result`.
"""
from __future__ import annotations

import numpy as np

from ..results import Result, versions
from .base import OK, Recording, timer_off

#: bytes of disturbance block per chunk, all members together
CHUNK_BYTES = 32 * 2**20


def _sizes(signals) -> dict[str, int]:
    return {k: len(s) for k, s in signals.items() if k not in ("t", "event")}


def _noise_std(scenario, p: int) -> np.ndarray:
    noise = np.asarray(scenario.noise, dtype=float)
    return np.broadcast_to(noise, (p,)) if noise.size else np.zeros(p)


def run_group(module, parts: list, scenarios: list, every: int = 1, progress=None,
              signals=None) -> list[Result]:
    """Every member of one group through ``module``'s kernel; see :mod:`.base`."""
    from ..loop_parts import signals_of
    sc0 = scenarios[0]
    B, sub, n_ticks = len(scenarios), sc0.substeps, sc0.n_ticks + 1
    sig = signals or signals_of(parts[0], sc0)
    rec = Recording(B, n_ticks, every, _sizes(sig))
    p, nd = len(sig["y"]), len(sig["d"])
    stds = [_noise_std(sc, p) for sc in scenarios]
    chunk = max(1, min(n_ticks, CHUNK_BYTES // max(1, 8 * B * sub * max(nd, 1))))
    group = module.Group(parts, scenarios)
    try:
        for k0 in range(0, n_ticks, chunk):
            k1 = min(n_ticks, k0 + chunk)
            D = np.stack([pt.disturbances.block(k0 * sub, (k1 - k0) * sub) for pt in parts])
            N = np.stack([_noise_block(pt, std, k1 - k0) for pt, std in zip(parts, stds)])
            with timer_off():   # MuJoCo's stage timer: ~1 us of a 1.2-us mj_step
                group.run(k0, k1, D, N, rec)
            _fill_d(rec, parts, D, k0, k1, sub, sc0.dt_control)
            if progress is not None:
                progress(k1, n_ticks)
            if not np.any(group.status == OK):
                break
        return [_result(rec, b, group, sc, sig) for b, sc in enumerate(scenarios)]
    finally:
        group.close()


def _noise_block(part, std: np.ndarray, count: int) -> np.ndarray:
    """Sensor noise of ``count`` ticks: the generic loop draws ``standard_normal(p)`` per
    tick from the same generator, which is the same stream as one (count, p) draw."""
    if not np.any(std):
        return np.zeros((count, len(std)))
    return std * part.noise_rng.standard_normal((count, len(std)))


def _fill_d(rec: Recording, parts, D: np.ndarray, k0: int, k1: int, sub: int,
            T: float) -> None:
    """d at each kept tick is the value over its first physics step; d_dot the analytic
    derivative at the tick time ``k * T`` (as the generic loop computes both)."""
    rows = rec.row_of[k0:k1]
    keep = rows >= 0
    ticks, rows = np.arange(k0, k1)[keep], rows[keep]
    if len(ticks) and ticks[-1] - ticks[0] == len(ticks) - 1:  # every tick kept: slices,
        rows = slice(rows[0], rows[-1] + 1)                  # far cheaper than an index
        rec["d"][:, rows] = D[:, (ticks[0] - k0) * sub:(ticks[-1] - k0) * sub + 1:sub]
    else:
        rec["d"][:, rows] = D[:, (ticks - k0) * sub]
    for b, pt in enumerate(parts):
        rec["d_dot"][b, rows] = pt.disturbances.derivative_block(ticks * T)


def _result(rec: Recording, b: int, group, scenario, sig) -> Result:
    n = int(np.searchsorted(rec.ticks, group.ticks[b]))  # rows whose tick was reached
    # views (contiguous: member b's rows are one block), not copies of the whole record
    arrays = {k: v[b, :n] for k, v in rec.arrays.items()}
    status = "ok" if group.status[b] == OK else "failed"
    failure = "" if status == "ok" else group.failure_text(b)
    res = Result(arrays=arrays, signals=sig, spec=scenario.to_dict(), status=status,
                 failure=failure, versions=versions(),
                 engine=getattr(group, "engine", "kernel"))
    from ..metrics import compute_all
    res.metrics = compute_all(res)
    return res
