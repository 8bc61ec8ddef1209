"""Active magnetic bearing (AMB), paper Sec. 4.2, eq. (24), Table 3 — MuJoCo rotor plus a
flux side model.

State ``x = (x1, x2, x3, x4)``: rotor position (m) and speed (m/s) on the radial axis, and
the fluxes ``x3 = phi1 + phi2``, ``x4 = phi1 - phi2`` (Wb) of the two opposite magnets
(magnet 1 at +x with air gap ``s0 - x1``, magnet 2 at -x with ``s0 + x1``). Inputs
``u = (u1, u2)`` (V) with ``u1 = ua + ub``, ``u2 = ua - ub`` for the coil voltages ua, ub.
Disturbance ``w`` (N): a radial force on the rotor. The full state is measured (the BDO
(27) needs it, as in the paper). Controlled (flat) outputs ``(x1, x4)``.

Eq. (24)::

    x1' = x2
    x2' = th1 x3 x4 + w / m
    x3' = u1 / N + th2 x3 + th3 x1 x4
    x4' = u2 / N + th2 x4 + th3 x1 x3

``th1 = kf / (mu0 m A)``, ``th2 = -2 s0 R / (mu0 N^2 A)``, ``th3 = 2 R / (mu0 N^2 A)``;
``kf = 1`` is the paper's ideal magnet (a factor so that a scenario can make the true force
constant differ from the nominal one).

Two true plants:

* ``engine = "mujoco"`` (default): the rotor is the MJCF body of ``xml_models/amb`` on a
  radial slide ``x1`` with a spin hinge; the fluxes are integrated at each physics step
  from the rotor position MuJoCo computes (exactly, per magnet, with the gap held at its
  mid-step value), and the magnetic force ``m th1 x3 x4`` is written into ``qfrc_applied``
  of ``x1``. The disturbance force enters through ``xfrc_applied`` (world frame, at the
  rotor's centre of mass). Touchdown bearings are the joint limit ``|x1| <= clearance``.
  An optional mass unbalance spins with the rotor and makes the physics produce a
  sinusoidal radial force at the spin frequency.
* ``engine = "ode"``: eq. (24) itself, RK4 per physics step, touchdown as an inelastic
  stop — the nominal model as a plant, for tests of the observer against analytic answers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import ConfigError
from ..integrate import rk4_step
from ..registry import Component, PlantKind, register_plant
from ..signals import Channel, Estimate, NominalModel, Signals, col, cols, stack_last
from .base import Plant

ENGINES = ("mujoco", "ode")
#: initial spin angle: the unbalance starts at -y, so its radial force is
#: ``m_u e Omega^2 sin(Omega t)``, the paper's sine
SPIN_ANGLE0 = -0.5 * math.pi


@dataclass(frozen=True)
class AMBParams:
    """Table 3 in SI (see the reading notes), the initial state and the plant options.

    ``kf``: magnetic force constant relative to the ideal ``1 / (mu0 A)``.
    ``clearance``: radial clearance of the touchdown bearings, m (half the air gap).
    ``unbalance_mass`` (kg) at ``unbalance_radius`` (m), spinning at ``spin_speed`` rad/s
    (MuJoCo engine only). ``x0``: initial (x1, x2, x3, x4) in m, m/s, Wb, Wb.
    """

    s0: float = 4e-4          # m, nominal air gap
    m: float = 2.5            # kg, rotor mass
    R: float = 0.5            # Ohm, coil resistance
    N: float = 108.0          # turns per coil
    mu0: float = 1.25e-6      # H/m, as printed in Table 3 (not 4 pi 1e-7)
    A: float = 0.0014         # m^2, pole area
    kf: float = 1.0
    clearance: float = 2e-4   # m
    x0: tuple[float, float, float, float] = (1e-4, 0.0, 0.0, 5e-4)
    unbalance_mass: float = 0.0
    unbalance_radius: float = 0.045
    spin_speed: float = 0.0
    engine: str = "mujoco"
    #: what may drift during a run (docs/DRIFT.md), with units; not the clearance (the
    #: touchdown bearings' joint range is fixed per run). m, unbalance_mass and
    #: unbalance_radius go into the MuJoCo model (spin_speed into the spin drive's set
    #: point); the magnet parameters act through the flux side model
    DRIFTING: ClassVar[dict[str, str]] = {
        "s0": "m", "m": "kg", "R": "Ohm", "N": "1", "mu0": "H/m", "A": "m^2", "kf": "1",
        "unbalance_mass": "kg", "unbalance_radius": "m", "spin_speed": "rad/s"}

    @property
    def theta1(self) -> float:
        return self.kf / (self.mu0 * self.m * self.A)

    @property
    def theta2(self) -> float:
        return -2.0 * self.s0 * self.R / (self.mu0 * self.N**2 * self.A)

    @property
    def theta3(self) -> float:
        return 2.0 * self.R / (self.mu0 * self.N**2 * self.A)

    def validate(self, where):
        for name in ("s0", "m", "R", "N", "mu0", "A", "kf", "clearance", "unbalance_radius"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{where}.{name}: must be > 0, got {getattr(self, name)}")
        if self.clearance >= self.s0:
            raise ConfigError(f"{where}.clearance: the touchdown clearance must be smaller than "
                              f"the air gap s0 = {self.s0} m, got {self.clearance} m")
        if abs(self.x0[0]) > self.clearance:
            raise ConfigError(f"{where}.x0: x1(0) = {self.x0[0]} m is outside the touchdown "
                              f"clearance +-{self.clearance} m")
        if not 0 <= self.unbalance_mass < self.m:
            raise ConfigError(f"{where}.unbalance_mass: must be in [0, m = {self.m}) kg, "
                              f"got {self.unbalance_mass}")
        if self.engine not in ENGINES:
            raise ConfigError(f"{where}.engine: unknown value {self.engine!r}; allowed: "
                              f"{', '.join(ENGINES)}")
        if self.engine == "ode" and (self.unbalance_mass > 0 or self.spin_speed != 0):
            raise ConfigError(f"{where}.engine: the mass unbalance and spin need the rigid "
                              "rotor of engine = 'mujoco'; 'ode' is eq. (24) alone")


STATE = Signals(("x1", "x2", "x3", "x4"), ("m", "m/s", "Wb", "Wb"))
INPUT = Signals(("u1", "u2"), ("V", "V"))
FORCE = Signals(("w",), ("N",))
CHANNELS = (Channel("force", Signals(("Fx",), ("N",))),)
#: per-tick plant values recorded in Result.extra (cumulative counters end with the totals)
EXTRA = Signals(("spin", "spin_rate", "F_mag", "contact", "touchdowns", "touchdown_time"),
                ("rad", "rad/s", "N", "1", "1", "s"))


def rhs(th1, th2, th3, m, N, x, u1, u2, w):
    """Eq. (24); returns (x1', x2', x3', x4'). ``x`` unpacks into four floats or arrays
    (and the parameters are floats or arrays) that broadcast."""
    x1, x2, x3, x4 = x
    return (x2, th1 * x3 * x4 + w / m, u1 / N + th2 * x3 + th3 * x1 * x4,
            u2 / N + th2 * x4 + th3 * x1 * x3)


class AMBModel(NominalModel):
    """Eq. (24) with nominal parameters and the flatness maps of (25)-(26), y = (x1, x4).

    Every method takes one run ``(n,)`` or a batch ``(B, n)``; a model stacked with
    :meth:`~mjdob.signals.NominalModel.stack` has ``(B,)`` parameters and ``g2`` of shape
    ``(B, 4, 1)``.
    """

    state, inputs, disturbance = STATE, INPUT, FORCE
    batchable = True

    def __init__(self, p: AMBParams):
        self.p = p
        self.th = (p.theta1, p.theta2, p.theta3)
        g2 = np.zeros(np.shape(p.m) + (4, 1))
        g2[..., 1, 0] = 1.0 / p.m
        self.g2 = g2

    def lumped(self, name: str) -> "AMBModel":
        """The model an observer with ``observer.lumped = name`` is built on: "flux" adds
        the lumped errors of the flux equations (:class:`AMBFluxModel`)."""
        return lumped_model(self, name)

    def dynamics(self, x, u, w):
        """Eq. (24).

        Parameters
        ----------
        x : (..., 4) array
            (x1, x2, x3, x4): m, m/s, Wb, Wb.
        u : (..., 2) array
            (u1, u2), V.
        w : (..., 1) array
            Radial force, N.

        Returns
        -------
        (..., 4) array
            x' in m/s, m/s^2, Wb/s, Wb/s.
        """
        th1, th2, th3 = self.th
        u1, u2 = cols(u)
        return stack_last(*rhs(th1, th2, th3, self.p.m, self.p.N, cols(x), u1, u2, col(w, 0)))

    def flat_outputs(self, x, est: Estimate):
        """Eq. (26): ``[(y1, y1', y1''), (y2,)]`` = ``[(x1, x2, th1 x3 x4 + w_hat / m),
        (x4,)]``: a (..., 3) and a (..., 1) array (m, m/s, m/s^2; Wb)."""
        th1 = self.th[0]
        x1, x2, x3, x4 = cols(x)
        return [stack_last(x1, x2, th1 * x3 * x4 + col(est.w, 0) / self.p.m),
                stack_last(x4)]

    def flat_input(self, x, v, est: Estimate):
        """Eq. (25): y1''' = v1, y2' = v2. Divides by x4: the caller guards x4 = 0.

        Parameters
        ----------
        x : (..., 4) array
            State (m, m/s, Wb, Wb).
        v : (..., 2) array
            Asked (y1''', y2'): m/s^3, Wb/s.
        est : Estimate
            ``est.w`` (..., 1) in N and, when given, ``est.derivatives[0]`` (..., 1), w' in
            N/s.

        Returns
        -------
        (..., 2) array
            (u1, u2), V.
        """
        th1, th2, th3 = self.th
        N, m = self.p.N, self.p.m
        x1, _, x3, x4 = cols(x)
        v1, v2 = cols(v)
        w_dot = col(est.derivatives[0], 0) if est.derivatives else 0.0
        u1 = N * (v1 / (th1 * x4) - th2 * x3 - th3 * x1 * x4 - x3 * v2 / x4
                  - w_dot / (m * th1 * x4))
        u2 = N * (v2 - th2 * x4 - th3 * x1 * x3)
        return stack_last(u1, u2)


#: the flux-channel observer's disturbance: the force of (24) and the lumped errors e3, e4
#: of the two flux equations (docs/FLUX_OBSERVER.md)
FORCE_AND_FLUX = Signals(("w", "e3", "e4"), ("N", "Wb/s", "Wb/s"))


class AMBFluxModel(AMBModel):
    """Eq. (24) with a lumped error in each flux equation (docs/FLUX_OBSERVER.md)::

        x3' = u1 / N + th2 x3 + th3 x1 x4 + e3
        x4' = u2 / N + th2 x4 + th3 x1 x3 + e4

    ``w = (w, e3, e4)`` (N, Wb/s, Wb/s) enters through the constant
    ``g2 = [e2 / m, e3, e4]`` (4, 3). The flux errors are matched: the voltages enter the
    same rows, so (25) cancels them with ``u1 -= N e3_hat``, ``u2 -= N e4_hat``. An error
    in R, N, mu0 or A of the flux equations (e.g. ``e3 = dth2 x3 + dth3 x1 x4`` for an R
    error) is what e3, e4 lump; the force equation's errors stay in w.
    """

    disturbance = FORCE_AND_FLUX
    #: the disturbance names of observer.lumped this model answers
    LUMPED = ("flux",)

    def __init__(self, p: AMBParams):
        super().__init__(p)
        g2 = np.zeros(np.shape(p.m) + (4, 3))
        g2[..., 1, 0] = 1.0 / p.m
        g2[..., 2, 1] = g2[..., 3, 2] = 1.0
        self.g2 = g2

    def dynamics(self, x, u, w):
        """Eq. (24) plus (e3, e4) in the flux rows; ``w`` (..., 3) in N, Wb/s, Wb/s."""
        f = super().dynamics(x, u, w)
        return stack_last(col(f, 0), col(f, 1), col(f, 2) + col(w, 1), col(f, 3) + col(w, 2))

    def flat_input(self, x, v, est: Estimate):
        """Eq. (25) with the flux estimates cancelled (matched): ``u_i -= N e_hat``.
        ``est.w`` (..., 3): force (N), e3, e4 (Wb/s)."""
        u1, u2 = cols(super().flat_input(x, v, est))
        N = self.p.N
        return stack_last(u1 - N * col(est.w, 1), u2 - N * col(est.w, 2))


def lumped_model(nominal: AMBModel, name: str) -> AMBModel:
    """The model of ``observer.lumped = name`` ("flux": :class:`AMBFluxModel`)."""
    if name != "flux":
        raise ConfigError(f"observer.lumped: the AMB model offers 'flux' (the lumped errors "
                          f"of the flux equations (24)), got {name!r}")
    return AMBFluxModel(nominal.p)


class _AMBPlantBase(Plant):
    state_signals = STATE
    output_signals = STATE
    input_signals = INPUT
    controlled_signals = Signals(("x1", "x4"), ("m", "Wb"))
    channels = CHANNELS
    # Beyond twice the 0.4-mm air gap the rotor would be inside a magnet, and 0.1 Wb is
    # ~50x what the iron could carry: a run there has diverged.
    state_bound = np.array([8e-4, 10.0, 0.1, 0.1])

    def __init__(self, p: AMBParams, dt: float):
        self.p, self.dt, self._p0 = p, dt, p
        self.th = (p.theta1, p.theta2, p.theta3)
        self.input_low = np.full(2, -np.inf)
        self.input_high = np.full(2, np.inf)

    def set_true_params(self, p: AMBParams) -> None:
        """Change the true parameters mid-run (drift); ``reset`` returns to the built
        ones. Here eq. (24)'s constants; the MuJoCo rotor adds its model fields."""
        self.p = p
        self.th = (p.theta1, p.theta2, p.theta3)

    def _restore(self) -> None:
        if self.p is not self._p0:
            self.set_true_params(self._p0)

    def _reset_counters(self):
        self.k = 0
        self.touchdowns = 0
        self.contact_steps = 0
        self.in_contact = False

    def _count_contact(self, x1: float) -> None:
        touching = abs(x1) >= self.p.clearance
        if touching and not self.in_contact:
            self.touchdowns += 1
        if touching:
            self.contact_steps += 1
        self.in_contact = touching

    @property
    def time(self):
        return self.k * self.dt

    def measure(self):
        return self.state()

    def controlled(self):
        x = self.state()
        return np.array([x[0], x[3]])

    def extra_signals(self):
        return EXTRA


class AMBPlant(_AMBPlantBase):
    """The MuJoCo rotor with the flux side model of eq. (24); see the module docstring."""

    def __init__(self, p: AMBParams, dt: float):
        super().__init__(p, dt)
        import mujoco
        self._mj = mujoco
        self.model = load_model(p, dt)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._rotor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "rotor")
        self._unbalance = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "unbalance")
        jx = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "x1")
        js = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "spin")
        self._qx, self._vx = int(m.jnt_qposadr[jx]), int(m.jnt_dofadr[jx])
        self._qs, self._vs = int(m.jnt_qposadr[js]), int(m.jnt_dofadr[js])
        self._kforce = p.kf / (p.mu0 * p.A)      # F = kf x3 x4 / (mu0 A) = m th1 x3 x4
        self._th2, self._th3, self._invN = p.theta2, p.theta3, 1.0 / p.N
        # views into MjData's fixed buffers, cached for the per-step hot path
        self._qpos, self._qfrc = self.data.qpos, self.data.qfrc_applied
        self._xfrc = self.data.xfrc_applied[self._rotor]
        self._mj_step = mujoco.mj_step
        self.reset()

    def set_true_params(self, p: AMBParams) -> None:
        """Drift: the flux side model's constants, and on the plant's own copy of the
        MuJoCo model (never the shared one) the rotor mass ``m - unbalance_mass``, the
        unbalance's mass and radius (then ``mj_setConst``) and the spin set point."""
        old = self.p
        super().set_true_params(p)
        self._kforce = p.kf / (p.mu0 * p.A)
        self._th2, self._th3, self._invN = p.theta2, p.theta3, 1.0 / p.N
        if (p.m, p.unbalance_mass, p.unbalance_radius) != \
                (old.m, old.unbalance_mass, old.unbalance_radius):
            from ..drift import refresh_constants, writable_model
            model, unb = writable_model(self), self._unbalance
            model.body_mass[self._rotor] = p.m - p.unbalance_mass
            model.body_mass[unb] = p.unbalance_mass
            model.body_pos[unb, 0] = p.unbalance_radius
            refresh_constants(self)
        self.data.ctrl[0] = p.spin_speed

    def reset(self):
        self._restore()
        mj, d, p = self._mj, self.data, self.p
        mj.mj_resetData(self.model, d)
        d.qpos[self._qx], d.qvel[self._vx] = p.x0[0], p.x0[1]
        d.qpos[self._qs], d.qvel[self._vs] = SPIN_ANGLE0, p.spin_speed
        d.ctrl[0] = p.spin_speed
        # per-magnet fluxes: x3 = phi1 + phi2, x4 = phi1 - phi2
        self.phi1 = 0.5 * (p.x0[2] + p.x0[3])
        self.phi2 = 0.5 * (p.x0[2] - p.x0[3])
        self.force = self._kforce * (self.phi1 + self.phi2) * (self.phi1 - self.phi2)
        mj.mj_forward(self.model, d)
        self._reset_counters()

    def step(self, u, d):
        # hot path (200k calls per 2-s run): cached array views, plain floats, no allocation
        qpos, i = self._qpos, self._qx
        x1 = float(qpos[i])
        p1, p2 = self.phi1, self.phi2
        self.force = self._kforce * (p1 + p2) * (p1 - p2)
        self._qfrc[self._vx] = self.force
        self._xfrc[0] = d["force"][0]
        self._mj_step(self.model, self.data)
        x1n = float(qpos[i])
        # flux of each magnet over the step with its gap at the mid-step value: linear with
        # constant coefficients, so exact: phi' = a phi + u/N, a = th2 -+ th3 x1 = -th3 (s0
        # -+ x1) < 0 for |x1| < s0
        u0, u1 = float(u[0]), float(u[1])
        h, b = self.dt, self._th3 * 0.5 * (x1 + x1n)
        a1, a2 = self._th2 + b, self._th2 - b
        e1, e2 = math.expm1(a1 * h), math.expm1(a2 * h)
        self.phi1 = p1 + e1 * (p1 + 0.5 * (u0 + u1) * self._invN / a1)
        self.phi2 = p2 + e2 * (p2 + 0.5 * (u0 - u1) * self._invN / a2)
        self.k += 1
        self._count_contact(x1n)

    def state(self):
        d = self.data
        return np.array([d.qpos[self._qx], d.qvel[self._vx], self.phi1 + self.phi2,
                         self.phi1 - self.phi2])

    def unbalance_force(self) -> float:
        """Radial force the spinning unbalance exerts on the rotor's geometric centre, N:
        ``m_u e (theta'^2 cos theta + theta'' sin theta)`` (from the total momentum)."""
        p, d = self.p, self.data
        if p.unbalance_mass == 0:
            return 0.0
        th, om, al = d.qpos[self._qs], d.qvel[self._vs], d.qacc[self._vs]
        return p.unbalance_mass * p.unbalance_radius * (om * om * math.cos(th)
                                                        + al * math.sin(th))

    def nominal_disturbance(self, d):
        """Injected force plus the unbalance's radial force: the w of eq. (24), N."""
        return np.array([d["force"][0] + self.unbalance_force()])

    def extras(self):
        d = self.data
        return {"spin": float(d.qpos[self._qs]), "spin_rate": float(d.qvel[self._vs]),
                "F_mag": self.force, "contact": float(self.in_contact),
                "touchdowns": float(self.touchdowns),
                "touchdown_time": self.contact_steps * self.dt}


class AMBODEPlant(_AMBPlantBase):
    """Eq. (24) with the true parameters, RK4 per step (u, w held); touchdown stops the rotor
    (position clamped to the clearance, outward speed removed)."""

    def __init__(self, p: AMBParams, dt: float):
        super().__init__(p, dt)
        self.reset()

    def reset(self):
        self._restore()
        self.x = np.array(self.p.x0, dtype=float)
        self._reset_counters()

    def _rhs(self, x, u1, u2, w):
        th1, th2, th3 = self.th
        return np.array(rhs(th1, th2, th3, self.p.m, self.p.N, x, u1, u2, w))

    def step(self, u, d):
        x = rk4_step(self._rhs, np.asarray(self.x, dtype=float), self.dt, float(u[0]),
                     float(u[1]), float(d["force"][0]))
        c = self.p.clearance
        if abs(x[0]) >= c:
            x[0] = math.copysign(c, x[0])
            if x[1] * x[0] > 0:
                x[1] = 0.0
        self.x = x
        self.k += 1
        self._count_contact(float(x[0]))

    def state(self):
        return np.array(self.x, dtype=float)

    def nominal_disturbance(self, d):
        return np.array([d["force"][0]])

    def extras(self):
        x = self.x
        return {"spin": SPIN_ANGLE0, "spin_rate": 0.0,
                "F_mag": self.p.m * self.th[0] * x[2] * x[3],
                "contact": float(self.in_contact), "touchdowns": float(self.touchdowns),
                "touchdown_time": self.contact_steps * self.dt}


def load_model(p: AMBParams, dt: float):
    """Compile ``xml_models/amb/amb.xml`` with the true mass split, unbalance, clearance and
    the physics step ``dt`` (the MJCF values are defaults, not a second source of truth)."""
    import mujoco

    from ..paths import model_path, shared_model
    path = str(model_path("amb", "amb.xml"))
    key = (path, p.m, p.unbalance_mass, p.unbalance_radius, p.clearance, dt)
    return shared_model(key, lambda: _configure(mujoco.MjSpec.from_file(path), p, dt).compile())


def _configure(spec, p: AMBParams, dt: float):
    spec.option.timestep = dt
    spec.body("rotor").mass = p.m - p.unbalance_mass
    unb = spec.body("unbalance")
    unb.mass = p.unbalance_mass
    unb.pos = [p.unbalance_radius, 0.0, unb.pos[2]]
    spec.joint("x1").range = [-p.clearance, p.clearance]
    return spec


def qpos_from_result(model, x_row, extra_row, scale: float = 1.0) -> np.ndarray:
    """Pose the MJCF model from one recorded row: ``x1`` (times ``scale``, since the
    micrometre motion is invisible at true size) and the recorded spin angle."""
    import mujoco
    qpos = np.array(model.qpos0, dtype=float)
    jx = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "x1")
    js = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "spin")
    qpos[model.jnt_qposadr[jx]] = scale * float(x_row[0])
    if len(extra_row) > EXTRA.labels.index("spin"):
        qpos[model.jnt_qposadr[js]] = float(extra_row[EXTRA.labels.index("spin")])
    return qpos


# ---- controller (25)-(26) and reference -------------------------------------------------
@dataclass(frozen=True)
class AMBFlatnessParams:
    """Eqs. (25)-(26). q1 = (q10, q11, q12), q2 = (q20,) (paper: 64000, 4800, 120; 40).
    use_estimate: none or continuous (w_hat and its derivative estimate in (25)-(26)).
    x4_min: |x4| below this (Wb) is singular for (25) (it divides by x4): a configured
    x4(0) there is refused at start-up; reaching it during a run fails the run.
    flux_estimate: also cancel the lumped flux errors e3, e4 (:class:`AMBFluxModel`)."""

    q1: tuple[float, float, float] = (64000.0, 4800.0, 120.0)
    q2: tuple[float] = (40.0,)
    use_estimate: str = "continuous"
    x4_min: float = 1e-6
    #: cancel the flux-channel estimates e3, e4 in (25) (needs observer.lumped = "flux";
    #: docs/FLUX_OBSERVER.md); off: the paper's (25)-(26)
    flux_estimate: bool = False

    def validate(self, where):
        q10, q11, q12 = self.q1
        if not (q10 > 0 and q11 > 0 and q12 > 0 and q12 * q11 > q10):
            raise ConfigError(f"{where}.q1: s^3 + q12 s^2 + q11 s + q10 must be Hurwitz "
                              f"(all > 0 and q12 q11 > q10), got {list(self.q1)}")
        if not self.q2[0] > 0:
            raise ConfigError(f"{where}.q2: q20 must be > 0, got {list(self.q2)}")
        if not self.x4_min > 0:
            raise ConfigError(f"{where}.x4_min: must be > 0 Wb, got {self.x4_min}")


@dataclass(frozen=True)
class AMBSetpointParams:
    """Constant references: rotor position x1 (m) and flux difference x4 (Wb; paper 1e-3)."""

    x1: float = 0.0
    x4: float = 1e-3

    def validate(self, where):
        if self.x4 == 0:
            raise ConfigError(f"{where}.x4: a zero flux reference is singular for (25)")


def _build_controller(params, nominal, reference):
    from ..controllers.flatness import FeedbackLinearization, GuardedFlatness
    if params.flux_estimate:   # the estimate's columns 1, 2 are e3, e4 (check() holds it)
        nominal = AMBFluxModel(nominal.p)
    inner = FeedbackLinearization(nominal, reference, [params.q1, params.q2],
                                  params.use_estimate, lambda y, est: y)
    # (25) divides by x4 (measured: y = x)
    return GuardedFlatness(inner, index=3, threshold=params.x4_min, label="x4", unit="Wb",
                           who="controller (25)")


def _build_reference(params):
    from ..references import Constant, Stack
    return Stack((Constant((params.x1,)), Constant((params.x4,))))


def build_plant(p: AMBParams, dt: float) -> Plant:
    """The true plant of ``engine``: MuJoCo rotor with flux side model, or eq. (24) alone."""
    return (AMBPlant if p.engine == "mujoco" else AMBODEPlant)(p, dt)


def check(scenario) -> None:
    """Refuse what controller (25)-(26) cannot start from, before anything is built: a
    configured x4(0) at its singularity, and a BDO that gives no estimate of w'."""
    if scenario.controller_type != "flatness":
        return
    ctrl, obs = scenario.controller, scenario.observer
    x40 = scenario.params.x0[3]
    if abs(x40) < ctrl.x4_min:
        raise ConfigError(f"params.x0: x4(0) = {x40} Wb is singular for controller (25), "
                          f"which divides by x4; start with |x4(0)| >= controller.x4_min = "
                          f"{ctrl.x4_min} Wb (paper: 0.5e-3)")
    if ctrl.flux_estimate and not (obs.type == "bdo" and obs.lumped == "flux"):
        raise ConfigError("controller.flux_estimate: needs the flux-channel estimate, "
                          "observer.type = 'bdo' with observer.lumped = 'flux' (got type "
                          f"{obs.type!r}, lumped {obs.lumped!r})")
    if ctrl.use_estimate == "continuous" and obs.type == "bdo" and obs.order < 2:
        raise ConfigError("observer.order: controller (25) uses the estimate of w' as well; "
                          "use a BDO of order >= 2 (paper: 2) or use_estimate = 'none'")


def _view(result, model, qpos_fn, speed, fps, max_frames):
    from ..viz.view_amb import amb_view  # lazily: importing a plant must not load meshcat
    return amb_view(result, model, qpos_fn, speed, fps, max_frames)


def _sampling_value(res) -> float:
    """h*'s specification (mjdob.sampling): the last 1 s's peak |x1|."""
    t = res.t
    last = t >= t[-1] - 1.0
    return float(np.max(np.abs(res.column("x", "x1")[last])))


def _register():
    from ..kpis import amb_kpis
    from ..sampling import SamplingSpec
    register_plant(PlantKind(
        "amb", AMBParams, plant=build_plant, nominal=AMBModel,
        controllers={"flatness": Component(AMBFlatnessParams, _build_controller,
                                           "feedback linearization (25)-(26), y = (x1, x4)")},
        references={"setpoint": Component(AMBSetpointParams, _build_reference,
                                          "constant x1 and x4 references")},
        doc="active magnetic bearing, eq. (24): MuJoCo rotor + flux side model",
        scene=("amb", "scene.xml"), qpos_from_result=qpos_from_result, check=check,
        view=_view,
        # x1 within 20 um (a tenth of the touchdown clearance), x4 within 2 % of 1e-3 Wb
        settling_bands={"x1": 2e-5, "x4": 2e-5}, kpis=amb_kpis,
        sampling=SamplingSpec(_sampling_value, 20e-6, "last 1 s: peak |x1| < 20 um", "m"),
        kernel="mjdob.kernels.amb"))


_register()


def touchdown_summary(res) -> dict:
    """Touchdowns of an AMB run from its ``extra`` columns: count, seconds on the touchdown
    bearings, and the tick times at which each new touchdown had happened."""
    if len(res.t) == 0:
        return {"count": 0, "time": 0.0, "times": []}
    count = res.column("extra", "touchdowns")
    new = np.flatnonzero(np.diff(count, prepend=0.0) > 0)
    return {"count": int(count[-1]), "time": float(res.column("extra", "touchdown_time")[-1]),
            "times": [float(t) for t in res.t[new]]}
