"""A user's own observer, registered from a script and compared with the package's design.

The observer is a high-gain extended state observer (in the bandwidth parameterization of
linear ESOs): for a nominal model ``x' = f(x, u) + g2 w`` with the full state measured and
constant ``g2``, it estimates the state and the disturbance together,

    x_hat' = f(y, u) + g2 w_hat + 2 omega (y - x_hat)
    w_hat' = omega^2 g2^+ (y - x_hat)

so that each disturbance channel's error obeys ``e'' + 2 omega e' + omega^2 e = w'`` (a
double pole at ``-omega``). Unlike the package's BDO (4), which has no state of its own
and reads the disturbance from the measured state increment, this observer tracks its own
state estimate and needs one tuning knob, the bandwidth ``omega``. Its one pole is given
as ``observer.poles = [-omega]``.

It is written as two plain functions over its own arrays (``start`` and ``step`` below,
in the subset of Python that numba compiles) and built as a
:class:`mjdob.observers.compiled.CompiledObserver`, so it runs in U-CAT's compiled loop like
the package's BDO (an observer written as an arbitrary class still works, in the generic
loop).

Run ``python scripts/custom_observer.py`` (``--horizon 20`` for a quick look): it runs
``ucat-paper`` three times — no disturbance estimate, the paper's BDO, this observer — and
prints the RMS position error after the approach to the circle.
"""
from __future__ import annotations

import argparse
import functools

import numpy as np

import mjdob
from mjdob.errors import ConfigError
from mjdob.observers.compiled import CompiledObserver
from mjdob.observers.gains import check_poles
from mjdob.observers.spec import ObserverSpec
from mjdob.signals import NominalModel

NAME = "hgeso"
SCENARIO = "ucat-paper"
#: the approach to the circle is the same with every observer; errors are compared after it
SETTLED = 10.0
#: -omega, 1/s: a double error pole at -20 settles about as fast as the paper's BDO with its
#: single pole at -5 (a double pole at -5 is slower; no sensor noise in ucat-paper to fear)
POLE = -20.0


# ---- the observer's two functions: z = (x_hat, w_hat), N = n + rho --------------------
# params = (Phi (N, N), G (N, 2n), w0 (rho)) row-major: one period of
#   z <- Phi z + G (f(y_mid, u), y_mid),   y_mid = (y_prev + y) / 2
def start(params, state, y, w, xh):
    """z(0) = (y0, w0)."""
    n, N = y.shape[0], state.shape[0]
    for i in range(n):
        state[i] = y[i]
        xh[i] = y[i]
    for a in range(N - n):
        state[n + a] = params[N * N + 2 * n * N + a]
        w[a] = state[n + a]


def step(params, state, T, u, y_prev, y, f0, fm, f1, w, xh):
    """One period, exact for u held and y at the midpoint (the model is linear in z)."""
    n, N = y.shape[0], state.shape[0]
    z = state.copy()
    for p in range(N):
        acc = 0.0
        for q in range(N):
            acc += params[p * N + q] * z[q]
        g = N * N + p * 2 * n
        for j in range(n):
            acc += params[g + j] * fm[j] + params[g + n + j] * (0.5 * (y_prev[j] + y[j]))
        state[p] = acc
    for i in range(n):
        xh[i] = state[i]
    for a in range(N - n):
        w[a] = state[n + a]


@functools.lru_cache(maxsize=32)   # one matrix exponential per design and period
def discretized(g2: tuple, bandwidth: float, w0: tuple, T: float) -> np.ndarray:
    """The params for period T of z' = M z + B_f f + B_y y (module docstring), by the
    matrix exponential of the augmented system; ``g2`` and ``w0`` as tuples (hashable)."""
    import scipy.linalg
    g2 = np.array(g2, float)
    n, rho = g2.shape
    pinv = np.linalg.pinv(g2)
    l1, l2 = 2.0 * bandwidth, bandwidth**2
    M = np.block([[-l1 * np.eye(n), g2], [-l2 * pinv, np.zeros((rho, rho))]])
    B = np.block([[np.eye(n), l1 * np.eye(n)], [np.zeros((rho, n)), l2 * pinv]])
    N = n + rho
    E = scipy.linalg.expm(np.block([[M * T, np.eye(N) * T], [np.zeros((N, 2 * N))]]))
    Phi, Gamma = E[:N, :N], E[:N, N:]
    out = np.concatenate([Phi.ravel(), (Gamma @ B).ravel(), w0])
    out.flags.writeable = False
    return out


def HighGainESO(nominal: NominalModel, bandwidth: float, w0=None) -> CompiledObserver:
    """The observer of the module docstring for ``nominal`` (constant g2 of full column
    rank, the full state measured) and bandwidth ``omega`` (1/s, every error pole at
    -omega); ``w0``: initial disturbance estimates (zeros when omitted)."""
    if nominal.g2 is None:
        raise ConfigError(f"observer.type: {NAME!r} needs a nominal model with constant g2")
    g2 = np.asarray(nominal.g2, float)
    n, rho = g2.shape
    if not np.allclose(np.linalg.pinv(g2) @ g2, np.eye(rho)):
        raise ConfigError(f"observer: g2 must have full column rank {rho} for {NAME!r}")
    w0 = np.zeros(rho) if w0 is None else np.asarray(w0, float)
    if w0.shape != (rho,):
        raise ConfigError(f"observer.x0: expected {rho} initial estimates, got {w0.size}")
    key = (tuple(map(tuple, g2)), float(bandwidth), tuple(w0))
    on_period = functools.partial(discretized, *key)   # T -> params
    params = np.concatenate([np.zeros((n + rho) * (n + rho) + 2 * n * (n + rho)), w0])
    return CompiledObserver(nominal, start, step, params, state_size=n + rho, order=1,
                            x_size=n, on_period=on_period)


def build(spec: ObserverSpec, nominal: NominalModel) -> HighGainESO:
    """``observer.poles = [-omega]`` (one pole, double in the error system), order 1."""
    if spec.order != 1 or len(spec.poles) != 1:
        raise ConfigError(f"observer.poles: {NAME!r} takes one pole -omega (order 1), got "
                          f"order {spec.order} and poles {list(spec.poles)}")
    pole = check_poles("observer.poles", spec.poles)[0]
    if pole.imag != 0:
        raise ConfigError(f"observer.poles: {NAME!r} needs a real pole, got {pole}")
    return HighGainESO(nominal, -pole.real, spec.x0)


# replace=True: running this script again in the same session replaces its own observer
mjdob.register_observer(NAME, mjdob.Component(ObserverSpec, build, __doc__.splitlines()[0]),
                        replace=True)


def runs(horizon: float | None = None, pole: float = POLE, scenario: str = SCENARIO) -> dict:
    """``scenario`` with no estimate, with its own observer and with this one: Results."""
    base = mjdob.get_scenario(scenario)
    common = [] if horizon is None else [f"horizon={horizon}"]
    variants = {
        "no estimate": ["observer.type=none"],
        "package": [],
        "custom": [f"observer.type={NAME}", f"observer.poles=[{pole}]", "observer.order=1"],
    }
    return {k: mjdob.run(mjdob.apply_overrides(base, common + v)) for k, v in variants.items()}


def position_error(res, t_from: float = SETTLED) -> float:
    """RMS distance (m) of (X, Y) to the reference for ``t >= t_from``."""
    late = res.t >= t_from
    e = res.z[late, :2] - res.y_ref[late, :2]
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=None, help="s (default: the scenario's)")
    ap.add_argument("--pole", type=float, default=POLE, help=f"-omega, 1/s (default {POLE:g})")
    args = ap.parse_args(argv)
    res = runs(args.horizon, args.pole)
    err = {k: 1e3 * position_error(r) for k, r in res.items()}
    print(f"{SCENARIO}, RMS (X, Y) error for t >= {SETTLED:g} s: no estimate "
          f"{err['no estimate']:.2f} mm, package {res['package'].spec['observer']['type']} "
          f"{err['package']:.2f} mm, custom {NAME} (pole {args.pole:g}) {err['custom']:.2f} mm")


if __name__ == "__main__":
    main()
