"""U-CAT underwater robot, paper Sec. 4.3, eq. (28) with Table 4 — a MuJoCo plant.

State ``x = (X, u, Y, v, psi, r)`` = (x1, ..., x6) of eq. (28): world position X, Y (m),
body surge and sway velocities u, v (m/s), heading psi (rad), yaw rate r (rad/s).
Inputs ``(u1, u2, u3)``: body-frame surge force, sway force (N), yaw moment (N m).
Disturbance of the nominal model ``w = (w1, w2, w3)``: body-frame accelerations (m/s^2,
m/s^2, rad/s^2) added to x2', x4', x6'. The plant's disturbance channel ``wrench`` is a
world-frame force and moment (Fx, Fy in N, Mz in N m) at the centre of mass.

Eq. (28), with the reading notes' fix (``u1/C2``, i.e. ``u1/m11``) and constants decoded
(``m11 = C2 = C3``, ``m22 = C4 = -C1``, ``m33 = C6``, ``C5 = m22 - m11``)::

    m11 u' =  m22 v r - Xuu u|u| + u1 + m11 w1
    m22 v' = -m11 u r - Yvv v|v| + u2 + m22 w2
    m33 r' = -(m22 - m11) u v - Nrr r|r| + u3 + m33 w3

with ``m11 = m + a11``, ``m22 = m + a22``, ``m33 = Iz + a33`` (rigid body plus added mass).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import ConfigError, PlantFailure
from ..references import Circle, CircleParams, Transfer, TransferParams
from ..registry import Component, PlantKind, register_plant
from ..signals import (ESTIMATE_USES, Channel, Estimate, NominalModel, Signals, cols, cos_sin,
                       stack_last)
from .base import Plant


@dataclass(frozen=True)
class UCATParams:
    """Rigid-body and hydrodynamic parameters (SI). Defaults: Table 4 with the public U-CAT
    split into rigid body and added mass (reading notes); see xml_models/ucat/README.md.

    ``x0`` is the initial state in the order (X, u, Y, v, psi, r).
    A mismatch on ``m11``/``m22``/``m33`` is expressed on the added masses, see
    :func:`total_mass_mismatch`.
    """

    m: float = 19.0          # kg, rigid-body mass
    Iz: float = 0.5115       # kg m^2, rigid-body yaw inertia
    a11: float = 40.0        # kg, added mass in surge (-X_u')
    a22: float = 21.0        # kg, added mass in sway (-Y_v')
    a33: float = 2.3064      # kg m^2, added yaw inertia (-N_r')
    Xuu: float = 56.0        # N s^2/m^2
    Yvv: float = 551.0       # N s^2/m^2
    Nrr: float = 0.7226      # N m s^2
    x0: tuple[float, float, float, float, float, float] = (-4.0, 0.0, 4.0, 0.0, 0.0, 0.0)
    #: what may drift during a run (docs/DRIFT.md), with units: every parameter (m and Iz
    #: are written into the MuJoCo model, the rest act through eq. (28) in the plant)
    DRIFTING: ClassVar[dict[str, str]] = {
        "m": "kg", "Iz": "kg m^2", "a11": "kg", "a22": "kg", "a33": "kg m^2",
        "Xuu": "N s^2/m^2", "Yvv": "N s^2/m^2", "Nrr": "N m s^2"}

    @property
    def m11(self) -> float:
        return self.m + self.a11

    @property
    def m22(self) -> float:
        return self.m + self.a22

    @property
    def m33(self) -> float:
        return self.Iz + self.a33

    def validate(self, where):
        for name in ("m", "Iz"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"{where}.{name}: must be > 0, got {getattr(self, name)}")
        for name in ("a11", "a22", "a33", "Xuu", "Yvv", "Nrr"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{where}.{name}: must be >= 0, got {getattr(self, name)}")
        if len(self.x0) != 6:
            raise ConfigError(f"{where}.x0: expected 6 values (X, u, Y, v, psi, r), "
                              f"got {len(self.x0)}")


def total_mass_mismatch(params: UCATParams, name: str, rel: float) -> dict[str, float]:
    """The ``mismatch`` entry that changes ``m11``, ``m22`` or ``m33`` by ``rel`` (relative),
    expressed on the added mass (the rigid body stays as built)."""
    rigid, added = {"m11": ("m", "a11"), "m22": ("m", "a22"), "m33": ("Iz", "a33")}[name]
    a = getattr(params, added)
    total = getattr(params, rigid) + a
    return {added: (total * (1.0 + rel) - getattr(params, rigid)) / a - 1.0}


STATE = Signals(("X", "u", "Y", "v", "psi", "r"), ("m", "m/s", "m", "m/s", "rad", "rad/s"))
INPUT = Signals(("u1", "u2", "u3"), ("N", "N", "N m"))
ACCEL = Signals(("w1", "w2", "w3"), ("m/s^2", "m/s^2", "rad/s^2"))
WRENCH = Signals(("Fx", "Fy", "Mz"), ("N", "N", "N m"))
FLAT = Signals(("X", "Y", "psi"), ("m", "m", "rad"))


def body_accel(p: UCATParams, u, v, r, tau1, tau2, tau3):
    """Eq. (28) body-frame accelerations (u', v', r') for total body-frame forces ``tau``
    (thrust plus disturbance); works on floats and numpy arrays alike (parameters floats
    or ``(B,)`` arrays that broadcast)."""
    m11, m22, m33 = p.m11, p.m22, p.m33
    du = (m22 * v * r - p.Xuu * u * abs(u) + tau1) / m11
    dv = (-m11 * u * r - p.Yvv * v * abs(v) + tau2) / m22
    dr = (-(m22 - m11) * u * v - p.Nrr * r * abs(r) + tau3) / m33
    return du, dv, dr


class UCATModel(NominalModel):
    """Eq. (28) with nominal parameters, and its flatness maps (flat outputs X, Y, psi).

    Every method takes one run ``(6,)`` or a batch ``(B, 6)``; a model stacked with
    :meth:`~mjdob.signals.NominalModel.stack` has ``(B,)`` parameters.

    ============  ====================  ==========================
    index         state ``x``           unit
    ============  ====================  ==========================
    0, 1          X, u                  m, m/s
    2, 3          Y, v                  m, m/s
    4, 5          psi, r                rad, rad/s
    ============  ====================  ==========================
    """

    state, inputs, disturbance = STATE, INPUT, ACCEL
    #: relative degree of each flat output (X, Y, psi)
    flat_orders = (2, 2, 2)
    flat_signals = FLAT
    batchable = True

    def __init__(self, p: UCATParams):
        self.p = p
        g2 = np.zeros((6, 3))
        g2[1, 0] = g2[3, 1] = g2[5, 2] = 1.0
        self.g2 = g2

    def dynamics(self, x, u, w):
        """Eq. (28) in the state order of the class docstring.

        Parameters
        ----------
        x : (..., 6) array
            State.
        u : (..., 3) array
            Body-frame thrust: N, N, N m.
        w : (..., 3) array
            Body-frame disturbance accelerations: m/s^2, m/s^2, rad/s^2.

        Returns
        -------
        (..., 6) array
            x'.
        """
        X, uu, Y, v, psi, r = cols(x)
        c, s = cos_sin(psi)
        u1, u2, u3 = cols(u)
        w1, w2, w3 = cols(w)
        du, dv, dr = body_accel(self.p, uu, v, r, u1, u2, u3)
        return stack_last(c * uu - s * v, du + w1, s * uu + c * v, dv + w2, r, dr + w3)

    # ---- flatness maps (13)/(14) and (16)/(17); w enters (17) only, no derivatives -------
    def flat_outputs(self, x, est: Estimate):
        """[(X, X'), (Y, Y'), (psi, psi')] from the state (relations (16) need no w): three
        (..., 2) arrays (m, m/s; m, m/s; rad, rad/s)."""
        X, uu, Y, v, psi, r = cols(x)
        c, s = cos_sin(psi)
        return [stack_last(X, c * uu - s * v), stack_last(Y, s * uu + c * v),
                stack_last(psi, r)]

    def flat_state(self, ys, est: Estimate) -> np.ndarray:
        """phi_x, eq. (13)/(16): the state (..., 6) from (y_i, y_i') of the three flat
        outputs, ``ys[i]`` of shape (..., >= 2)."""
        X, dX = cols(ys[0])[:2]
        Y, dY = cols(ys[1])[:2]
        psi, r = cols(ys[2])[:2]
        c, s = cos_sin(psi)
        return stack_last(X, c * dX + s * dY, Y, -s * dX + c * dY, psi, r)

    def flat_input(self, x, v, est: Estimate) -> np.ndarray:
        """phi_u, eq. (14)/(17): the input giving (X'', Y'', psi'') = ``v`` from state ``x``
        with disturbance estimate ``est.w``.

        Parameters
        ----------
        x : (..., 6) array
            State.
        v : (..., 3) array
            Asked (X'', Y'', psi''): m/s^2, m/s^2, rad/s^2.
        est : Estimate
            ``est.w`` (..., 3), body-frame accelerations.

        Returns
        -------
        (..., 3) array
            Thrust (u1, u2, u3): N, N, N m.
        """
        p = self.p
        X, uu, Y, vv, psi, r = cols(x)
        c, s = cos_sin(psi)
        v0, v1, v2 = cols(v)
        # body accelerations from world ones: d/dt R^T = r [[0, 1], [-1, 0]] R^T
        du = c * v0 + s * v1 + r * vv
        dv = -s * v0 + c * v1 - r * uu
        dr = v2
        w0, w1, w2 = cols(est.w)
        return stack_last(
            p.m11 * (du - w0) - p.m22 * vv * r + p.Xuu * uu * abs(uu),
            p.m22 * (dv - w1) + p.m11 * uu * r + p.Yvv * vv * abs(vv),
            p.m33 * (dr - w2) + (p.m22 - p.m11) * uu * vv + p.Nrr * r * abs(r),
        )

    def flat_rates(self, x, u, est: Estimate) -> np.ndarray:
        """(X'', Y'', psi'') (..., 3) that input ``u`` (..., 3) produces at state ``x``
        (..., 6) with ``est.w`` — the inverse of :meth:`flat_input`, used to keep the input
        continuous at events."""
        X, uu, Y, vv, psi, r = cols(x)
        c, s = cos_sin(psi)
        u1, u2, u3 = cols(u)
        w0, w1, w2 = cols(est.w)
        du, dv, dr = body_accel(self.p, uu, vv, r, u1, u2, u3)
        du, dv, dr = du + w0, dv + w1, dr + w2
        # d/dt R(psi) (u, v) = R (u', v') + r (-Y', X')
        return stack_last(c * du - s * dv - r * (s * uu + c * vv),
                          s * du + c * dv + r * (c * uu - s * vv), dr)


def _load_model(path: str, p: UCATParams, dt: float):
    """The MJCF hull with the true rigid-body mass and yaw inertia and the physics step:
    a copy of the configuration's one compiled model (:func:`_compile_headless`, shared),
    with its own m and Iz."""
    import copy

    import mujoco
    from ..paths import shared_model
    m = copy.copy(shared_model((path, dt), lambda: _compile_headless(path, dt)))
    body = m.body("hull").id
    m.body_mass[body] = p.m
    m.body_inertia[body, 2] = p.Iz
    # MuJoCo caches inertia-derived constants (e.g. dof_M0) at compile time: recompute
    mujoco.mj_setConst(m, mujoco.MjData(m))
    return m


def _compile_headless(path: str, dt: float):
    """The MJCF compiled without its textures (the scene's skybox and floor are 5 MB a
    model, and 29 ms of the compile's 30; no simulation reads them: the viewers load the
    full scene themselves), Euler at step ``dt``."""
    import mujoco
    spec = mujoco.MjSpec.from_file(path)
    for mat in spec.materials:
        mat.textures = [""] * len(mat.textures)
    for tex in list(spec.textures):
        spec.delete(tex)
    m = spec.compile()
    if m.opt.density != 0 or m.opt.viscosity != 0:
        # its drag would double the damping and it has no added-mass acceleration term
        raise ConfigError(f"ucat MJCF {path}: MuJoCo's fluid model must stay off "
                          "(option density = viscosity = 0)")
    m.opt.timestep = dt
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    return m


class UCATPlant(Plant):
    """The MuJoCo U-CAT (xml_models/ucat) with exact added-mass hydrodynamics.

    Each :meth:`step` solves the full-inertia body-frame equation (28) for the acceleration
    from forces known at the start of the step (thrust = ctrl x gear, the injected wrench,
    damping and Coriolis/Munk terms), and writes into ``qfrc_applied`` the generalized force
    that gives MuJoCo's rigid body (mass matrix ``diag(m, m, Iz)``, zero bias in the planar
    joints) exactly that acceleration. No lagged-acceleration feedback: stable for any
    added-to-rigid mass ratio (here 40/19 in surge). MuJoCo's fluid model stays off.
    """

    state_signals = STATE
    output_signals = STATE         # the full state is measured, as the BDO needs
    input_signals = INPUT
    controlled_signals = FLAT
    channels = (Channel("wrench", WRENCH),)
    # A 0.5-m robot beyond 100 m, 10 m/s or 20 rad/s yaw rate is a diverged simulation
    # (the paper scenarios stay below 4 m, 1.8 m/s and 0.4 rad/s).
    state_bound = np.array([100.0, 10.0, 100.0, 10.0, 1e3, 20.0])

    def __init__(self, p: UCATParams, dt: float, xml: tuple[str, ...] = ("ucat", "scene.xml")):
        import mujoco

        from ..paths import model_path, shared_model
        self._mj = mujoco
        self.p, self.dt, self._p0 = p, dt, p
        path = str(model_path(*xml))
        self.model = shared_model((path, p.m, p.Iz, dt), lambda: _load_model(path, p, dt))
        self.body = self.model.body("hull").id
        self.data = mujoco.MjData(self.model)
        self._check_rigid_body()
        # body-frame (Fx, Fy, Mz) per unit ctrl of each actuator, from the MJCF gears
        self.B = np.array(self.model.actuator_gear[:, [0, 1, 5]]).T.copy()
        self.input_low = np.full(3, -np.inf)
        self.input_high = np.full(3, np.inf)
        self.reset()

    def _check_rigid_body(self) -> None:
        """The step assumes mass matrix diag(m, m, Iz) and no bias force in (X, Y, psi): true
        when the joints are world slide X, slide Y, hinge z through the centre of mass."""
        mj, m, d = self._mj, self.model, self.data
        d.qpos[2], d.qvel[:] = 0.7, (0.3, -0.2, 0.5)
        mj.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mj.mj_fullM(m, d, M)
        want = np.diag([self.p.m, self.p.m, self.p.Iz])
        if M.shape != (3, 3) or not np.allclose(M, want, rtol=1e-9, atol=1e-9) or \
                not np.allclose(d.qfrc_bias, 0.0, atol=1e-6 * self.p.m):
            raise ConfigError("ucat MJCF: expected joints slide X, slide Y, hinge psi through "
                              f"the hull's centre of mass (mass matrix {np.diag(want)}); "
                              f"got mass matrix {M.round(6).tolist()}")

    def set_true_params(self, p: UCATParams) -> None:
        """Change the true parameters mid-run (drift). The rigid-body m and Iz go into the
        plant's own copy of the MuJoCo model (never the shared one) followed by
        ``mj_setConst``; the added masses and damping act through eq. (28) in
        :meth:`step`. ``reset`` returns to the built parameters."""
        if (p.m, p.Iz) != (self.p.m, self.p.Iz):
            from ..drift import refresh_constants, writable_model
            model = writable_model(self)
            model.body_mass[self.body] = p.m
            model.body_inertia[self.body, 2] = p.Iz
            refresh_constants(self)
        self.p = p

    def reset(self):
        mj, d = self._mj, self.data
        if self.p is not self._p0:
            self.set_true_params(self._p0)
        mj.mj_resetData(self.model, d)
        X, uu, Y, v, psi, r = self.p.x0
        c, s = math.cos(psi), math.sin(psi)
        d.qpos[:] = (X, Y, psi)
        d.qvel[:] = (c * uu - s * v, s * uu + c * v, r)
        mj.mj_forward(self.model, d)
        self.k = 0
        self.t = 0.0

    @property
    def time(self):
        return self.t

    def hydro_qacc(self, u, F):
        """World-frame joint accelerations (X'', Y'', psi'') of eq. (28) for thrust
        ``B @ u`` (body frame) and world wrench ``F`` at the current state."""
        d, p = self.data, self.p
        Xd, Yd, r = d.qvel
        psi = d.qpos[2]
        c, s = math.cos(psi), math.sin(psi)
        uu, vv = c * Xd + s * Yd, -s * Xd + c * Yd
        t1, t2, t3 = self.B @ u
        du, dv, dr = body_accel(p, uu, vv, r, t1 + c * F[0] + s * F[1],
                                t2 - s * F[0] + c * F[1], t3 + F[2])
        return c * du - s * dv - r * Yd, s * du + c * dv + r * Xd, dr, (t1, t2, t3, c, s)

    def step(self, u, d):
        data, p = self.data, self.p
        F = d["wrench"]
        ax, ay, ar, (t1, t2, t3, c, s) = self.hydro_qacc(u, F)
        if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(ar)):
            raise PlantFailure(f"ucat: non-finite acceleration at t = {self.t:.6g} s")
        data.ctrl[:] = u
        data.xfrc_applied[self.body, :] = (F[0], F[1], 0.0, 0.0, 0.0, F[2])
        # what MuJoCo adds itself (actuators, xfrc_applied) is removed from M_RB qdd
        data.qfrc_applied[:] = (p.m * ax - (c * t1 - s * t2) - F[0],
                                p.m * ay - (s * t1 + c * t2) - F[1],
                                p.Iz * ar - t3 - F[2])
        self._mj.mj_step(self.model, data)
        self.k += 1
        self.t = self.k * self.dt
        if abs(data.qvel[0]) + abs(data.qvel[1]) > 1e3 or abs(data.qvel[2]) > 1e4:
            raise PlantFailure(f"ucat: velocity diverged ({data.qvel}) at t = {self.t:.6g} s")

    def state(self):
        d = self.data
        Xd, Yd, r = d.qvel
        psi = d.qpos[2]
        c, s = math.cos(psi), math.sin(psi)
        return np.array([d.qpos[0], c * Xd + s * Yd, d.qpos[1], -s * Xd + c * Yd, psi, r])

    def measure(self):
        return self.state()

    def controlled(self):
        q = self.data.qpos
        return np.array([q[0], q[1], q[2]])

    #: the channel a water current's force enters through (disturbance kind ``current``)
    flow_channel = "wrench"

    def position(self) -> tuple[float, float]:
        """World position (X, Y) of the centre of mass, m."""
        q = self.data.qpos
        return float(q[0]), float(q[1])

    def flow_wrench(self, vc) -> np.ndarray:
        """World wrench (Fx, Fy in N, Mz in N m) that a water current of world velocity
        ``vc`` (m/s) adds at the current state: eq. (28)'s quadratic damping acting on the
        velocity relative to the water instead of on the velocity itself,
        ``F_body = (Xuu (u|u| - u_r|u_r|), Yvv (v|v| - v_r|v_r|))``, Mz = 0 (see
        :class:`mjdob.disturbances.Current`)."""
        from .ucat_flow import flow_wrench
        d, p = self.data, self.p
        return np.array(flow_wrench(p.Xuu, p.Yvv, d.qpos[2], d.qvel[0], d.qvel[1],
                                    vc[0], vc[1]))

    def nominal_disturbance(self, d):
        """The wrench as eq. (28)'s w: body-frame force over the true m11, m22, moment over
        the true m33 (the acceleration it causes in the plant)."""
        F = d["wrench"]
        psi = self.data.qpos[2]
        c, s = math.cos(psi), math.sin(psi)
        p = self.p
        return np.array([(c * F[0] + s * F[1]) / p.m11, (-s * F[0] + c * F[1]) / p.m22,
                         F[2] / p.m33])


def qpos_from_result(model, x_row, extra_row=None) -> np.ndarray:
    """Pose the MJCF model from one recorded state row (X, u, Y, v, psi, r): qpos = (X, Y, psi)."""
    x = np.asarray(x_row, float)
    return np.array([x[0], x[2], x[4]])


# ---- controllers --------------------------------------------------------------------------
@dataclass(frozen=True)
class UCATEventParams:
    """Event-based flatness control (19)-(20) on (X, Y, psi). K: decay rates K_i in 1/s;
    eps: event threshold on ||(X, Y, psi) - planned|| (m and rad mixed, as in the paper);
    use_estimate: none, continuous or events; min_dwell: minimum time between events, s
    (0, the default: none; a guard against Zeno behaviour). u_max, du_max: the design's
    nominal thrust limits and rates; condition: clip the command to them, so the observer
    is fed what the thrusters can give (:mod:`mjdob.controllers.conditioning`);
    limit_replans: replans keep the planned nominal input within u_max. Both off by
    default (the paper's design)."""

    K: tuple[float, float, float] = (2.0, 2.0, 2.0)
    eps: float = 0.05
    use_estimate: str = "continuous"
    min_dwell: float = 0.0
    #: the design's nominal thrust limits (N, N, N m) and rates (per s); empty: none
    u_max: tuple[float, ...] = ()
    du_max: tuple[float, ...] = ()
    #: send (and feed the observer) the command clipped to u_max / du_max (conditioning)
    condition: bool = False
    #: replans (19)-(20) slow their decay to keep the planned nominal input within u_max
    limit_replans: bool = False

    def validate(self, where):
        for name in ("u_max", "du_max"):
            v = getattr(self, name)
            if v and (len(v) != 3 or min(v) <= 0):
                raise ConfigError(f"{where}.{name}: expected 3 limits > 0 (u1, u2, u3) or "
                                  f"none, got {list(v)}")
        if (self.condition or self.limit_replans) and not self.u_max:
            raise ConfigError(f"{where}.u_max: condition and limit_replans need the nominal "
                              "thrust limits (3 values, N, N, N m)")
        if self.use_estimate not in ESTIMATE_USES:
            raise ConfigError(f"{where}.use_estimate: allowed: {', '.join(ESTIMATE_USES)}; "
                              f"got {self.use_estimate!r}")
        if len(self.K) != 3 or min(self.K) <= 0:
            raise ConfigError(f"{where}.K: expected 3 rates > 0 (X, Y, psi), got {list(self.K)}")
        if not self.eps > 0:
            raise ConfigError(f"{where}.eps: must be > 0, got {self.eps}")
        if not self.min_dwell >= 0:
            raise ConfigError(f"{where}.min_dwell: must be >= 0 s, got {self.min_dwell}")


@dataclass(frozen=True)
class UCATFlatnessParams:
    """Continuous feedback linearization (18) on X, Y, psi (baseline). poles: the two error
    poles of every output, 1/s; use_estimate: none or continuous."""

    poles: tuple[float, float] = (-2.0, -2.0)
    use_estimate: str = "continuous"

    def validate(self, where):
        if len(self.poles) != 2:
            raise ConfigError(f"{where}.poles: each flat output has relative degree 2, so 2 "
                              f"poles are needed, got {len(self.poles)}")


def _build_event(params, nominal, reference):
    from ..controllers.event import EventFlatness
    ctrl = EventFlatness(nominal, reference, params.K, params.eps, params.use_estimate,
                         min_dwell=params.min_dwell,
                         u_limit=params.u_max if params.limit_replans else None)
    if not params.condition:
        return ctrl
    from ..controllers.conditioning import Conditioned
    return Conditioned(ctrl, params.u_max, params.du_max or (np.inf,) * 3)


def _build_flatness(params, nominal, reference):
    from ..controllers.flatness import FeedbackLinearization, gains_from_poles
    q = gains_from_poles("controller.poles", params.poles)
    return FeedbackLinearization(nominal, reference, [q, q, q], params.use_estimate,
                                 lambda y, est: np.asarray(y, float))


def _view(result, model, qpos_fn, speed, fps, max_frames):
    from ..viz.view_ucat import ucat_view  # lazily: importing a plant must not load meshcat
    return ucat_view(result, model, qpos_fn, speed, fps, max_frames)


def _sampling_value(res) -> float:
    """h*'s specification (mjdob.sampling): the second half's max position error."""
    t = res.t
    last = t >= 0.5 * t[-1]
    z, r = np.asarray(res.z, float)[last, :2], np.asarray(res.y_ref, float)[last, :2]
    return float(np.max(np.linalg.norm(z - r, axis=1)))


def _register():
    from ..sampling import SamplingSpec
    register_plant(PlantKind(
        "ucat", UCATParams, plant=UCATPlant, nominal=UCATModel,
        controllers={
            "event": Component(UCATEventParams, _build_event,
                               "event-based flatness control (19)-(20) on X, Y, psi"),
            "flatness": Component(UCATFlatnessParams, _build_flatness,
                                  "feedback linearization (18) on X, Y, psi (baseline)")},
        references={"circle": Component(CircleParams, Circle,
                                        "circle for (X, Y), quintic for psi"),
                    "transfer": Component(TransferParams, Transfer,
                                          "planned transfer from rest onto a circle")},
        doc="U-CAT underwater robot, eq. (28), MuJoCo with exact added mass",
        scene=("ucat", "scene.xml"), qpos_from_result=qpos_from_result, view=_view,
        # X, Y within the paper's event threshold eps = 0.05 m, psi within 0.1 rad
        settling_bands={"X": 0.05, "Y": 0.05, "psi": 0.1},
        # the paper's rate (100 Hz) gives 0.032 m; up to 12 Hz the error wanders between
        # 0.035 and 0.05 m with the event times, so the bound sits above that scatter
        sampling=SamplingSpec(_sampling_value, 0.1,
                              "second half: max position tracking error < 0.1 m", "m"),
        kernel="mjdob.kernels.ucat"))


_register()
