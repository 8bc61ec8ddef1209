"""The files of ``mjdob tune`` (:mod:`mjdob.tune`): ``tune.json`` (the history, also what
``--resume`` replays), ``certificate.json``, ``tuned.toml`` and ``report.md``.

The certificate: on the M validation runs of a design (draws the optimizer never saw),
with k failures, P(fail) <= eps with confidence 1 - beta, eps the (1 - beta) quantile of
Beta(k + 1, M - k) (:func:`mjdob.statistics.clopper_pearson_upper`). It holds for the
stated uncertainty set (``[random]``), the disturbances and noise of the base scenario and
the simulator; it says nothing about a plant outside that set or about the real plant.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from .errors import ConfigError

CERTIFICATE_WORDS = (
    "P(fail) <= eps with confidence 1 - beta over the stated uncertainty set ([random] of "
    "the spec: the distribution the validation draws came from), for the simulator and the "
    "base scenario's disturbances and noise; one-sided Clopper-Pearson bound on M "
    "independent validation runs the optimizer never saw. It is not a statement about the "
    "real plant or about parameter errors outside that set.")


# ---- tune.json ---------------------------------------------------------------------------
def write_history(path: Path, hist: dict) -> None:
    from .results import atomic_write_bytes, versions
    atomic_write_bytes(path, json.dumps({**hist, "versions": versions()}, indent=1).encode())


def read_history(path: Path, spec) -> dict:
    """The stored search of ``path``; it must be of ``spec`` (else a one-line error)."""
    try:
        hist = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise ConfigError(f"--resume: {path}: cannot read ({err})") from None
    if not isinstance(hist, dict) or not isinstance(hist.get("generations"), list):
        raise ConfigError(f"--resume: {path}: not a tune.json written by 'mjdob tune'")
    if hist.get("spec") != json.loads(json.dumps(spec.to_dict())):
        raise ConfigError(f"--resume: {path} describes another tune spec (spec, draws or "
                          "variables differ); use a new --out folder")
    hist.pop("versions", None)
    return hist


def best(stored: list[dict]) -> tuple[list[float], dict, float]:
    """The candidate with the smallest training objective over every generation (the
    first of equals: the starting design wins a tie)."""
    out = None
    for g in stored:
        for u, d, f in zip(g["u"], g["designs"], g["objective"]):
            if out is None or f < out[2]:
                out = (list(u), d, f)
    return out


# ---- the certificate ---------------------------------------------------------------------
def certificate(spec, rows: list[dict], design: dict) -> dict:
    from .requirements import lost, table
    from .statistics import clopper_pearson_upper
    m, k = len(rows), sum(lost(spec.sweep.requirements, r) for r in rows)
    beta = spec.tune.beta
    return {"n": m, "k": k, "beta": beta, "confidence": 1.0 - beta, "p_hat": k / m,
            "eps": clopper_pearson_upper(k, m, beta), "design": design,
            "per_requirement": table(spec.sweep.requirements, rows, "exact", 1.0 - 2 * beta)}


def certificates(spec, hist: dict, base, tuned_overrides) -> dict:
    """Both designs' certificates; ``tuned_overrides``: the --set overrides of the tuned
    design (the starting design is the base scenario itself)."""
    from .results import versions
    v = hist["validation"]
    start = {p: x for p, x in hist["generations"][0]["designs"][0].items()}
    return {"statement": CERTIFICATE_WORDS, "base": base.name,
            "uncertainty": spec.sweep.to_dict()["random"],
            "set": spec.sweep.to_dict()["set"],
            "requirement": spec.to_dict()["requirement"],
            "validation_seeds": [v["seeds"][0], v["seeds"][-1]],
            "tuned": {**certificate(spec, v["tuned"], v["design"]),
                      "overrides": list(tuned_overrides)},
            "start": {**certificate(spec, v["start"], start),
                      "overrides": []},
            "versions": versions()}


# ---- the files ---------------------------------------------------------------------------
def write_outputs(out: Path, spec, hist: dict, base, tuned, tuned_overrides,
                  margins: list[dict]) -> None:
    """The four files; ``tuned``: the tuned design's scenario, made by ``tuned_overrides``."""
    from .results import atomic_write_bytes
    from .scenario import apply_overrides, save_toml
    cert = certificates(spec, hist, base, tuned_overrides)
    atomic_write_bytes(out / "certificate.json",
                       json.dumps(cert, indent=1, default=str).encode())
    tuned = apply_overrides(tuned, [f'name="{base.name}-tuned"',
                                    'description="' + _description(spec, cert) + '"'])
    save_toml(tuned, out / "tuned.toml")
    hist = {**hist, "margins": margins}
    write_history(out / "tune.json", hist)
    atomic_write_bytes(out / "report.md", ("\n".join(report_lines(spec, hist, cert)) + "\n")
                       .encode())


def _description(spec, cert: dict) -> str:
    t = cert["tuned"]
    return (f"{cert['base']} tuned by mjdob tune ({Path(spec.path).name or 'spec'}): "
            f"validated P(fail) <= {t['eps']:.3g} at confidence {t['confidence']:g} "
            f"({t['k']} of {t['n']} runs failed)").replace('"', "'")


def _g(x) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.4g}"


def _design_words(d: dict) -> str:
    return ", ".join(f"{k} = {_g(v) if isinstance(v, float) else v}" for k, v in d.items())


def _table_words(table: dict, sep: str) -> str:
    def value(v):
        if isinstance(v, dict) and "dist" in v:   # a [random] distribution
            return f"{v['dist']}({', '.join(f'{x:g}' for k, x in v.items() if k != 'dist')})"
        return v
    return ", ".join(f"{k} {sep} {value(v)}" for k, v in table.items()) or "none"


def _objective_words(spec) -> str:
    t = spec.tune
    if t.objective == "soft":
        return (f"the soft share of failures (each run's step a logistic of width {t.width:g} "
                f"in ln(spec ratio), spec ratios capped at {t.cap:g})")
    return f"CVaR at {t.alpha:g} of the spec ratio (value / bound, capped at {t.cap:g})"


def report_lines(spec, hist: dict, cert: dict) -> list[str]:
    t, s = cert["tuned"], cert["start"]
    b = cert["tuned"]["beta"]
    lines = [f"# Tuning report: {cert['base']}", "",
             f"Uncertainty set: {_table_words(cert['uncertainty'], '~')}; fixed: "
             f"{_table_words(cert['set'], '=')}.", "",
             f"Objective: {_objective_words(spec)} over {spec.tune.train} training draws "
             f"(common random numbers); CMA-ES, {spec.tune.popsize} candidates per "
             "generation.", "",
             "## Certificate", "",
             f"On {t['n']} validation draws (seeds {cert['validation_seeds'][0]} .. "
             f"{cert['validation_seeds'][1]}, a stream the optimizer never saw), "
             f"P(fail) <= eps with confidence {1 - b:g} (one-sided Clopper-Pearson):", "",
             "| design | failed | P(fail) observed | eps | settings |", "|---|---|---|---|---|",
             f"| starting | {s['k']}/{s['n']} | {s['p_hat']:.3f} | {s['eps']:.3f} | "
             f"{_design_words(s['design'])} |",
             f"| tuned | {t['k']}/{t['n']} | {t['p_hat']:.3f} | {t['eps']:.3f} | "
             f"{_design_words(t['design'])} |", "",
             CERTIFICATE_WORDS, "",
             f"## Per requirement ({100 * (1 - 2 * b):g} % two-sided Clopper-Pearson)", "",
             "| requirement | starting: missed, P(fail) [interval] | tuned: missed, "
             "P(fail) [interval] |", "|---|---|---|"]
    for a, c in zip(s["per_requirement"], t["per_requirement"]):
        lines.append(f"| {a['requirement']} | {a['missed']}/{a['runs']}, {a['p_fail']:.3f} "
                     f"[{a['lo']:.3f}, {a['hi']:.3f}] | {c['missed']}/{c['runs']}, "
                     f"{c['p_fail']:.3f} [{c['lo']:.3f}, {c['hi']:.3f}] |")
    lines += ["", "## Objective over generations (training draws)", "",
              "| generation | best | median | best so far | training failures of the best |",
              "|---|---|---|---|---|"]
    so_far = math.inf
    for g in hist["generations"]:
        f = g["objective"]
        i = min(range(len(f)), key=f.__getitem__)
        so_far = min(so_far, f[i])
        srt = sorted(f)
        lines.append(f"| {g['generation']} | {_g(f[i])} | {_g(srt[len(srt) // 2])} | "
                     f"{_g(so_far)} | {g['failures'][i]}/{spec.tune.train} |")
    if hist.get("margins"):
        lines += ["", "## Margins (nominal plant, `mjdob margin`: first loss scanning "
                  "outward from nominal)", "", "| parameter | design | nominal ratio | "
                  "lower edge | upper edge |", "|---|---|---|---|---|"]
        for m in hist["margins"]:
            lines.append(f"| {m['param']} | {m['design']} | {_g(m['nominal_ratio'])} | "
                         f"{_g(m['neg'])} | {_g(m['pos'])} |")
    return lines


def load(out: str | Path) -> dict[str, Any]:
    """certificate.json of a finished tune folder."""
    return json.loads((Path(out) / "certificate.json").read_text())


def headline_lines(folders) -> list[str]:
    """docs/TUNING.md's headline table from finished tune folders (certificate.json):
    per study the starting and the tuned design's validated P(fail) with eps."""
    lines = ["| study | runs M | starting design: failed, eps | tuned design: failed, eps | "
             "tuned settings |", "|---|---|---|---|---|"]
    for f in folders:
        c = load(f)
        s, t = c["start"], c["tuned"]
        words = ("the starting design (no candidate did better on the training draws)"
                 if t["design"] == s["design"] else _design_words(t["design"]))
        lines.append(f"| {Path(f).name} | {t['n']} | {s['k']} ({s['p_hat']:.3f}), "
                     f"{s['eps']:.3f} | {t['k']} ({t['p_hat']:.3f}), {t['eps']:.3f} | "
                     f"{words} |")
    return lines
