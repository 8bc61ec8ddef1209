"""Benchmarks: costs as ratios measured in one run (never timed tests).

    python scripts/bench.py            # every section
    python scripts/bench.py hvac       # one section

Each section prints figures and ratios; absolute times depend on the machine.
"""
from __future__ import annotations

import sys
import time

import numpy as np


def timeit(fn, repeat: int = 5) -> float:
    """Best wall time of ``repeat`` calls, s."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _hvac_continuous_loop(sc):
    """hvac-paper as one continuous ODE: plant (21), ESO (23) and the flatness law (18)
    evaluated continuously (no sampling), for solve_ivp."""
    from mjdob.observers.base import Estimate
    from mjdob.sim import build
    from mjdob.plants.hvac import rhs
    parts = build(sc)
    p, eso, ctrl = sc.true_params(), parts.observer, parts.controller
    A, L, g = eso.sys.A, eso.L[:, 0], eso.sys.g
    dist = parts.disturbances
    u_max = p.u_max

    def f(t, s):
        x1, x2, xh = s[0], s[1], s[2:]
        est = Estimate(w=xh[2:3], x=xh[:2])
        u = ctrl.step(t, np.array([x1]), est).u
        u = np.clip(u, 0.0, u_max)
        w = dist.value(0, t)["w"][0]
        dx1, dx2 = rhs(p, x1, x2, u[0], w)
        dxh = A @ xh + g(np.array([x1]), u) + L * (x1 - xh[0])
        return np.concatenate([[dx1, dx2], dxh])

    s0 = np.concatenate([p.x0, eso.x0])
    return f, s0


def bench_hvac() -> None:
    """Cost of one controller tick of hvac-paper; the 24-h run next to the same closed loop
    integrated by solve_ivp as one continuous ODE."""
    import mjdob
    from scipy.integrate import solve_ivp
    sc = mjdob.get_scenario("hvac-paper")
    t0 = time.perf_counter()
    res = mjdob.run(sc)
    t_loop = time.perf_counter() - t0
    n = len(res.t)
    f, s0 = _hvac_continuous_loop(sc)
    t0 = time.perf_counter()
    sol = solve_ivp(f, (0.0, sc.horizon), s0, method="LSODA", rtol=1e-8, atol=1e-10,
                    t_eval=res.t[::3000], max_step=60.0)
    t_ode = time.perf_counter() - t0
    dx = np.abs(sol.y[:2].T - res.x[::3000][: sol.y.shape[1]]).max()
    from mjdob.plants.hvac import HVACPlant
    plant = HVACPlant(sc.params, sc.dt_physics)
    u, d = np.array([0.1]), {"w": np.array([0.01])}
    t_step = timeit(lambda: [plant.step(u, d) for _ in range(10000)]) / 10000
    print(f"hvac-paper: {n} ticks of {sc.dt_control} s over {sc.horizon / 3600:.0f} h")
    print(f"  sampled loop (mjdob.run):   {t_loop:8.2f} s  = {1e6 * t_loop / n:6.1f} us per tick")
    print(f"  plant ODE step alone:       {1e6 * t_step:8.2f} us  -> tick / plant step = "
          f"{t_loop / n / t_step:5.1f}")
    print(f"  continuous loop, solve_ivp: {t_ode:8.2f} s  ({sol.nfev} rhs evaluations, "
          f"status {sol.status})")
    print(f"  ratio sampled / continuous: {t_loop / t_ode:8.2f}")
    print(f"  max |x_sampled - x_continuous| = {dx:.3g} K")


def _mujoco_loop_vs_raw(name: str, plant, warm_horizon: float, u, dist, what: str) -> None:
    """Cost of one closed-loop physics step of scenario ``name`` (the whole mjdob.run over
    its physics steps: side models, disturbances, observer and controller included) next to
    one ``plant.step`` and one raw mj_step of the same MuJoCo model, all in this run."""
    import mujoco

    import mjdob
    sc = mjdob.get_scenario(name)
    mjdob.run(mjdob.apply_overrides(sc, [f"horizon={warm_horizon}"]))  # warm up caches
    t0 = time.perf_counter()
    res = mjdob.run(sc)
    t_loop = time.perf_counter() - t0
    n_phys = (len(res.t) - 1) * sc.substeps
    m, d = plant.model, plant.data
    n = 20000
    t_raw = timeit(lambda: [mujoco.mj_step(m, d) for _ in range(n)]) / n
    plant.reset()
    t_plant = timeit(lambda: [plant.step(u, dist) for _ in range(n)]) / n
    per_step = t_loop / n_phys
    print(f"{name}: {len(res.t)} ticks of {sc.dt_control} s, {n_phys} physics steps of "
          f"{sc.dt_physics} s, {res.metrics['n_events']} events, status {res.status}")
    print(f"  closed loop (mjdob.run):  {t_loop:8.2f} s  = {1e6 * per_step:6.2f} us per "
          "physics step")
    print(f"  plant.step ({what}): {1e6 * t_plant:6.2f} us")
    print(f"  raw mj_step, same model:  {1e6 * t_raw:8.2f} us")
    print(f"  ratio closed-loop step / raw mj_step: {per_step / t_raw:6.1f}")
    print(f"  ratio plant.step / raw mj_step:       {t_plant / t_raw:6.1f}")
    print(f"  real-time factor of the closed loop:  {sc.horizon / t_loop:6.3f}")


def bench_ucat() -> None:
    """ucat-paper: hydrodynamics, OU disturbance, BDO and event controller per step."""
    import mjdob
    from mjdob.plants.ucat import UCATPlant
    sc = mjdob.get_scenario("ucat-paper")
    plant = UCATPlant(sc.params, sc.dt_physics)
    plant.data.ctrl[:] = (5.0, -3.0, 0.1)
    _mujoco_loop_vs_raw("ucat-paper", plant, 1.0, np.array([5.0, -3.0, 0.1]),
                        {"wrench": np.array([1.0, -1.0, 0.03])}, "hydro + mj_step")


def bench_amb() -> None:
    """amb-paper: flux side model, disturbance, BDO (27) and controller (25)-(26) per step."""
    import mjdob
    from mjdob.plants.amb import AMBPlant
    sc = mjdob.get_scenario("amb-paper")
    plant = AMBPlant(sc.true_params(), sc.dt_physics)
    _mujoco_loop_vs_raw("amb-paper", plant, 0.01, np.array([0.1, -0.2]),
                        {"force": np.array([0.1])}, "flux + mj_step")


SECTIONS = {"hvac": bench_hvac, "ucat": bench_ucat, "amb": bench_amb}


def main(argv: list[str]) -> int:
    names = argv or list(SECTIONS)
    for name in names:
        if name not in SECTIONS:
            print(f"unknown section {name!r}; known: {', '.join(SECTIONS)}")
            return 2
        print(f"== {name} ==")
        SECTIONS[name]()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
