"""System identification: fit the parameters of the paper's eq. (28) to open-loop runs of
the MuJoCo U-CAT plant.

This is what shows the MuJoCo plant is the U-CAT the paper models (no mismatch: Table 4
comes back), and what a user runs on a variant (a mismatch, an edited MJCF) to see what
changed. Eq. (28) is linear in ``theta = (m11, m22, m33, Xuu, Yvv, Nrr)``::

    m11 u' - m22 v r + Xuu u|u|                 = tau1
    m22 v' + m11 u r + Yvv v|v|                 = tau2
    m33 r' + (m22 - m11) u v + Nrr r|r|         = tau3

so ordinary least squares on the logged state, input and acceleration fits it. By default
the state is logged at 100 Hz (as a tank's tracking system would) and the accelerations are
central differences of the world-frame velocities; logging every physics step instead
(``log_period=None``) uses forward differences, exact for MuJoCo's semi-implicit Euler.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import ConfigError
from .validation import check_positive

NAMES = ("m11", "m22", "m33", "Xuu", "Yvv", "Nrr")
UNITS = ("kg", "kg", "kg m^2", "N s^2/m^2", "N s^2/m^2", "N m s^2")
#: which added mass each total belongs to, and its rigid-body part
_ADDED = {"m11": ("a11", "m"), "m22": ("a22", "m"), "m33": ("a33", "Iz")}

Profile = Callable[[float], tuple[float, float, float]]


def _multisine(amps, freqs, phases, offset=0.0) -> Callable[[float], float]:
    return lambda t: offset + sum(a * math.sin(w * t + p) for a, w, p in zip(amps, freqs, phases))


def default_profiles() -> list[Profile]:
    """Three open-loop thrust profiles (u1 N, u2 N, u3 N m) that excite every term: surge,
    sway and yaw each at two frequencies (different per profile) with offsets, so that the
    products u r, v r, u v of the Coriolis/Munk terms vary too."""
    # per input: (amplitudes, frequencies in rad/s, offset); u1, u2 in N, u3 in N m
    specs = [
        (((30, 15), (0.6, 1.7), 5.0), ((20, 8), (0.8, 2.3), 0.0),
         ((0.8, 0.3), (0.45, 1.3), 0.2)),
        (((20, 10), (0.35, 1.1), 0.0), ((60, 25), (0.55, 1.6), 5.0),
         ((0.5, 0.2), (0.7, 1.9), 0.0)),
        (((25, 10), (0.5, 1.9), -5.0), ((40, 20), (0.3, 1.2), -3.0),
         ((0.7, 0.35), (0.25, 1.0), -0.3)),
    ]
    out = []
    for spec in specs:
        fns = [_multisine(a, w, (0.3 * i, 1.0 + i), off) for i, (a, w, off) in enumerate(spec)]
        out.append(lambda t, f=fns: (f[0](t), f[1](t), f[2](t)))
    return out


@dataclass
class Identification:
    """Fitted eq. (28) parameters next to the nominal ones."""

    values: dict[str, float]
    nominal: dict[str, float]
    rigid: dict[str, float]            # nominal rigid-body m, Iz (for the added masses)
    residual_rms: tuple[float, float, float]  # N, N, N m
    samples: int
    tolerance: float = 0.03

    def rel_error(self) -> dict[str, float]:
        """(identified - nominal) / nominal per parameter (NaN where the nominal is 0: no
        relative change is defined)."""
        return {k: _rel(self.values[k], self.nominal[k]) for k in NAMES}

    def changed(self) -> list[str]:
        """Parameters whose identified value differs from the nominal by more than tolerance."""
        return [k for k, e in self.rel_error().items() if abs(e) > self.tolerance]  # NaN: no

    def added_mass(self) -> dict[str, tuple[float, float]]:
        """(identified, nominal) added masses a11, a22, a33 given the nominal rigid body."""
        out = {}
        for total, (added, rigid) in _ADDED.items():
            r = self.rigid[rigid]
            out[added] = (self.values[total] - r, self.nominal[total] - r)
        return out

    def table(self) -> str:
        """A markdown table: parameter, nominal, identified, relative change."""
        rows = ["| parameter | unit | nominal | identified | change |", "|---|---|---|---|---|"]
        rel = self.rel_error()
        for k, u in zip(NAMES, UNITS):
            flag = "  **changed**" if k in self.changed() else ""
            rows.append(f"| {k} | {u} | {self.nominal[k]:.6g} | {self.values[k]:.6g} | "
                        f"{_percent(rel[k])}{flag} |")
        for a, (ident, nom) in self.added_mass().items():
            rows.append(f"| {a} (= total - rigid) | {'kg m^2' if a == 'a33' else 'kg'} | "
                        f"{nom:.6g} | {ident:.6g} | {_percent(_rel(ident, nom))} |")
        return "\n".join(rows)


def _rel(value: float, nominal: float) -> float:
    return value / nominal - 1.0 if nominal != 0 else math.nan


def _percent(rel: float) -> str:
    return f"{100 * rel:+.2f} %" if math.isfinite(rel) else "n/a (nominal 0)"


#: log samples each profile must give at least (6 parameters, 3 equations per sample; a
#: margin so that the least-squares fit is overdetermined within every profile)
MIN_SAMPLES = 20


def log_open_loop(plant, profile: Profile, duration: float):
    """Run ``plant`` open loop with thrust ``profile(t)``; return states (N+1, 6), inputs (N, 3)."""
    n = int(round(duration / plant.dt))
    plant.reset()
    xs = np.empty((n + 1, 6))
    us = np.empty((n, 3))
    zero = {ch.name: np.zeros(len(ch.signals)) for ch in plant.channels}
    xs[0] = plant.state()
    for k in range(n):
        us[k] = profile(k * plant.dt)
        plant.step(us[k], zero)
        xs[k + 1] = plant.state()
    return xs, us


def body_accelerations(xs: np.ndarray, dt: float, every: int):
    """States at the log samples and body-frame accelerations (u', v', r') there.

    ``every = 1``: forward differences of the world velocities over one physics step (exact
    for MuJoCo's semi-implicit Euler). ``every > 1``: the log keeps every ``every``-th
    state (as a logger at ``every * dt`` would) and the accelerations are central
    differences over two log periods (error O(dt^2) in the log period).
    """
    psi = xs[:, 4]
    c, s = np.cos(psi), np.sin(psi)
    V = np.stack([c * xs[:, 1] - s * xs[:, 3], s * xs[:, 1] + c * xs[:, 3], xs[:, 5]], axis=1)
    if every == 1:
        idx = np.arange(len(xs) - 1)
        acc = (V[1:] - V[:-1]) / dt
    else:
        idx = np.arange(every, len(xs) - every, every)
        acc = (V[idx + every] - V[idx - every]) / (2 * every * dt)
    x = xs[idx]
    c, s, r = c[idx], s[idx], x[:, 5]
    Xd, Yd = V[idx, 0], V[idx, 1]
    # (X'', Y'') = R nu' + r (-Y', X')  =>  nu' = R^T ((X'', Y'') - r (-Y', X'))
    bx, by = acc[:, 0] + r * Yd, acc[:, 1] - r * Xd
    return idx, x, (c * bx + s * by, -s * bx + c * by, acc[:, 2])


def regressors(xs: np.ndarray, us: np.ndarray, dt: float, every: int = 1):
    """Rows of eq. (28) in linear-regression form: three blocks (A_i (N, 6), b_i (N,))."""
    idx, x, (du, dv, dr) = body_accelerations(xs, dt, every)
    u, v, r = x[:, 1], x[:, 3], x[:, 5]
    z = np.zeros_like(u)
    A1 = np.stack([du, -v * r, z, u * np.abs(u), z, z], axis=1)
    A2 = np.stack([u * r, dv, z, z, v * np.abs(v), z], axis=1)
    A3 = np.stack([-u * v, u * v, dr, z, z, r * np.abs(r)], axis=1)
    U = us[idx]
    return (A1, A2, A3), (U[:, 0], U[:, 1], U[:, 2])


def fit(blocks_A, blocks_b) -> tuple[np.ndarray, tuple[float, float, float]]:
    """Least squares with each equation scaled by its input's RMS (N against N m).

    A ConfigError if the data do not determine every parameter (rank below 6, or so
    ill-conditioned that the fit is rounding): the excitation was too short or too weak."""
    rows, rhs, scales = [], [], []
    for A, b in zip(blocks_A, blocks_b):
        sc = 1.0 / max(float(np.sqrt(np.mean(b**2))), 1e-12)
        rows.append(A * sc)
        rhs.append(b * sc)
        scales.append(sc)
    A = np.vstack(rows)
    if not np.all(np.isfinite(A)):
        raise ConfigError("the logged states are not finite (the open-loop run diverged); "
                          "identification needs a bounded run")
    theta, _, rank, sv = np.linalg.lstsq(A, np.concatenate(rhs), rcond=None)
    if rank < A.shape[1] or sv[-1] < 1e-10 * sv[0]:
        cond = sv[0] / sv[-1] if sv[-1] > 0 else math.inf
        raise ConfigError(f"duration: the logged runs do not determine the {A.shape[1]} "
                          f"parameters (rank {rank}, condition number {cond:.3g}); use a "
                          "longer duration or a richer excitation")
    res = tuple(float(np.sqrt(np.mean((A @ theta - b) ** 2))) for A, b in zip(blocks_A, blocks_b))
    return theta, res


def identify_ucat(plant, nominal_params, profiles: list[Profile] | None = None,
                  duration: float = 20.0, tolerance: float = 0.03,
                  log_period: float | None = 0.01) -> Identification:
    """Fit m11, m22, m33, Xuu, Yvv, Nrr of eq. (28) to open-loop runs of ``plant``.

    ``log_period``: how often the state is logged, s (a whole multiple of the physics step;
    ``None`` logs every physics step and the fit is then exact up to rounding).
    """
    check_positive("duration", duration)
    check_positive("tolerance", tolerance)
    if log_period is not None:
        check_positive("log_period", log_period)
    every = 1 if log_period is None else int(round(log_period / plant.dt))
    if every < 1 or abs(every * plant.dt - (log_period or plant.dt)) > 1e-9:
        raise ConfigError(f"log_period: must be a whole multiple of the physics step "
                          f"{plant.dt} s, got {log_period}")
    n = int(round(duration / plant.dt))
    samples = n if every == 1 else len(range(every, n + 1 - every, every))
    if samples < MIN_SAMPLES:
        need = (MIN_SAMPLES if every == 1 else (MIN_SAMPLES + 1) * every) * plant.dt
        raise ConfigError(f"duration: {duration} s logged every {every * plant.dt:g} s gives "
                          f"{samples} samples per profile; the fit of 6 parameters needs at "
                          f"least {MIN_SAMPLES} (duration >= {need:.3g} s)")
    profiles = default_profiles() if profiles is None else profiles
    from .preflight import human, memory_limit
    need = len(profiles) * (n + 1) * 8 * (6 + 3 + 3 * 2 * 7)   # logs, regressors, copies
    if need > memory_limit():
        raise ConfigError(f"duration: {duration} s per profile needs about {human(need)} of "
                          f"memory, above the limit of {human(memory_limit())}; shorten "
                          "it or raise the limit (MJDOB_MAX_MEMORY)")
    As, bs = [[], [], []], [[], [], []]
    for prof in profiles:
        xs, us = log_open_loop(plant, prof, duration)
        (A1, A2, A3), (b1, b2, b3) = regressors(xs, us, plant.dt, every)
        for i, (A, b) in enumerate(((A1, b1), (A2, b2), (A3, b3))):
            As[i].append(A)
            bs[i].append(b)
    theta, res = fit([np.vstack(a) for a in As], [np.concatenate(b) for b in bs])
    if not np.all(np.isfinite(theta)):
        raise ConfigError(f"duration: the open-loop runs of {duration} s do not determine "
                          "the 6 parameters (the fit is not finite); use a longer duration")
    p = nominal_params
    nominal = {"m11": p.m11, "m22": p.m22, "m33": p.m33, "Xuu": p.Xuu, "Yvv": p.Yvv,
               "Nrr": p.Nrr}
    return Identification(dict(zip(NAMES, map(float, theta))), nominal,
                          {"m": p.m, "Iz": p.Iz}, res, sum(len(b) for b in bs[0]), tolerance)


def identify(scenario, duration: float = 20.0, tolerance: float = 0.03,
             log_period: float | None = 0.01) -> Identification:
    """Identify the plant of ``scenario`` (its true parameters, i.e. with its mismatch) against
    the scenario's nominal parameters. Only the U-CAT plant kind is supported."""
    if scenario.plant != "ucat":
        raise ConfigError(f"plant: identification is available for: ucat; got {scenario.plant!r}")
    plant = scenario.kind.plant(scenario.true_params(), scenario.dt_physics)
    try:
        return identify_ucat(plant, scenario.params, duration=duration, tolerance=tolerance,
                             log_period=log_period)
    finally:
        plant.close()
