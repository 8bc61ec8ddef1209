"""``mjdob tune``: robust tuning of the belief-side settings, with a certificate.

The spec (:mod:`mjdob.tune_spec`) is a sweep spec whose ``[random]`` table is the
uncertainty set, plus a ``[tune]`` table of design variables. The search:

- **Training**: N draws of the uncertainty set, the same for every candidate of every
  generation (common random numbers): draw r has the seed ``base seed + r`` and the
  random factors of replicate r of :func:`mjdob.sweep.expand` — the runs ``mjdob sweep``
  would make with ``replicates = N``.
- **Objective** (smaller is better), of the spec ratio of each run (largest value / bound
  over the requirements, :func:`mjdob.requirements.spec_ratio`), capped at ``cap`` (a run
  that did not finish counts ``cap``): ``cvar``, the CVaR at level ``alpha`` (CVaR_alpha
  <= 1 implies that at most a 1 - alpha share of the training runs fail; it keeps a slope
  where the share of failures is flat, so the optimizer sees progress before P(fail)
  moves), or ``soft``, the share of failures with each run's step softened to a logistic
  in ln(ratio) of width ``width``: P(fail) itself as width -> 0, blind to runs far beyond
  any design's reach (which a CVaR at a level above 1 - P(fail) looks at only).
- **Optimizer**: CMA-ES (the ``cma`` package) in the unit box of the variables. For a few
  to ~10 bounded continuous variables and a noisy, non-smooth objective it is the
  standard: rank-based (only the order of the objective values matters, so the capped
  CVaR's flat parts and scale do not hurt), invariant to the variables' scaling, and its
  ask/tell interface hands over a whole generation at once — one batch of popsize x N
  runs through the sweep engine (processes or the cluster). scipy's differential
  evolution needs ~15 x d candidates per generation for the same work; optuna's samplers
  are built for sequential trials of hyper-parameters. Generation 0 is the starting
  design (the base scenario's own settings), so the tuned design is never worse on the
  training draws than the start.
- **Validation**: M draws from a separate stream (seeds ``base seed + VALID_OFFSET + v``,
  random factors from a seed sequence with an extra key): the tuned and the starting
  design on the same M draws. With k failures of M, P(fail) <= eps at confidence 1 - beta,
  eps the one-sided Clopper-Pearson bound (:func:`mjdob.statistics.clopper_pearson_upper`).

Files in ``--out``: ``tune.json`` (the spec, every generation's candidates and objective
values, the validation), ``certificate.json``, ``tuned.toml`` (a scenario for ``mjdob
run``), ``report.md``. ``tune.json`` is written after each generation: ``resume=True``
replays the optimizer through the stored generations (checking that it asks for the same
candidates bit for bit) and goes on, so a search stopped by Ctrl-C ends as if it had not
been.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .errors import ConfigError
from .tune_spec import TuneSettings, Var

#: validation seeds start here above the base seed; training seeds are base seed + 0 ..
#: N - 1 with N <= 100 000 (tune_spec), so the two sets of seeds never meet
VALID_OFFSET = 1_000_000
#: the validation draws' seed-sequence key, next to the sweep's draw key
VALID_KEY = 0x7A11D
FORBIDDEN = ("grid", "replicates")


@dataclass(frozen=True)
class TuneSpec:
    sweep: Any                 # mjdob.sweep.SweepSpec: base, set, random, requirements
    tune: TuneSettings
    path: str = ""

    def to_dict(self) -> dict:
        from .requirements import to_dicts
        return {"sweep": self.sweep.to_dict(), "requirement": to_dicts(self.sweep.requirements),
                "tune": self.tune.to_dict()}


# ---- the spec ----------------------------------------------------------------------------
def load_spec(path: str | Path) -> TuneSpec:
    from .sweep import read_toml
    path = Path(path)
    data = read_toml(path, "tune spec")
    base = data.get("base")
    if isinstance(base, str) and base.endswith(".toml") and not Path(base).is_absolute():
        data = {**data, "base": str(path.parent / base)}   # relative to the spec
    return spec_from_dict(data, str(path))


def spec_from_dict(data: Mapping[str, Any], path: str = "") -> TuneSpec:
    from . import tune_spec
    from .sweep import spec_from_dict as sweep_spec
    if not isinstance(data, Mapping):
        raise ConfigError(f"tune spec: expected a table, got {type(data).__name__}")
    for k in FORBIDDEN:
        if k in data:
            raise ConfigError(f"tune spec: {k}: not in a tune spec (the designs are the "
                              "candidates of [tune.vars]; the draws are tune.train and "
                              "tune.validate)")
    if "tune" not in data:
        raise ConfigError("tune spec: no [tune] table (the variables and the draws)")
    rest = {k: v for k, v in data.items() if k != "tune"}
    sweep = sweep_spec(rest)
    if not sweep.requirements:
        raise ConfigError("tune spec: no [[requirement]]: P(fail) needs what a run must meet")
    settings = tune_spec.parse(data["tune"])
    for v in settings.vars:
        for table in ("set", "random"):
            if v.path in getattr(sweep, table):
                raise ConfigError(f"tune.vars.{v.path}: also in [{table}]; a variable is "
                                  "set by the search only")
    spec = TuneSpec(sweep, settings, path)
    start_values(spec, base_scenario(spec))   # every variable fits the base scenario
    return spec


def base_scenario(spec: TuneSpec):
    from .sweep import base_scenario as base
    return base(spec.sweep)


# ---- designs -----------------------------------------------------------------------------
def _poles(section: Mapping, where: str) -> list[float]:
    poles = section.get("poles")
    if not isinstance(poles, (list, tuple)) or not poles:
        raise ConfigError(f"tune.vars.{where}: this {where.split('.')[0]} has no poles "
                          f"(its fields: {', '.join(sorted(section))}); tune its own fields")
    return [float(p) for p in poles]


def start_values(spec: TuneSpec, base) -> dict[str, Any]:
    """The starting design's value of every variable (bandwidth / spread fitted to the
    poles: bandwidth = -p0, spread = p1 / p0 - 1)."""
    d = base.to_dict()
    out = {}
    for v in spec.tune.vars:
        sec, _, name = v.path.partition(".")
        if name in ("bandwidth", "spread") and name not in d[sec]:
            p = _poles(d[sec], v.path)
            out[v.path] = -p[0] if name == "bandwidth" else \
                (p[1] / p[0] - 1.0 if len(p) > 1 else 0.0)
            continue
        node: Any = d
        for part in v.path.split("."):
            if isinstance(node, list) and part.isdigit() and int(part) < len(node):
                node = node[int(part)]
            elif isinstance(node, Mapping) and part in node:
                node = node[part]
            else:
                raise ConfigError(f"tune.vars.{v.path}: no such field in the base scenario "
                                  f"{base.name} (see 'mjdob show {base.name}')")
        out[v.path] = node
    try:
        design_scenario(spec, base, {v.path: v.decode(v.encode(out[v.path]))
                                     for v in spec.tune.vars})
    except ConfigError as err:
        raise ConfigError(f"tune.vars: the starting point is not a valid design: {err}") from None
    return out


def overrides(spec: TuneSpec, base, values: Mapping[str, Any]) -> tuple[str, ...]:
    """The --set overrides of a design (variable -> value); bandwidth / spread become the
    section's poles ``-bandwidth (1 + spread i)``."""
    from .sweep import _toml
    d = base.to_dict()
    out, derived = [], {}
    for path, value in values.items():
        sec, _, name = path.partition(".")
        if name in ("bandwidth", "spread") and name not in d[sec]:
            derived.setdefault(sec, {})[name] = float(value)
        else:
            out.append(f"{path}={_toml(value)}")
    for sec, dv in derived.items():
        p = _poles(d[sec], f"{sec}.bandwidth")
        bw = dv.get("bandwidth", -p[0])
        spread = dv.get("spread", p[1] / p[0] - 1.0 if len(p) > 1 else 0.0)
        n = len(p)
        order = values.get("observer.order", d[sec].get("order"))
        if sec == "observer" and d[sec].get("type") == "bdo" and order:
            n = int(order)   # a BDO has one pole per estimated derivative
        poles = ", ".join(repr(-bw * (1.0 + spread * i)) for i in range(n))
        out.append(f"{sec}.poles=[{poles}]")   # one line (tomli_w breaks arrays)
    return tuple(out)


def design_scenario(spec: TuneSpec, base, values: Mapping[str, Any]):
    from .scenario import apply_overrides
    return apply_overrides(base, list(overrides(spec, base, values)))


def decode(spec: TuneSpec, u) -> dict[str, Any]:
    return {v.path: v.decode(x) for v, x in zip(spec.tune.vars, u)}


# ---- draws -------------------------------------------------------------------------------
def draws(spec: TuneSpec, base, n: int, validation: bool) -> list[tuple[int, dict]]:
    """(seed, random factors) of the n training draws (as :func:`mjdob.sweep.expand`
    draws replicate r) or of the n validation draws (their own seed sequence and seeds)."""
    from .sweep import _DRAW_KEY, draw
    out = []
    for r in range(n):
        key = [base.seed, r, _DRAW_KEY] + ([VALID_KEY] if validation else [])
        rng = np.random.default_rng(key)
        factors = {k: draw(spec.sweep.random[k], rng, f"sweep.random.{k}")
                   for k in spec.sweep.random}
        out.append((base.seed + (VALID_OFFSET if validation else 0) + r, factors))
    return out


# ---- running -----------------------------------------------------------------------------
class Runner:
    """Runs designs on draws through the sweep engine: one batch per call (chunks of
    :data:`mjdob.sweep.CHUNK` runs over ``jobs`` processes or a Dask ``cluster``)."""

    def __init__(self, spec: TuneSpec, jobs: int | None = 1, cluster: str | None = None,
                 log: Callable[[str], None] | None = None):
        self.spec, self.jobs, self.cluster, self.log = spec, jobs, cluster, log
        self.base = base_scenario(spec)
        self.runs = 0

    def rows(self, designs: list[Mapping[str, Any]], drawn: list[tuple[int, dict]],
             what: str = "") -> list[list[dict]]:
        """Per design, its rows on ``drawn`` (in draw order)."""
        from .scenario import apply_overrides
        from .sweep import CHUNK, RunPlan, _run_chunks, _toml
        plans, scs, invalid = [], [], {}
        for i, values in enumerate(designs):
            try:
                sc = design_scenario(self.spec, self.base, values)
            except ConfigError as err:   # e.g. gains that are not Hurwitz: a failed design
                invalid[i] = str(err)
                continue
            for r, (seed, factors) in enumerate(drawn):
                over = tuple(f"{k}={_toml(v)}" for k, v in factors.items()) + (f"seed={seed}",)
                plans.append(RunPlan(len(plans), r, seed, factors, over))
                scs.append(apply_overrides(sc, list(over)))
        jobs = self.jobs
        if jobs is None:
            from .procpool import auto_jobs
            jobs = 1 if self.cluster is not None or not scs else auto_jobs(scs)
        chunks = [list(range(i, min(i + CHUNK, len(plans)))) for i in range(0, len(plans), CHUNK)]
        got: dict[int, dict] = {}
        for chunk, rows in _run_chunks(chunks, scs, plans, jobs, None, self.cluster, self.log):
            for i, row in zip(chunk, rows):
                got[i] = row
            if self.log is not None:
                self.log(f"tune: {what}: {len(got)}/{len(plans)} runs")
        self.runs += len(plans)
        out, k = [], 0
        for i in range(len(designs)):
            if i in invalid:
                out.append([{"run": None, "replicate": r, "seed": seed, "status": "failed",
                             "failure": f"invalid design: {invalid[i]}"}
                            for r, (seed, _) in enumerate(drawn)])
            else:
                out.append([got[k + r] for r in range(len(drawn))])
                k += len(drawn)
        return out


def ratios(spec: TuneSpec, rows: list[dict]) -> list[float]:
    from .requirements import spec_ratio
    return [spec_ratio(spec.sweep.requirements, r) for r in rows]


def objective(spec: TuneSpec, rows: list[dict]) -> float:
    """The objective of a design's training rows (see the module): ``cvar``, CVaR_alpha of
    the capped spec ratios, or ``soft``, the mean of logistic(ln(ratio) / width)."""
    from .statistics import cvar
    t = spec.tune
    capped = [min(t.cap, x) if not math.isnan(x) else t.cap for x in ratios(spec, rows)]
    if t.objective == "soft":
        return float(np.mean([soft_step(x, t.width) for x in capped]))
    return cvar(capped, t.alpha)


def soft_step(ratio: float, width: float) -> float:
    """1 / (1 + exp(-ln(ratio) / width)): 1/2 at the bound, -> 1 above it, -> 0 below it
    (the step of a failure, softened over a relative band ~ width around the bound)."""
    if ratio <= 0.0:
        return 0.0
    z = -math.log(ratio) / width
    return 1.0 / (1.0 + math.exp(z)) if z < 700 else 0.0


def failures(spec: TuneSpec, rows: list[dict]) -> int:
    from .requirements import lost
    return sum(lost(spec.sweep.requirements, r) for r in rows)


# ---- the search --------------------------------------------------------------------------
def generations(spec: TuneSpec, budget: int | None = None) -> int:
    """Generations of the search within ``budget`` training runs (at least 1; generation
    0, the starting design, is N runs of the budget)."""
    t = spec.tune
    budget = t.budget if budget is None else budget
    return max(1, (budget - t.train) // (t.popsize * t.train))


def _optimizer(spec: TuneSpec, x0):
    try:
        import cma
    except ImportError:
        raise ConfigError("tune: needs the cma package (CMA-ES): pip install "
                          "'mjdob[tune]'") from None
    t = spec.tune
    opts = {"bounds": [0.0, 1.0], "popsize": t.popsize, "seed": t.seed, "verbose": -9,
            "tolx": 1e-4, "tolfun": 0.0, "tolflatfitness": 10 ** 9, "maxiter": 10 ** 9}
    if len(x0) == 1:   # cma 4.x: its bound on the step (maxstd) fails in one dimension
        opts["maxstd"] = math.inf
    return cma.CMAEvolutionStrategy(list(x0), t.sigma, opts)


def run_tune(spec: TuneSpec, out: str | Path, budget: int | None = None, jobs: int | None = 1,
             cluster: str | None = None, resume: bool = False,
             log: Callable[[str], None] | None = None) -> Path:
    """The search, the validation and the files (see the module); returns ``out``."""
    from . import tune_report
    from .preflight import check_output_dir
    if budget is not None and (isinstance(budget, bool) or not isinstance(budget, int)
                               or budget < 1):
        raise ConfigError(f"--budget: expected a whole number of runs >= 1, got {budget!r}")
    if cluster is not None:
        from .cluster import check
        cluster = check(cluster)
    say = log or (lambda text: None)
    out = Path(out)
    hist_path = out / "tune.json"
    if resume and hist_path.exists():
        hist = tune_report.read_history(hist_path, spec)
    else:
        if hist_path.exists():
            raise ConfigError(f"--out: {out} holds a tune.json already; use --resume to go "
                              "on with it, or a new folder")
        check_output_dir("--out", out)
        hist = {"spec": spec.to_dict(), "generations": [], "validation": None}
    t = spec.tune
    gens = generations(spec, budget)
    runner = Runner(spec, jobs, cluster, say)
    base = runner.base
    say(f"tune: {base.name}: {len(t.vars)} variable(s) ({', '.join(v.path for v in t.vars)}); "
        f"{t.train} training draws; starting design, then {gens} generation(s) of "
        f"{t.popsize} candidates ({t.train + gens * t.popsize * t.train} runs), then "
        f"{t.validate} validation draws for the tuned and the starting design "
        f"({2 * t.validate} runs)")
    train = draws(spec, base, t.train, validation=False)
    start = start_values(spec, base)
    x0 = [v.encode(start[v.path]) for v in t.vars]
    stored = hist["generations"]
    if not stored:   # generation 0: the starting design itself (the base scenario's)
        rows = runner.rows([{}], train, "the starting design")[0]
        stored.append({"generation": 0, "u": [x0], "designs": [_plain(start)],
                       "objective": [objective(spec, rows)],
                       "failures": [failures(spec, rows)]})
        tune_report.write_history(hist_path, hist)
    es = _optimizer(spec, x0)
    for g in range(1, gens + 1):
        if es.stop():
            say(f"tune: CMA-ES stopped after generation {g - 1}: {dict(es.stop())}")
            break
        asked = es.ask()
        if g < len(stored):
            if not np.array_equal(np.array(asked), np.array(stored[g]["u"])):
                raise ConfigError(f"--resume: {hist_path}: generation {g} differs from the "
                                  "one the optimizer asks for now (another cma version?); "
                                  "use a new --out folder")
            es.tell(asked, stored[g]["objective"])
            continue
        designs = [decode(spec, u) for u in asked]
        rows = runner.rows(designs, train, f"generation {g}/{gens}")
        values = [objective(spec, rs) for rs in rows]
        es.tell(asked, values)
        stored.append({"generation": g, "u": [list(map(float, u)) for u in asked],
                       "designs": [_plain(d) for d in designs], "objective": values,
                       "failures": [failures(spec, rs) for rs in rows]})
        tune_report.write_history(hist_path, hist)
        best = min(min(s["objective"]) for s in stored)
        say(f"tune: generation {g}/{gens}: best objective {min(values):.4g} "
            f"(so far {best:.4g}; starting design {stored[0]['objective'][0]:.4g})")
    best_u, best_design, best_f = tune_report.best(stored)
    if hist["validation"] is None or hist["validation"]["design"] != _plain(best_design):
        valid = draws(spec, base, t.validate, validation=True)
        tuned_rows, start_rows = runner.rows([best_design, {}], valid, "validation")
        hist["validation"] = {"design": _plain(best_design), "u": list(best_u),
                              "training_objective": best_f,
                              "seeds": [s for s, _ in valid],
                              "tuned": tuned_rows, "start": start_rows}
        tune_report.write_history(hist_path, hist)
    tuned = design_scenario(spec, base, best_design)
    tune_report.write_outputs(out, spec, hist, base, tuned, overrides(spec, base, best_design),
                              margins(spec, base, tuned, say))
    say(f"tune: wrote {out / 'certificate.json'}, tuned.toml, tune.json, report.md")
    return out


def margins(spec: TuneSpec, base, tuned, say: Callable[[str], None]) -> list[dict]:
    """``mjdob margin`` of each ``tune.margin`` parameter for the tuned and the starting
    design (nominal plant, the base scenario's seed)."""
    from .margin import FromRows, search
    out = []
    for p in spec.tune.margin:
        for name, sc in (("tuned", tuned), ("start", base)):
            say(f"tune: margin of {p}, {name} design")
            m = search(sc, p, FromRows(spec.sweep.requirements))
            out.append({"param": p, "design": name, **m.to_dict()})
    return out


def _plain(values: Mapping[str, Any]) -> dict:
    return json.loads(json.dumps(dict(values)))
