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

Run ``python scripts/custom_observer.py`` (``--horizon 20`` for a quick look): it runs
``ucat-paper`` three times — no disturbance estimate, the paper's BDO, this observer — and
prints the RMS position error after the approach to the circle.
"""
from __future__ import annotations

import argparse

import numpy as np

import mjdob
from mjdob.errors import ConfigError
from mjdob.observers.base import Observer
from mjdob.observers.gains import check_poles
from mjdob.observers.spec import ObserverSpec
from mjdob.signals import Estimate, NominalModel, Signals

NAME = "hgeso"
SCENARIO = "ucat-paper"
#: the approach to the circle is the same with every observer; errors are compared after it
SETTLED = 10.0
#: -omega, 1/s: a double error pole at -20 settles about as fast as the paper's BDO with its
#: single pole at -5 (a double pole at -5 is slower; no sensor noise in ucat-paper to fear)
POLE = -20.0


class HighGainESO(Observer):
    """The observer of the module docstring; exact over each tick for ``u`` held and ``y``
    at the midpoint of the last two samples (the model is linear in the observer state).

    Parameters
    ----------
    nominal : NominalModel
        Needs a constant ``g2`` (n x rho) of full column rank.
    bandwidth : float
        ``omega`` in 1/s: every error pole at ``-omega``.
    w0 : array of rho, optional
        Initial disturbance estimate (zeros when omitted).
    """

    def __init__(self, nominal: NominalModel, bandwidth: float, w0=None):
        if nominal.g2 is None:
            raise ConfigError(f"observer.type: {NAME!r} needs a nominal model with constant g2")
        self.nominal = nominal
        g2 = np.asarray(nominal.g2, float)
        n, rho = g2.shape
        pinv = np.linalg.pinv(g2)
        if not np.allclose(pinv @ g2, np.eye(rho)):
            raise ConfigError(f"observer: g2 must have full column rank {rho} for {NAME!r}")
        l1, l2 = 2.0 * bandwidth, bandwidth**2
        # z = (x_hat, w_hat):  z' = M z + B_f f(y, u) + B_y y
        self.M = np.block([[-l1 * np.eye(n), g2], [-l2 * pinv, np.zeros((rho, rho))]])
        self.B_f = np.vstack([np.eye(n), np.zeros((rho, n))])
        self.B_y = np.vstack([l1 * np.eye(n), l2 * pinv])
        self.n, self.rho = n, rho
        self.w0 = np.zeros(rho) if w0 is None else np.asarray(w0, float)
        if self.w0.shape != (rho,):
            raise ConfigError(f"observer.x0: expected {rho} initial estimates, got {self.w0.size}")
        d = nominal.disturbance
        self.signals = Signals(tuple(f"{lab}_hat" for lab in d.labels), d.units)
        self.state_signals = nominal.state
        self._T = None

    def _discretize(self, T: float) -> None:
        import scipy.linalg
        N = self.M.shape[0]
        E = scipy.linalg.expm(np.block([[self.M * T, np.eye(N) * T],
                                        [np.zeros((N, 2 * N))]]))
        self.Phi, self.Gamma, self._T = E[:N, :N], E[:N, N:], T

    def reset(self, y0, u0):
        y0 = np.asarray(y0, float)
        if y0.size != self.n:
            raise ConfigError(f"observer.type: {NAME!r} needs the full state measured "
                              f"({self.n} values), got {y0.size}")
        self.z = np.concatenate([y0, self.w0])
        self.y_prev = y0

    def update(self, y, u, dt):
        if dt != self._T:
            self._discretize(dt)
        y = np.asarray(y, float)
        y_mid = 0.5 * (self.y_prev + y)
        f = self.nominal.dynamics(y_mid, u, np.zeros(self.rho))
        self.z = self.Phi @ self.z + self.Gamma @ (self.B_f @ f + self.B_y @ y_mid)
        self.y_prev = y

    def estimate(self) -> Estimate:
        return Estimate(w=self.z[self.n:].copy(), x=self.z[:self.n].copy())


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
