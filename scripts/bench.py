"""Benchmarks: costs as ratios measured in one run, min and median of repeated runs.

    python scripts/bench.py                  # every section
    python scripts/bench.py ucat hvac        # some sections
    python scripts/bench.py --repeat 5 amb   # more repetitions
    python scripts/bench.py sweep            # serial vs --jobs 2 vs --cluster local:2

Absolute times depend on the machine (and on what else runs on it); the ratios compare
costs measured in the same process, next to each other. Never used in a test.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

TARGETS = {
    # issue 24: CPU time (every thread, the build included) over C mj_step's per step
    "ucat_single": 1.5, "amb_single": 1.5, "ucat_masses": 1.5, "ucat_shared": 1.5,
    "ucat_masses_rss_gib": 1.5, "ucat_perturbed": 1.3, "user_observer": 1.3,
    "hvac_single": 2.0, "hvac_batch_us": 0.2, "import_s": 0.3, "reproduce_s": 30.0,
    "hvac_save_s": 0.5, "hvac_save_mb": 5.0, "jobs_default": 0.95, "warm_start_s": 1.5,
}


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def cpu_timed(fn) -> float:
    """CPU time of every thread of this process (the kernels' member threads too)."""
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def stats(values: list[float]) -> tuple[float, float]:
    return min(values), statistics.median(values)


def line(label: str, values: list[float], unit: str, target: str | None = None,
         at_least: bool = False) -> None:
    lo, med = stats(values)
    goal = ""
    if target is not None:
        best = max(values) if at_least else lo
        ok = "ok" if (best >= TARGETS[target] if at_least else best <= TARGETS[target]) \
            else "MISSED"
        goal = f"   target {'>=' if at_least else '<='} {TARGETS[target]:g} ({ok} at " \
               f"{'max' if at_least else 'min'})"
    print(f"  {label:58s} min {lo:9.3f}  median {med:9.3f} {unit}{goal}", flush=True)


def c_mj_step_us(model, n: int = 100000) -> float:
    """The limit: one ``mujoco.mj_step(m, d, nstep=n)`` call (C, no Python per step) with
    MuJoCo's stage timer off as the kernels run it, CPU us per step (best of 3)."""
    import mujoco

    from mjdob.kernels import base
    data = mujoco.MjData(model)
    best = np.inf
    with base.timer_off():
        for _ in range(3):
            mujoco.mj_resetData(model, data)
            best = min(best, cpu_timed(lambda: mujoco.mj_step(model, data, nstep=n)) / n)
    return 1e6 * best


def _members(name: str, horizon: float, B: int, sets=()) -> list:
    """B members of scenario ``name``: different seeds and 256 distinct true masses (a
    +-10 % spread of the mismatch of its first float parameter, U-CAT's and AMB's m)."""
    import dataclasses

    import mjdob
    sc = mjdob.apply_overrides(mjdob.get_scenario(name), [f"horizon={horizon}", *sets])
    par = next(f.name for f in dataclasses.fields(sc.params)
               if isinstance(getattr(sc.params, f.name), float))
    return [mjdob.apply_overrides(sc, [f"seed={i}", f"mismatch.{par}={0.2 * i / B - 0.1}"])
            for i in range(B)]


#: the perturbed batch of issue 24: a 10-ms sensor delay, an actuator rate limit and a
#: ramp of the sway added mass a22
PERTURBED = ["sensor.delay=0.01", "actuator.rate=[1e4, 1e4, 1e3]", "drift.0.param=a22",
             "drift.0.shape=ramp", "drift.0.start=2.0", "drift.0.duration=5.0",
             "drift.0.amount=0.2"]


def _per_step(fn, scenarios, limit_us: float) -> float:
    """CPU time of ``fn()`` over the scenarios' physics steps, over the limit's."""
    steps = sum(sc.n_ticks * sc.substeps for sc in scenarios)
    return 1e6 * cpu_timed(fn) / steps / limit_us


def bench_mujoco(name: str, model_of, single_h: float, B: int, batch_h: float,
                 repeat: int, key: str) -> None:
    """A single run and a batch of members with distinct masses, CPU time (the build
    included) per physics step over C mj_step on the same model, measured side by side."""
    import mjdob
    sc = mjdob.apply_overrides(mjdob.get_scenario(name), [f"horizon={single_h}"])
    members = _members(name, batch_h, B)
    shared = [mjdob.apply_overrides(members[0], [f"seed={i}"]) for i in range(B)]
    mjdob.run(mjdob.apply_overrides(sc, [f"horizon={4 * sc.dt_control}"]))  # compile
    mjdob.run_batch(members[:16])
    limit, single, batch, same = [], [], [], []
    for _ in range(repeat):
        r = c_mj_step_us(model_of(sc))
        limit.append(r)
        single.append(_per_step(lambda: mjdob.run(sc), [sc], r))
        batch.append(_per_step(lambda: mjdob.run_batch(members, metrics_only=True),
                               members, r))
        same.append(_per_step(lambda: mjdob.run_batch(shared, metrics_only=True), shared, r))
    print(f"{name}: dt_control {sc.dt_control} s, {sc.substeps} physics steps per tick")
    line("the limit: C mj_step(m, d, nstep), timer off, us/step", limit, "us")
    line(f"single {single_h:g}-s run / limit", single, "x", f"{key}_single")
    line(f"B={B} of {batch_h:g} s, {B} distinct masses, per member-step / limit", batch,
         "x", f"{key}_masses" if f"{key}_masses" in TARGETS else None)
    line(f"B={B} of {batch_h:g} s, one shared model, per member-step / limit", same, "x",
         f"{key}_shared" if f"{key}_shared" in TARGETS else None)


def bench_ucat(repeat: int) -> None:
    from mjdob.plants.ucat import UCATPlant
    bench_mujoco("ucat-paper", lambda sc: UCATPlant(sc.params, sc.dt_physics).model,
                 20.0, 256, 15.0, repeat, "ucat")


def bench_amb(repeat: int) -> None:
    from mjdob.plants.amb import load_model
    bench_mujoco("amb-paper", lambda sc: load_model(sc.true_params(), sc.dt_physics),
                 2.0, 64, 0.2, repeat, "amb")


_RSS_CODE = """
import resource, sys, mjdob
sys.path.insert(0, {scripts!r})
from bench import _members
mjdob.run_batch(_members("ucat-paper", 15.0, {B}), metrics_only=True)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20)
"""


def bench_memory(repeat: int) -> None:
    """Peak RSS of a fresh process that runs U-CAT B = 1024 members with distinct masses
    (Linux: ru_maxrss in KiB)."""
    code = _RSS_CODE.format(scripts=str(Path(__file__).parent), B=1024)
    vals = [float(subprocess.run([sys.executable, "-c", code], check=True,
                                 capture_output=True, text=True).stdout.split()[-1])
            for _ in range(repeat)]
    print("ucat-paper, B = 1024 of 15 s, 1024 distinct masses, metrics only")
    line("peak RSS of the process, GiB", vals, "GiB", "ucat_masses_rss_gib")


def bench_perturbed(repeat: int) -> None:
    """The same 64 U-CAT members of 5 s with and without a sensor delay of 10 ms, an
    actuator rate limit and an a22 drift ramp; CPU time per member-step over the limit."""
    import mjdob
    from mjdob.plants.ucat import UCATPlant
    plain = _members("ucat-paper", 5.0, 64)
    perturbed = _members("ucat-paper", 5.0, 64, PERTURBED)
    mjdob.run_batch(perturbed[:2])
    engines = sorted({r.engine for r in mjdob.run_batch(perturbed[:2])})
    a, b, limit = [], [], []
    for _ in range(repeat):
        r = c_mj_step_us(UCATPlant(plain[0].params, plain[0].dt_physics).model)
        limit.append(r)
        a.append(_per_step(lambda: mjdob.run_batch(plain, metrics_only=True), plain, r))
        b.append(_per_step(lambda: mjdob.run_batch(perturbed, metrics_only=True),
                           perturbed, r))
    print(f"ucat-paper, 64 members of 5 s; perturbed runs on engine {', '.join(engines)}")
    line("unperturbed per member-step / limit", a, "x")
    line("perturbed (delay, rate, drift) per member-step / limit", b, "x")
    line("  perturbed / unperturbed", [y / x for x, y in zip(a, b)], "x", "ucat_perturbed")


def bench_levels(repeat: int) -> None:
    """Issue 20's design levels (robust's amb_flux and ucat_real bases) on the compiled
    loop against the generic numpy loop, CPU time of one run each (the kernels run
    conditioning, limited replans, the Transfer reference and the flux-channel BDO)."""
    import mjdob
    for name, horizon in (("ucat-real-thrust", 20.0), ("amb-robust", 0.5)):
        sc = mjdob.apply_overrides(mjdob.get_scenario(name), [f"horizon={horizon}"])
        engine = mjdob.run(sc).engine    # (compiled once, outside the timing)
        kern, gen = [], []
        for _ in range(repeat):
            kern.append(cpu_timed(lambda: mjdob.run(sc)))
            gen.append(cpu_timed(lambda: mjdob.run(sc, engine="numpy")))
        print(f"{name}, {horizon:g} s: default engine {engine}")
        line("  compiled loop, CPU s", kern, "s")
        line("  generic loop, CPU s", gen, "s")
        line("  generic / compiled", [g / k for k, g in zip(kern, gen)], "x")


def bench_user(repeat: int) -> None:
    """scripts/custom_observer.py's observer (registered from the script) against the
    paper's BDO on the same 10-s U-CAT run, CPU time of each."""
    import importlib.util

    import mjdob
    path = Path(__file__).parent / "custom_observer.py"
    spec = importlib.util.spec_from_file_location("custom_observer", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)   # registers its observer
    base = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), ["horizon=10"])
    user = mjdob.apply_overrides(base, [f"observer.type={mod.NAME}",
                                        f"observer.poles=[{mod.POLE}]", "observer.order=1"])
    engine = mjdob.run(user).engine
    bdo, own = [], []
    for _ in range(repeat):
        bdo.append(cpu_timed(lambda: mjdob.run(base)))
        own.append(cpu_timed(lambda: mjdob.run(user)))
    print(f"ucat-paper 10 s: a user-registered observer (engine {engine}) vs the BDO")
    line("user observer / built-in BDO, CPU time", [o / b for o, b in zip(own, bdo)], "x",
         "user_observer")


_WARM_CODE = ("import mjdob; mjdob.run(mjdob.apply_overrides(mjdob.get_scenario("
              "'ucat-paper'), ['horizon=0.1']))")


def bench_warm(repeat: int) -> None:
    """A fresh process with a warm kernel cache to the end of a 0.1-s U-CAT run, wall."""
    subprocess.run([sys.executable, "-c", _WARM_CODE], check=True)   # warm the cache
    vals = [_subprocess_s([sys.executable, "-c", _WARM_CODE]) for _ in range(repeat)]
    print("fresh process, warm cache: import, build, a 0.1-s U-CAT run")
    line("wall time, s", vals, "s", "warm_start_s")


def _hvac_continuous_loop(sc):
    """hvac-paper as one continuous ODE: plant (21), ESO (23) and the flatness law (18)
    evaluated continuously (no sampling), for solve_ivp."""
    from mjdob.plants.hvac import rhs
    from mjdob.signals import Estimate
    from mjdob.sim import build
    parts = build(sc)
    p, eso, ctrl = sc.true_params(), parts.observer, parts.controller
    A, L, g = eso.sys.A, eso.L[:, 0], eso.sys.g
    dist = parts.disturbances

    def f(t, s):
        x1, x2, xh = s[0], s[1], s[2:]
        u = ctrl.step(t, np.array([x1]), Estimate(w=xh[2:3], x=xh[:2])).u
        u = np.clip(u, 0.0, p.u_max)
        dx1, dx2 = rhs(p, x1, x2, u[0], dist.value(0, t)["w"][0])
        dxh = A @ xh + g(np.array([x1]), u) + L * (x1 - xh[0])
        return np.concatenate([[dx1, dx2], dxh])

    return f, np.concatenate([p.x0, eso.x0])


def bench_hvac(repeat: int) -> None:
    """24-h hvac-paper next to the same closed loop as one continuous solve_ivp (LSODA);
    a batch of 1024 members per scenario-tick; saving the result."""
    import tempfile
    from pathlib import Path

    from scipy.integrate import solve_ivp

    import mjdob
    sc = mjdob.get_scenario("hvac-paper")
    mjdob.run(mjdob.apply_overrides(sc, ["horizon=60"]))  # compile
    f, s0 = _hvac_continuous_loop(sc)
    loop, ode, batch, save, size = [], [], [], [], []
    members = _members("hvac-paper", 3600.0, 1024)
    b_ticks = 1024 * (members[0].n_ticks + 1)
    for _ in range(repeat):
        res = [None]
        t_loop = timed(lambda: res.__setitem__(0, mjdob.run(sc)))
        t_ode = timed(lambda: solve_ivp(f, (0.0, sc.horizon), s0, method="LSODA",
                                        rtol=1e-8, atol=1e-10, max_step=60.0))
        loop.append(t_loop)
        ode.append(t_ode)
        batch.append(1e6 * timed(lambda: mjdob.run_batch(members)) / b_ticks)
        with tempfile.TemporaryDirectory() as tmp:
            save.append(timed(lambda: res[0].save(tmp)))
            size.append(sum(p.stat().st_size for p in Path(tmp).iterdir()) / 2**20)
    print(f"hvac-paper: {sc.n_ticks + 1} ticks of {sc.dt_control} s over "
          f"{sc.horizon / 3600:.0f} h")
    line("mjdob.run, s", loop, "s")
    line("continuous loop, solve_ivp LSODA, s", ode, "s")
    line("mjdob.run / solve_ivp", [a / b for a, b in zip(loop, ode)], "x", "hvac_single")
    line("batch of 1024 (1 h), us per scenario-tick", batch, "us", "hvac_batch_us")
    line("Result.save of the 24-h run, s", save, "s", "hvac_save_s")
    line("saved result size, MB", size, "MB", "hvac_save_mb")


def _subprocess_s(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def bench_import(repeat: int) -> None:
    code = "import time; t = time.perf_counter(); import mjdob; print(time.perf_counter() - t)"
    vals = [float(subprocess.run([sys.executable, "-c", code], check=True,
                                 capture_output=True, text=True).stdout) for _ in range(repeat)]
    print("import mjdob (fresh interpreter)")
    line("import time, s", vals, "s", "import_s")


def bench_reproduce(repeat: int) -> None:
    import tempfile
    vals = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            vals.append(_subprocess_s([sys.executable, "-m", "mjdob", "reproduce", "--out",
                                       tmp, "--quiet"]))
    print("mjdob reproduce (wall, all cores)")
    line("wall time, s", vals, "s", "reproduce_s")


def bench_sensors(repeat: int) -> None:
    """The generic loop's cost of sensor and actuator models (mjdob/sensors, actuators) on
    ucat-paper (5 s, 500 ticks of 5 physics steps), as extra us per tick and ratios."""
    import mjdob
    base = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), ["horizon=5"])
    cases = {"ideal": [], "sensor.delay 50 ms (whole ticks)": ["sensor.delay=0.05"],
             "sensor.delay 46 ms (a physics step inside each tick)": ["sensor.delay=0.046"],
             "every sensor field": ["sensor.delay=0.046", "sensor.bias=0.001",
                                    "sensor.quantum=0.001", "sensor.dropout=0.05",
                                    "sensor.outlier_prob=0.01", "sensor.outlier_size=0.1"],
             "actuator limits, rate, 4 ms delay": ["actuator.high=[1e4, 1e4, 1e3]",
                                                   "actuator.rate=1e6", "actuator.delay=0.004"]}
    from mjdob import sim
    scs = {label: mjdob.apply_overrides(base, sets) for label, sets in cases.items()}
    per_tick = {label: [] for label in cases}

    def loop_us(sc) -> float:
        parts = sim.build(sc)   # the build (a MuJoCo compile) is not timed
        try:
            return 1e6 * timed(lambda: sim.run_loop(sc, parts)) / (sc.n_ticks + 1)
        finally:
            parts.plant.close()

    for _ in range(repeat):   # interleaved, so that a busy machine slows every case alike
        for label, sc in scs.items():
            per_tick[label].append(loop_us(sc))
    print("generic loop, ucat-paper, us per tick (and the ratio to the ideal sensor)")
    ideal = per_tick["ideal"]
    for label, vals in per_tick.items():
        line(label, vals, "us")
        if label != "ideal":
            line("  / ideal", [a / b for a, b in zip(vals, ideal)], "x")
    # the models alone (the loop's difference above is within a busy machine's noise)
    from mjdob.sensors import Sensor, SensorSpec
    y, N = np.arange(6.0), 5000

    def sensor_us(spec) -> float:
        sens = Sensor(spec, tuple("abcdef"), 0.002, 5, np.random.default_rng(0))

        def ticks():
            for k in range(N):
                sens.after_noise(k, sens.before_noise(5 * k, y))
                for j in range(1, 5):
                    if sens.wants(5 * k + j):
                        sens.store(5 * k + j, y)
        return 1e6 * timed(ticks) / N
    delay = [sensor_us(SensorSpec(delay=(0.046,))) for _ in range(repeat)]
    line("the delayed sensor alone, us per tick", delay, "us")
    line("  / the ideal loop's tick", [a / min(ideal) for a in delay], "x")


def bench_sweep(repeat: int) -> None:
    """The same 64-run sweep (ucat-paper, 2 designs x 32 replicates, chunks of 8 runs: 8
    tasks) serially, over 2 processes (--jobs 2), on --cluster local:2 (the start of the
    processes or the cluster included) and on an already running LocalCluster of 2
    workers (the start excluded), runs.csv checked identical. Throughput with 20-s runs;
    the overhead per task with 0.1-s runs, whose compute is next to nothing: wall / tasks;
    and Dask's own round trip of an empty task (submit, run, fetch), one after another."""
    import tempfile

    from mjdob import cluster, sweep

    def spec(horizon: float):
        return sweep.spec_from_dict({
            "base": "ucat-paper", "replicates": 32, "set": {"horizon": horizon},
            "grid": {"controller.use_estimate": ["none", "continuous"]}})
    sweep.CHUNK, runs, tasks = 8, 64, 8
    running = cluster.local_cluster(2)
    backends = {"serial": {}, "--jobs 2": {"jobs": 2}, "--cluster local:2": {"cluster": "local:2"},
                "running LocalCluster(2)": {"cluster": running.scheduler_address}}
    walls = {(h, k): [] for h in (20.0, 0.1) for k in backends}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            want = {}
            for h in (20.0, 0.1):  # compile or load the kernels here and on the workers
                want[h] = sweep.run_sweep(spec(h), f"{tmp}/warm{h}").read_bytes()
                sweep.run_sweep(spec(h), f"{tmp}/warm{h}c", cluster=running.scheduler_address)
            for i in range(repeat):
                for (h, name), wall in walls.items():
                    out = Path(tmp) / f"{i}-{h}-{name.split()[0]}"
                    wall.append(timed(lambda: sweep.run_sweep(spec(h), out, **backends[name])))
                    assert (out / "runs.csv").read_bytes() == want[h], name
        import distributed
        with distributed.Client(running.scheduler_address, set_as_default=False) as client:
            trip = [timed(lambda: [client.submit(int, k, pure=False).result()
                                   for k in range(50)]) / 50 for _ in range(repeat)]
    finally:
        running.close()
    print(f"sweep of {runs} runs in {tasks} tasks (ucat-paper); runs.csv identical")
    for name in backends:
        line(f"{name}: runs/s (20-s runs)", [runs / w for w in walls[20.0, name]], "1/s")
    for name in backends:
        line(f"{name}: ms/task (0.1-s runs)", [1e3 * w / tasks for w in walls[0.1, name]],
             "ms")
    line("running cluster: round trip of an empty task, ms", [1e3 * t for t in trip], "ms")
    line("running cluster / serial, wall (20-s runs)",
         [c / s for c, s in zip(walls[20.0, "running LocalCluster(2)"],
                                walls[20.0, "serial"])], "x")
    from mjdob.procpool import auto_jobs
    jobs = auto_jobs(sweep.scenarios(spec(20.0), sweep.expand(spec(20.0))))
    default = "serial" if jobs == 1 else f"--jobs {jobs}"
    if default in backends:
        best = [min(walls[20.0, "serial"][i], walls[20.0, "--jobs 2"][i])
                for i in range(repeat)]
        line(f"--jobs default ({default}) / best of serial, --jobs 2, runs/s",
             [b / d for b, d in zip(best, walls[20.0, default])], "x", "jobs_default",
             at_least=True)


def bench_step(repeat: int) -> None:
    """The step API and controllers as values against the generic loop they run in:
    mjdob.Env fed a run's inputs, and the paper's controller as a user function
    (scripts/function_controller.py), on the HVAC day at 60 s (1441 ticks), CPU time."""
    import mjdob
    sys.path.insert(0, str(Path(__file__).parent))
    from function_controller import paper_controller
    sc = mjdob.get_scenario("hvac-discrete-60s")
    ref = mjdob.run(sc, engine="numpy")
    f = paper_controller(sc)

    def replay():
        env = mjdob.Env(sc)
        env.reset()
        for u in ref.u[:-1]:
            env.step(u)
        env.result(final_u=ref.u[-1])
    loop, env, fn = [], [], []
    for _ in range(repeat):
        loop.append(cpu_timed(lambda: mjdob.run(sc, engine="numpy")))
        env.append(cpu_timed(replay))
        fn.append(cpu_timed(lambda: mjdob.run(sc, controller=f)))
    print("hvac-discrete-60s, 1441 ticks: against run(engine='numpy')")
    line("Env.step replay / numpy loop, CPU time", [e / b for e, b in zip(env, loop)], "x")
    line("function controller / built-in controller, CPU time",
         [e / b for e, b in zip(fn, loop)], "x")


def _toy_compiled(horizon: float, **fields):
    """The composed loop's plant (tests/toy_plant.py, kind toy_compiled) with a BDO,
    feedback linearization, a delayed sensor and a rate-limited actuator."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from toy_plant import toy_spec

    from mjdob.scenario import from_spec
    spec = toy_spec(plant="toy_compiled", horizon=horizon, mismatch={"gain": 0.2},
                    sensor={"delay": [0.004, 0.002]}, actuator={"rate": 40.0},
                    disturbances=[{"kind": "sine", "channel": "force", "amplitude": 1.0,
                                   "frequency": 2.0}])
    spec.update(fields)
    return from_spec(spec)


_COMPOSED_WARM = ("import sys; sys.path.insert(0, {tests!r}); import mjdob, toy_plant; "
                  "from mjdob.scenario import from_spec; r = mjdob.run(from_spec("
                  "toy_plant.toy_spec(plant='toy_compiled', horizon=0.1))); "
                  "assert r.engine == 'composed'")


def bench_composed(repeat: int) -> None:
    """The composed loop (mjdob/kernels/composed.py) on the double integrator, perturbed
    (sensor delay, actuator rate limit): CPU time per physics step against the generic
    loop on the same run, single and B = 64; and a fresh process's wall time (warm cache)."""
    import mjdob
    sc = _toy_compiled(20.0)
    assert mjdob.run(sc).engine == "composed"
    steps = (sc.n_ticks + 1) * sc.substeps
    comp, gen = [], []
    for _ in range(repeat):
        comp.append(cpu_timed(lambda: mjdob.run(sc)) / steps * 1e6)
        gen.append(cpu_timed(lambda: mjdob.run(sc, engine="numpy")) / steps * 1e6)
    print(f"toy_compiled 20 s, {sc.substeps} physics steps per tick, delay + rate limit")
    line("composed loop, us per physics step", comp, "us")
    line("generic loop, us per physics step", gen, "us")
    line("generic / composed, CPU time", [g / c for g, c in zip(gen, comp)], "x")
    members = [_toy_compiled(5.0, seed=i, mismatch={"gain": 0.1 + 0.005 * i})
               for i in range(64)]
    steps = 64 * (members[0].n_ticks + 1) * members[0].substeps
    batch = [cpu_timed(lambda: mjdob.run_batch(members, metrics_only=True)) / steps * 1e6
             for _ in range(repeat)]
    line("composed loop, B = 64, us per member-step", batch, "us")
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    import dataclasses

    import test_composed_loop as tc
    from mjdob.registry import PLANTS, Component
    kind = PLANTS["toy_compiled"]
    PLANTS["toy_compiled"] = dataclasses.replace(kind, controllers={
        **kind.controllers, "pd_user": Component(tc.PDParams, tc._pd)})
    user = _toy_compiled(20.0, controller={"type": "pd_user"})
    assert mjdob.run(user).engine == "composed"
    own = [cpu_timed(lambda: mjdob.run(user)) for _ in range(repeat)]
    fl = [cpu_timed(lambda: mjdob.run(sc)) for _ in range(repeat)]
    line("user compiled controller / built-in (18), composed loop, CPU",
         [o / f for o, f in zip(own, fl)], "x")
    from mjdob.observers.spec import ObserverSpec
    from mjdob.registry import OBSERVERS
    OBSERVERS["toy_lp"] = Component(ObserverSpec, tc._lp_observer)
    uobs = _toy_compiled(20.0, **tc.LP)
    drifting = _toy_compiled(20.0, drift=tc.DRIFT)
    assert {mjdob.run(uobs).engine, mjdob.run(drifting).engine} == {"composed"}
    own = [cpu_timed(lambda: mjdob.run(uobs)) for _ in range(repeat)]
    gen = [cpu_timed(lambda: mjdob.run(uobs, engine="numpy")) for _ in range(repeat)]
    dr = [cpu_timed(lambda: mjdob.run(drifting)) for _ in range(repeat)]
    line("user CompiledObserver / BDO, composed loop, CPU",
         [o / f for o, f in zip(own, fl)], "x")
    line("user CompiledObserver: generic / composed loop, CPU",
         [g / o for g, o in zip(gen, own)], "x")
    line("drift (3 terms on the gain) / none, composed loop, CPU",
         [d / f for d, f in zip(dr, fl)], "x")
    import os
    hv = mjdob.get_scenario("hvac-paper")
    steps = (hv.n_ticks + 1) * hv.substeps
    hand, comp = [], []
    for _ in range(repeat):
        hand.append(cpu_timed(lambda: mjdob.run(hv)) / steps * 1e6)
        os.environ["MJDOB_COMPOSED"] = "hvac"
        try:
            assert mjdob.run(hv).engine == "composed"
            comp.append(cpu_timed(lambda: mjdob.run(hv)) / steps * 1e6)
        finally:
            del os.environ["MJDOB_COMPOSED"]
    print(f"hvac-paper, {hv.n_ticks + 1} ticks, {steps} physics steps")
    line("hand kernel (kernels/hvac.py), us per physics step", hand, "us")
    line("composed loop (MJDOB_COMPOSED=hvac), us per physics step", comp, "us")
    line("composed / hand kernel, CPU time", [c / h for c, h in zip(comp, hand)], "x")
    tests = str(Path(__file__).resolve().parent.parent / "tests")
    code = _COMPOSED_WARM.format(tests=tests)
    subprocess.run([sys.executable, "-c", code], check=True)   # warm the cache
    vals = [_subprocess_s([sys.executable, "-c", code]) for _ in range(repeat)]
    line("fresh process, warm cache, a 0.1-s run, wall", vals, "s")


SECTIONS = {"import": bench_import, "warm": bench_warm, "hvac": bench_hvac,
            "ucat": bench_ucat, "amb": bench_amb, "memory": bench_memory,
            "perturbed": bench_perturbed, "levels": bench_levels, "user": bench_user,
            "reproduce": bench_reproduce, "sensors": bench_sensors,
            "sweep": bench_sweep, "step": bench_step,
            "composed": bench_composed}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sections", nargs="*", metavar="SECTION",
                    help=f"sections to run (default: all): {', '.join(SECTIONS)}")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions (default 3)")
    args = ap.parse_args(argv)
    unknown = [s for s in args.sections if s not in SECTIONS]
    if unknown:
        ap.error(f"unknown section(s) {', '.join(unknown)}; known: {', '.join(SECTIONS)}")
    for name in args.sections or list(SECTIONS):
        print(f"== {name} ==", flush=True)
        SECTIONS[name](args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
