"""Which draws of an HVAC tune study can any controller hold? (issue 21, docs/TUNING.md)

The bound is the best any input can do against the load. Eq. (21) is cooperative (x1'
rises with x2, x2' with x1) and, where the zone air is warmer than the supply air
(x1 > Ts), x1' falls as u rises. By the comparison theorem (Kamke's condition checked
where the two trajectories touch), full cooling from t = 0, u = u_max throughout, gives
the lowest x2(t) that any admissible input 0 <= u(t) <= u_max reaches, with the true
parameters and the true load, provided x1 > Ts along it (checked: ``min_x1_minus_Ts``).
So if, on that trajectory, x2 - r exceeds the requirement's bound somewhere in the
requirement's window, NO controller holds the draw: not a better-tuned one, not one that
knows the true parameters. The integration is scipy's LSODA at rtol 1e-10, split at the
load's steps (independent of the simulator's RK4).

    python scripts/hvac_oracle.py                      # hvac-20 study, its 300 validation draws
    python scripts/hvac_oracle.py SPEC.toml --certificate docs/tuning/hvac-20-certificate.json
    python scripts/hvac_oracle.py --no-runs            # the bound only (seconds)

With a certificate, the starting and the tuned design are run on the same validation
draws (through mjdob.tune's runner, as the study ran them) and their failures counted over
all draws and over the holdable ones. About 1.5 min per design on a free core.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "mjdob" / "suites" / "tune" / "hvac-20.toml"
CERTIFICATE = ROOT / "docs" / "tuning" / "hvac-20-certificate.json"


def load_terms(scenario):
    """The load w(t) (K/s) of the scenario's deterministic terms on channel w, and the
    times where it jumps. Other kinds (noise, pulses, ...) are refused by name: the bound
    needs the load exactly."""
    from mjdob.errors import ConfigError
    terms, jumps = [], []
    for i, term in enumerate(scenario.disturbances):
        kind = type(term).__name__
        if kind == "Constant":
            terms.append(lambda t, v=float(term.value): v)
        elif kind == "Step":
            terms.append(lambda t, s=term.time, v=float(term.value): v if t >= s else 0.0)
            jumps.append(float(term.time))
        elif kind == "Sine":
            terms.append(lambda t, a=float(term.amplitude), f=term.frequency,
                         p=float(term.phase): a * math.sin(2 * math.pi * f * t + p))
        elif kind == "Ramp":
            terms.append(lambda t, s=term.start, k=float(term.slope), e=term.stop:
                         k * (min(t, e if e is not None else t) - s) if t >= s else 0.0)
        else:
            raise ConfigError(f"disturbances.{i}.kind: the oracle takes constant, step, sine "
                              f"and ramp loads, got {kind.lower()}")
    return (lambda t: sum(f(t) for f in terms)), sorted(jumps)


def full_cooling(scenario, t_eval: np.ndarray):
    """(x1, x2) at ``t_eval`` with u = u_max from t = 0, the TRUE parameters and load;
    scipy LSODA (stiff: C1 R ~ 20 s, C2 R ~ 4 h), rtol 1e-10, restarted at every jump of the load."""
    p = scenario.true_params()
    w, jumps = load_terms(scenario)

    def rhs(t, x):
        x1, x2 = x
        return [p.cp / p.C1 * (p.Ts - x1) * p.u_max + (x2 - x1) / (p.C1 * p.R)
                + (p.To - x1) / (p.C1 * p.Ro) + w(t), (x1 - x2) / (p.C2 * p.R)]

    edges = [0.0] + [s for s in jumps if 0.0 < s < scenario.horizon] + [scenario.horizon]
    x, out = np.array(p.x0, float), np.empty((2, len(t_eval)))
    for a, b in zip(edges[:-1], edges[1:]):
        sol = solve_ivp(rhs, (a, b), x, method="LSODA", rtol=1e-10, atol=1e-10,
                        dense_output=True)
        inside = (t_eval >= a) & (t_eval <= b)
        if inside.any():
            out[:, inside] = sol.sol(t_eval[inside])
        x = sol.y[:, -1]
    return out[0], out[1]


def bound(scenario, requirement, step: float = 10.0) -> dict:
    """The full-cooling bound of one draw against one x2 requirement (max |x2 - r| over
    the last third): ``excess`` = largest x2 - r - bound over the window (> 0: no input
    holds the draw), and ``min_x1_minus_Ts`` over the whole run (> 0: the bound holds)."""
    from mjdob.sim import build
    H = scenario.horizon
    t = np.arange(0.0, H + step / 2, step)
    x1, x2 = full_cooling(scenario, t)
    parts = build(scenario)
    try:
        r = np.array([parts.reference(ti)[0] for ti in t])
    finally:
        parts.plant.close()
    win = t >= 2.0 * H / 3.0
    return {"excess": float(np.max(x2[win] - r[win]) - requirement.bound),
            "min_x1_minus_Ts": float(np.min(x1) - scenario.true_params().Ts)}


def draw_scenarios(spec, base, n: int):
    """The study's n validation draws of ``base`` (mjdob.tune.draws)."""
    from mjdob import tune
    from mjdob.scenario import apply_overrides
    from mjdob.sweep import _toml
    return [apply_overrides(base, [f"{k}={_toml(v)}" for k, v in f.items()] + [f"seed={s}"])
            for s, f in tune.draws(spec, base, n, True)]


def holdable(spec, n: int) -> tuple[np.ndarray, list[dict]]:
    """Per validation draw: False where no admissible input holds it (full cooling leaves
    the band and the bound applies: x1 > Ts along it), True otherwise (a draw where the
    zone air falls below the supply air is not claimed infeasible), and its bound."""
    from mjdob import tune
    (req,) = [r for r in spec.sweep.requirements if r.label == "x2"]
    if req.metric != "steady_max_tracking_error":
        raise SystemExit(f"hvac_oracle: the bound is for steady_max_tracking_error on x2, "
                         f"got {req.metric}")
    rows = [bound(sc, req) for sc in draw_scenarios(spec, tune.base_scenario(spec), n)]
    return np.array([not (b["excess"] > 0.0 and b["min_x1_minus_Ts"] > 0.0)
                     for b in rows]), rows


def design_failures(spec, designs: list[dict], n: int) -> list[np.ndarray]:
    """Per design (tune variable -> value), whether each validation draw fails."""
    from mjdob import tune
    from mjdob.requirements import lost_by
    runner = tune.Runner(spec, jobs=1)
    drawn = tune.draws(spec, runner.base, n, True)
    return [np.array([lost_by(spec.sweep.requirements, r) for r in rows])
            for rows in runner.rows(designs, drawn, "oracle")]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("spec", nargs="?", default=str(STUDY))
    ap.add_argument("--certificate", default=str(CERTIFICATE),
                    help="certificate.json whose starting and tuned designs are counted")
    ap.add_argument("--validate", type=int, help="validation draws (default: the spec's)")
    ap.add_argument("--no-runs", action="store_true", help="the bound only")
    ap.add_argument("--json", help="write the per-draw figures here")
    a = ap.parse_args(argv)
    from mjdob import tune
    spec = tune.load_spec(a.spec)
    n = a.validate or spec.tune.validate
    ok, rows = holdable(spec, n)
    worst = min(b["min_x1_minus_Ts"] for b in rows)
    loose = sum(b["min_x1_minus_Ts"] <= 0.0 for b in rows)
    print(f"{n} validation draws: {int((~ok).sum())} no admissible input holds "
          f"(full cooling from t = 0 leaves x2 above the bound in the window); "
          f"{int(ok.sum())} holdable. The bound applies where x1 > Ts on full cooling: "
          f"min (x1 - Ts) = {worst:.3f} K; {loose} draw(s) where it does not are counted "
          f"holdable")
    out = {"n": n, "holdable": ok.tolist(), "bounds": rows}
    if not a.no_runs:
        cert = json.loads(Path(a.certificate).read_text())
        names = ("start", "tuned")
        fails = design_failures(spec, [cert[k]["design"] for k in names], n)
        for name, f in zip(names, fails):
            print(f"{name}: {int(f.sum())}/{n} fail; on the {int(ok.sum())} holdable draws "
                  f"{int((f & ok).sum())} fail; of the {int((~ok).sum())} others "
                  f"{int((f & ~ok).sum())} fail")
            out[name] = f.tolist()
        s, t = ((f & ok).sum() for f in fails)
        print(f"tuned / start on the holdable draws: {t}/{s} = {t / s:.3f}"
              if s else "no holdable failure of the starting design")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
