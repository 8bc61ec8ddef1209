"""One rule for "this path reproduces the reference loop": a tolerance the run derives.

Two implementations of the same tick (a compiled kernel, the numpy lockstep loop, the
generic loop) round differently, and the closed loop amplifies those last bits over the
run by an amount that is a property of the scenario (HVAC amplifies them a thousandfold
over 30 min; AMB and U-CAT hardly at all), not of the machine. So the tolerance is
measured, not written down:

* each implementation makes at most a few roundings of relative size u = 2^-53 per
  physics step, and in the worst case they add up over the run's N physics steps: a
  persistent relative error of at most ``delta = max(1e-12, N u)`` in the dynamics;
* a persistent relative error of that size is what the reference loop sees when every
  parameter is off by +-delta (alternating signs), on the plant's side (the true
  parameters) and on the belief side (the nominal ones the observer and controller are
  designed from and run on; with a delayed or rate-limited loop the belief side's
  rounding is what shows): its spread from the reference, per recorded column, is the
  run's own sensitivity to rounding of that size;
* the tolerance is MARGIN times that spread (one nudged run understates a spread), plus
  a floor of FLOOR times the column's scale for a column the nudge does not reach.

Status, failure text, row count, event ticks and saturation flags are compared exactly.
"""
from __future__ import annotations

import dataclasses

import numpy as np

import mjdob
from mjdob.scenario import from_spec

U = 2.0 ** -53
#: tolerance = MARGIN x the nudged run's spread (+ FLOOR x scale)
MARGIN = 4.0
FLOOR = 1e-12
#: compared exactly (integers, flags)
EXACT = ("event", "saturated")


def nudge_size(sc) -> float:
    """``max(1e-12, N u)`` for the scenario's N physics steps (see the module)."""
    return max(1e-12, sc.n_ticks * sc.substeps * U)


def nudged(sc, delta: float):
    """``sc`` with every nonzero float parameter off by +-delta relative (in turn): the
    nominal one by (1 + s delta), the true one by (1 - s delta), s = +-1 alternating."""
    sets, sign = [], 1.0
    for f in dataclasses.fields(sc.params):
        v = getattr(sc.params, f.name)
        if isinstance(v, float) and v != 0.0:
            m = sc.mismatch.get(f.name, 0.0)
            nominal = 1.0 + sign * delta
            sets.append(f"params.{f.name}={v * nominal!r}")
            sets.append(f"mismatch.{f.name}={(1.0 + m) * (1.0 - sign * delta) / nominal - 1.0!r}")
            sign = -sign
    return mjdob.apply_overrides(sc, sets)


def _columns(a: np.ndarray) -> np.ndarray:
    """(rows, columns) view of a recorded array (a 1-D array is one column)."""
    a = np.asarray(a, float)
    return a.reshape(a.shape[0], -1) if a.ndim > 1 else a.reshape(-1, 1)


def _max_abs(a: np.ndarray) -> np.ndarray:
    """Per column, the largest finite |value| (0 for a column with none)."""
    a = np.where(np.isfinite(a), np.abs(a), 0.0)
    return a.max(axis=0) if a.size else np.zeros(a.shape[1:])


def reference(sc):
    """The reference loop's run of ``sc``."""
    return mjdob.run(sc, engine="numpy")


def tolerances(ref, sc=None, runner=reference) -> dict[str, np.ndarray]:
    """{array: per-column absolute tolerance} for comparisons with ``ref``, the result of
    ``runner(sc)`` (``sc`` by default the scenario ``ref.spec`` names; ``runner`` runs
    the nudged scenario the same way, e.g. with a test's own controller)."""
    sc = sc if sc is not None else from_spec(ref.spec)
    other = runner(nudged(sc, nudge_size(sc)))
    n = min(len(ref.t), len(other.t))   # a failing run may stop at another tick
    tols = {}
    for name, want in ref.arrays.items():
        if name in EXACT or np.asarray(want).size == 0:
            continue
        w, o = _columns(want)[:n], _columns(other.arrays[name])[:n]
        spread = _max_abs(np.where(np.isnan(w) & np.isnan(o), 0.0, o - w))
        tols[name] = MARGIN * spread + FLOOR * _max_abs(_columns(want))
    return tols


def differences(got, ref, sc=None, runner=reference) -> list[str]:
    """Why ``got`` does not reproduce the reference result ``ref`` (empty: it does)."""
    bad = []
    if (got.status, got.failure) != (ref.status, ref.failure):
        bad.append(f"status {got.status} {got.failure!r} != {ref.status} {ref.failure!r}")
    if set(got.arrays) != set(ref.arrays):
        return bad + [f"arrays {sorted(got.arrays)} != {sorted(ref.arrays)}"]
    if len(got.t) != len(ref.t):
        return bad + [f"rows {len(got.t)} != {len(ref.t)}"]
    tols = tolerances(ref, sc, runner)
    for name, want in ref.arrays.items():
        have = got.arrays[name]
        if np.shape(have) != np.shape(want):
            bad.append(f"{name}: shape {np.shape(have)} != {np.shape(want)}")
        elif name in EXACT:
            if not np.array_equal(have, want):
                bad.append(f"{name} differs")
        elif name in tols:
            h, w = _columns(have), _columns(want)
            if not np.array_equal(np.isnan(h), np.isnan(w)):
                bad.append(f"{name}: NaN in other places")
                continue
            err = _max_abs(np.where(np.isnan(w), 0.0, h - w))
            worst = int(np.argmax(err - tols[name]))
            if err[worst] > tols[name][worst]:
                bad.append(f"{name}[{worst}]: max |got - reference| = {err[worst]:.3g} > "
                           f"derived tolerance {tols[name][worst]:.3g}")
    return bad


def assert_same_run(got, ref, sc=None, what: str = "", runner=reference):
    """``got`` reproduces ``ref`` within the derived tolerance (see the module)."""
    bad = differences(got, ref, sc, runner)
    assert not bad, f"{what}: " + "; ".join(bad) if what else "; ".join(bad)
