"""Linear stability of the AMB loop under a parameter error: why R, N, mu0 and A errors
destabilize it, and the stable interval of each.

The closed loop of an AMB scenario (:mod:`mjdob.plants.amb`), in continuous time:

* the true plant, eq. (24) with the true parameters (``scenario.true_params()``),
* the nominal controller (25)-(26): :meth:`AMBModel.flat_outputs` / ``flat_input`` of the
  *nominal* model with the scenario's gains q1, q2 and setpoints (x1, x4),
* the BDO (27) (k = 2) in continuous time, eq. (4): ``z_i' = -L_i (f(x, u) + g2 w_0) +
  w_(i+1)``, ``w_i = z_i + L_i x``, with the gains of :func:`mjdob.observers.gains.
  bdo_gains` and the nominal drift f; its estimate enters the controller when
  ``use_estimate = continuous``.

:func:`equilibrium` solves the closed loop's rest point (no disturbance, Newton);
:func:`poles` are the eigenvalues of its Jacobian there (central differences, step 1e-6 of
each state's scale); :func:`stable_interval` finds the relative error of one true parameter at which the
rightmost pole crosses the imaginary axis, on each side of nominal (a scan, then
``scipy.optimize.brentq``). The sample-and-hold at ``dt_control`` (1e-4 s) is neglected:
the fastest closed-loop pole is near -160 1/s, h |s| ~ 0.016.

The mechanism, from the equations: with true theta3 = theta3_n (1 + e) (e the error of R,
or of 1/(mu0 N^2 A)), the controller's cancellation of theta3 x1 x4 in the x3 equation
leaves (theta3 - theta3_n) x1 x4, and x1''' = theta1 x4 x3' + ... gains
``theta1 theta3_n e x4^2 x1``: a term proportional to the *position* in the third
derivative. For e > 0 it subtracts from the loop's q10 (a negative stiffness): the loop is
lost once it exceeds q10 = 64000 1/s^3, e ~ 64000 / (theta1 theta3 x4^2) ~ 0.6 %. For e < 0
it adds to q10 until q12 q11 > q10 (Hurwitz) fails (the theta2 error changes q12 a little).
The BDO looks only at the velocity equation (g2 = (0, 1/m, 0, 0)), which R and N do not
enter (mu0 and A also scale theta1 there, a matched part it does see): the estimate cannot
represent the theta3 term, and it is no constant offset that integral action would absorb.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import ConfigError


def supports(scenario) -> bool:
    """Whether ``scenario`` is an AMB loop of flatness control (25)-(26) this module can
    linearize (by its parameter and controller records, not a plant name)."""
    from .plants.amb import AMBFlatnessParams, AMBParams
    return isinstance(scenario.params, AMBParams) and \
        isinstance(scenario.controller, AMBFlatnessParams)


def _parts(scenario):
    from .observers.gains import bdo_channel_gains, bdo_gains
    from .plants.amb import AMBFluxModel, AMBModel
    if not supports(scenario):
        raise ConfigError(f"amb_stability: an AMB scenario is needed, got plant "
                          f"{scenario.plant!r}")
    nominal, true = AMBModel(scenario.params), AMBModel(scenario.true_params())
    obs = scenario.observer
    # the observer's model: with observer.lumped = "flux" the flux errors too (rho = 3)
    onom = AMBFluxModel(scenario.params) if obs.lumped == "flux" else nominal
    k = int(obs.order)
    if onom is nominal or not obs.lumped_poles:
        L = np.stack(bdo_gains(onom.g2, list(obs.poles)))           # (k, rho, 4)
    else:   # the force channel on observer.poles, e3 and e4 on observer.lumped_poles
        L = np.stack(bdo_channel_gains(onom.g2, [list(obs.poles)] +
                                       [list(obs.lumped_poles)] * 2))
    c = scenario.controller
    cnom = AMBFluxModel(scenario.params) if c.flux_estimate else nominal
    q1, q2 = np.asarray(c.q1, float), np.asarray(c.q2, float)
    ref = scenario.reference
    use = c.use_estimate == "continuous"
    return onom, cnom, true, L, k, q1, q2, (float(ref.x1), float(ref.x4)), use


def field(scenario):
    """(f, scale): the closed loop's vector field over (x1..x4, z_0..z_(k-1)) (each z_i
    rho values: the force, and with ``observer.lumped = "flux"`` e3, e4) and a scale per
    state (m, m/s, Wb, Wb, N, N/s...)."""
    from .signals import Estimate
    onom, cnom, true, L, k, q1, q2, (r1, r4), use = _parts(scenario)
    rho = L.shape[1]
    ctrl_rho = len(cnom.disturbance)

    def f(xi):
        x, z = xi[:4], xi[4:].reshape(k, rho)
        w = z + L @ x                                   # (k, rho): w_0, w_1, ...
        est = Estimate(w[0, :ctrl_rho], tuple(w[i, :ctrl_rho] for i in range(1, k)))
        ec = est if use else Estimate(np.zeros(ctrl_rho),
                                      tuple(np.zeros(ctrl_rho) for _ in range(1, k)))
        y1, y2 = cnom.flat_outputs(x, ec)
        v1 = -np.dot(q1, y1 - np.array([r1, 0.0, 0.0]))
        v2 = -q2[0] * (y2[0] - r4)
        u = cnom.flat_input(x, np.array([v1, v2]), ec)
        xdot = true.dynamics(x, u, np.zeros(1))
        drift = onom.dynamics(x, u, np.zeros(rho))
        zdot = np.array([-(L[i] @ (drift + onom.g2 @ w[0])) + (w[i + 1] if i + 1 < k else 0.0)
                         for i in range(k)])
        return np.concatenate([xdot, zdot.ravel()])

    scale = np.array([1e-4, 1e-2, 1e-3, 1e-3] + [1.0] * (k * rho))
    return f, scale


def equilibrium(scenario) -> np.ndarray:
    """The closed loop's rest point without disturbance: Newton's method (the Jacobian of
    :func:`jacobian`) from x = (x1_ref, 0, 0, x4_ref), w = 0."""
    f, scale = field(scenario)
    r = scenario.reference
    x0 = np.array([float(r.x1), 0.0, 0.0, float(r.x4)])
    L = _parts(scenario)[3]
    xi = np.concatenate([x0, -(L @ x0).ravel()])    # w = z + L x = 0
    prev = np.inf
    for _ in range(50):
        r = f(xi)
        res = float(np.max(np.abs(r / scale)))
        # converged; or at the rounding floor (the flux channels' z' carry gains of 1.6e5
        # on x4 ~ 1e-3 Wb: their residual stalls near 1e-12 without getting smaller)
        if res < 1e-12 or (res < 1e-9 and res >= prev):
            return xi
        prev = res
        try:
            xi = xi - np.linalg.solve(_jac(f, scale, xi), r)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(xi)):
            break
    raise ConfigError("amb_stability: no rest point found (Newton did not converge)")


def _jac(f, scale, xi) -> np.ndarray:
    n = xi.size
    J = np.empty((n, n))
    for j in range(n):
        h = 1e-6 * scale[j]
        d = np.zeros(n)
        d[j] = h
        J[:, j] = (f(xi + d) - f(xi - d)) / (2 * h)
    return J


def poles(scenario) -> np.ndarray:
    """Eigenvalues of the closed loop linearized at its rest point, 1/s (sorted by real
    part, rightmost last)."""
    f, scale = field(scenario)
    ev = np.linalg.eigvals(_jac(f, scale, equilibrium(scenario)))
    return ev[np.argsort(ev.real)]


def abscissa(scenario, param: str, rel: float) -> float:
    """Rightmost real part of the poles with ``param`` off by ``rel``, 1/s."""
    from .scenario import with_values
    sc = with_values(scenario, {f"mismatch.{param}": float(rel)})
    return float(poles(sc)[-1].real)


def stable_interval(scenario, param: str, limit: float = 0.5,
                    step: float = 0.0025) -> tuple[float, float]:
    """(lower, upper) relative error of ``param`` where the linearized loop loses
    stability nearest to nominal (+-limit where it stays stable up to it; -limit is cut
    to -0.99). Scanned in steps of ``step``, then located by brentq to 1e-6."""
    from scipy.optimize import brentq
    if not abscissa(scenario, param, 0.0) < 0:
        return (0.0, 0.0)
    out = []
    for d in (-1, 1):
        far = min(limit, 0.99) if d < 0 else limit
        prev, edge = 0.0, d * far
        for x in np.arange(step, far + step / 2, step):
            try:
                a = abscissa(scenario, param, d * x)
            except ConfigError:
                a = math.inf                          # no rest point: lost
            if not a < 0:
                g = lambda e: (abscissa(scenario, param, e) if _rest(scenario, param, e)
                               else 1.0)
                edge = brentq(g, d * prev, d * x, xtol=1e-6) if math.isfinite(a) else d * prev
                break
            prev = x
        out.append(float(edge))
    return (out[0], out[1])


def _rest(scenario, param, e) -> bool:
    try:
        abscissa(scenario, param, e)
        return True
    except ConfigError:
        return False


def table(scenario, params=("R", "N", "mu0", "A", "kf", "m", "s0"),
          limit: float = 0.5) -> dict[str, tuple[float, float]]:
    """The stable interval of every parameter (see :func:`stable_interval`)."""
    return {p: stable_interval(scenario, p, limit) for p in params}
