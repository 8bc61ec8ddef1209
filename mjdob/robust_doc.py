"""What ``mjdob robust`` found, as numbers (``robust.json``), a markdown summary and
``docs/ROBUSTNESS.md`` with its figures.

Definitions used throughout: a run *fails* when it did not finish or misses its plant's
requirement (:func:`mjdob.robust.lost`); P(fail) has a 95 % interval (the suite's
``interval``: Wilson or Clopper-Pearson, :func:`mjdob.requirements.interval`); the *spec
ratio* of a run is the largest value / bound over the requirement's clauses (<= 1 holds).
``designs[0]`` of a plant (``none``: the estimate ignored) is the reference design; the
*paired ratio* of a run of another design is headline(reference) / headline(design) on
the run with the same replicate and factors (the same plant, noise and disturbance
draws): > 1 means the design has the smaller error.
"""
from __future__ import annotations

import math
from pathlib import Path

from .statistics import INTERVAL_WORDS, quantiles, ratio

from .robust_words import ci as _ci
from .robust_words import name as _name


def _q(v, qs=(0.05, 0.5, 0.95)):
    return quantiles(v, qs)


# ---- numbers ---------------------------------------------------------------------------
def summarize_study(suite, study, rows: list[dict]) -> dict:
    """Per design: runs, failures, P(fail) [Wilson], headline and spec-ratio quantiles;
    the paired ratios; per level of the other grid factor, the same per design."""
    from .requirements import breakdown, interval
    from .requirements import lost_by, spec_ratio
    d = suite.design
    others = [k for k in study.spec.grid if k != d]
    # runs.csv gives text for a boolean design (True -> "True"): back to the design value
    typed = {str(v): v for v in suite.designs}
    rows = [{**r, d: typed.get(str(r[d]), r[d])} if d in r else r for r in rows]

    def block(rs):
        n, nl = len(rs), sum(lost_by(suite.requirements, r) for r in rs)
        lo, hi = interval(nl, n, suite.interval)
        head = [r.get(suite.headline) for r in rs if r["status"] == "ok"]
        ratios = [spec_ratio(suite.requirements, r) for r in rs]
        return {"runs": n, "failed": sum(r["status"] != "ok" for r in rs), "lost": nl,
                "causes": breakdown(suite.requirements, rs),
                "p_fail": nl / n if n else math.nan, "p_lo": lo, "p_hi": hi,
                "headline": dict(zip(("q05", "q50", "q95"), _q(head))),
                "ratio": dict(zip(("q05", "q50", "q95"), _q(ratios)))}

    per = {str(v): block([r for r in rows if r[d] == v]) for v in suite.designs}
    paired = _paired(suite, rows, others)
    levels = []
    for key in _levels(rows, others):
        rs = [r for r in rows if tuple(r[k] for k in others) == key]
        levels.append({"level": [_plain(k) for k in key],
                       "per_design": {str(v): block([r for r in rs if r[d] == v])
                                      for v in suite.designs},
                       "paired": _paired(suite, rs, others)})
    return {"name": study.name, "group": study.group, "title": study.title,
            "question": study.question, "param": study.param, "factors": others,
            "runs": len(rows), "per_design": per, "paired": paired, "levels": levels}


def _plain(v):
    return v if isinstance(v, (int, float, str)) else str(v)


def _levels(rows, keys):
    seen = []
    for r in rows:
        k = tuple(r[x] for x in keys)
        if k not in seen:
            seen.append(k)
    return seen


def _paired(suite, rows, others) -> dict:
    """headline(reference) / headline(design) over the pairs where both runs finished."""
    d, ref = suite.design, suite.designs[0]
    by = {}
    for r in rows:
        by.setdefault((r["replicate"], *[str(r[k]) for k in others]), {})[r[d]] = r
    out = {}
    for v in suite.designs[1:]:
        ratios = []
        for pair in by.values():
            a, b = pair.get(ref), pair.get(v)
            if a and b and a["status"] == b["status"] == "ok":
                x, y = a.get(suite.headline), b.get(suite.headline)
                if isinstance(x, (int, float)) and isinstance(y, (int, float)) and y > 0:
                    ratios.append(ratio(x, y))
        q = _q(ratios)
        out[str(v)] = {"pairs": len(ratios), "q05": q[0], "q50": q[1], "q95": q[2],
                       "share_better": (sum(x > 1 for x in ratios) / len(ratios)
                                        if ratios else math.nan)}
    return out


def summarize_suite(suites, out: Path, margins: list[dict], size: str, seconds: float) -> dict:
    from .results import versions
    from .sweep import read_runs
    plants = []
    for su in suites:
        studies = [summarize_study(su, s, read_runs(out / su.plant / s.name / "runs.csv"))
                   for s in su.studies]
        keys = ("neg", "pos", "nominal_holds", "limit", "nominal_ratio", "knife_edge",
                "sides", "replicated", "step", "growth", "tol", "runs", "sentence")
        marg = {str(v): {m["param"]: {k: m[k] for k in keys if k in m}
                         for m in margins if m["plant"] == su.plant and m["design"] == v}
                for v in su.designs}
        words = next((m["words"] for m in margins if m["plant"] == su.plant), "")
        plants.append({"plant": su.plant, "title": su.title, "design": su.design,
                       "designs": [str(v) for v in su.designs], "headline": su.headline,
                       "requirement": requirement_words(su), "margin_words": words,
                       "notes": list(su.notes),
                       "margin_settings": {k: su.margin[k] for k in ("tol", "limit", "step",
                                                                     "growth")},
                       "margin_replicates": {k: su.margin[k] for k in
                                             ("replicates", "level", "set") if k in su.margin},
                       "interval": su.interval, "bands": su.bands(),
                       "set": su.set, "studies": studies, "margins": marg,
                       "stability": _stability(su),
                       "headlines": _headlines(su, studies, marg)})
    return {"size": size, "seconds": seconds, "versions": versions(),
            "runs": sum(s["runs"] for p in plants for s in p["studies"]), "plants": plants}


def requirement_words(suite) -> str:
    parts = []
    for r in suite.requirements:
        unit = _unit(suite, r)
        if r.metric == "steady_max_tracking_error":
            parts.append(f"max |{r.label} - reference| over the last third of the horizon "
                         f"<= {r.bound:g}{' ' + unit if unit else ''}")
        else:
            parts.append(f"{r.title} <= {r.bound:g}{' ' + unit if unit else ''} "
                         f"({r.window})")
    return "; ".join(parts)


def _unit(suite, r) -> str:
    """The unit of a tracking requirement: the headline column's (the suites' tracking
    requirements are on outputs of the headline's unit); '' for a count."""
    if r.label is None or "[" not in suite.headline:
        return ""
    return suite.headline[suite.headline.index("[") + 1:-1]


def _stability(suite) -> dict:
    """The AMB loop's linear stability interval per margin parameter and design
    (:mod:`mjdob.amb_stability`); {} for other plants."""
    from .amb_stability import stable_interval, supports
    from .scenario import with_values
    from .scenarios import get
    if not supports(get(suite.base)):
        return {}
    out = {}
    for v in suite.designs:
        sc = with_values(get(suite.base), {suite.design: v})
        lims = suite.margin.get("limits", {})
        out[str(v)] = {p: list(stable_interval(sc, p, min(lims.get(p, 0.5), 0.5)))
                       for p in suite.margin["params"]}
    return out


def _headlines(suite, studies, marg) -> dict:
    """Per design: P(fail) of the Monte Carlo studies, the nominal verdict and the
    tightest margin."""
    out = {}
    for v in map(str, suite.designs):
        h = {}
        for s in studies:
            if s["group"].startswith("mc"):
                b = s["per_design"][v]
                h[s["group"]] = {k: b[k] for k in ("runs", "lost", "p_fail", "p_lo", "p_hi")}
        m = marg.get(v, {})
        if m:
            h["nominal_holds"] = all(e["nominal_holds"] for e in m.values())
            ratios = [e["nominal_ratio"] for e in m.values()
                      if isinstance(e.get("nominal_ratio"), (int, float))]
            if ratios:
                h["nominal_ratio"] = max(ratios)
                h["knife_edge"] = any(e.get("knife_edge") for e in m.values())
            tight = min(m.items(), key=lambda kv: min(-kv[1]["neg"], kv[1]["pos"]))
            h["tightest"] = {"param": tight[0], "neg": tight[1]["neg"], "pos": tight[1]["pos"]}
        out[v] = h
    return out


# ---- markdown --------------------------------------------------------------------------
def _p(b) -> str:
    return f"{b['p_fail']:.2f} [{b['p_lo']:.2f}, {b['p_hi']:.2f}] ({b['lost']}/{b['runs']})"


def _g(x) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.3g}"


def _pct(x) -> str:
    return "0 %" if round(100 * x) == 0 else f"{100 * x:+.0f} %"


def plant_lines(p: dict, figures: dict | None = None) -> list[str]:
    """The markdown section of one plant."""
    ds = p["designs"]
    ref = ds[0]
    lines = [f"## {p['title']}", "",
             f"Requirement (a run that misses it, or does not finish, fails): "
             f"{p['requirement']}. Designs: " +
             ", ".join(f"`{p['design']} = {v}` ({_name(v)})" for v in ds) +
             f". Headline error: `{p['headline']}`.", ""]
    if p["set"]:
        lines += ["Every run of this plant: " + ", ".join(f"`{k} = {v}`"
                                                          for k, v in p["set"].items()), ""]
    for note in p.get("notes", []):
        lines += [f"*Model note:* {note}", ""]
    ci = _ci(p)
    lines += ["### Failure probability and error per study", "",
              "| study | " + " | ".join(f"P(fail) {_name(v)} [{ci}]" for v in ds) +
              " | " + " | ".join(f"median headline {_name(v)}" for v in ds) +
              " | " + " | ".join(f"paired ratio {_name(ref)}/{_name(v)}: median [5-95 %], "
                                 "share better" for v in ds[1:]) + " |",
              "|---" * (1 + 2 * len(ds) + len(ds) - 1) + "|"]
    for s in p["studies"]:
        pd = s["per_design"]
        cells = [_p(pd[v]) for v in ds] + [_g(pd[v]["headline"]["q50"]) for v in ds]
        cells += [f"{_g(s['paired'][v]['q50'])} [{_g(s['paired'][v]['q05'])}, "
                  f"{_g(s['paired'][v]['q95'])}], {_g(s['paired'][v]['share_better'])}"
                  for v in ds[1:]]
        lines.append(f"| {s['name']} | " + " | ".join(cells) + " |")
    hurts, short = stops_helping(p)
    lines += ["", "### Where the estimate stops helping", "",
              "Levels where the estimate design fails more often than the reference, or "
              "where its paired error is not smaller (median ratio <= 1):", ""]
    lines += hurts or ["- none: wherever the estimate design failed, the reference failed "
                       "at least as often, and its median paired error was smaller at every "
                       "level."]
    lines += ["", "Levels where the estimate is not enough to meet the requirement (its "
              "paired error is smaller, where both runs finished):", ""]
    lines += short or ["- none"]
    lines += ["", "### Why runs failed", "",
              "Failure causes over every run of every study (a run that did not finish "
              "counts once, by its kind; one that finished, by the requirements it missed):",
              ""]
    for v in ds:
        tot: dict = {}
        for st in p["studies"]:
            for c, n in st["per_design"][v].get("causes", {}).items():
                tot[c] = tot.get(c, 0) + n
        runs = sum(st["per_design"][v]["runs"] for st in p["studies"])
        lines.append(f"- {_name(v)} ({runs} runs): " + (", ".join(
            f"{c} {n}" for c, n in sorted(tot.items(), key=lambda kv: -kv[1])) or "none"))
    ms = p["margin_settings"]
    lines += ["", "### Mismatch margins (first loss from nominal, one parameter at a time)",
              "",
              f"The relative error of each true parameter at which the requirement is first "
              f"lost ({p['margin_words']}). The search scans outward from nominal, from "
              f"{100 * ms.get('step', 0.01):g} % in steps growing by x{ms.get('growth', 1.5):g}"
              f", up to +-{100 * ms['limit']:g} %, then bisects the first holding/failing "
              f"pair to within {100 * ms['tol']:g} % (`mjdob.margin.search`). `>=` marks a "
              "side that held up to the searched limit; *holds again* marks scan points past "
              "the first loss where the requirement holds again (not margin); *growing* a "
              "holding run inside the margin whose error was still growing at the run's end; "
              f"*knife edge* a nominal run within {100 * KNIFE:g} % of the bound. A failure "
              "window narrower than the scan spacing at its distance from nominal can be "
              "missed.", "",
              "| parameter | " + " | ".join(_name(v) for v in ds) + " |",
              "|---" * (1 + len(ds)) + "|"]
    params = sorted({k for v in ds for k in p["margins"].get(v, {})},
                    key=lambda k: list(p["margins"][ds[-1]]).index(k)
                    if k in p["margins"][ds[-1]] else 0)
    lim = ms["limit"]
    for k in params:
        cells = []
        for v in ds:
            m = p["margins"].get(v, {}).get(k)
            cells.append(margin_cell(m, lim))
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    knives = sorted({f"{_name(v)}: nominal at {100 * m['nominal_ratio']:.0f} % of the bound"
                     for v in ds for m in p["margins"].get(v, {}).values()
                     if m.get("knife_edge")})
    if knives:
        lines += ["", "**Knife edge** (the nominal run within "
                  f"{100 * KNIFE:g} % of the bound: a margin there is a coin flip): " +
                  "; ".join(knives) + "."]
    lines += replicate_lines(p)
    lines += stability_lines(p)
    if figures:
        lines += ["", "### Figures", ""]
        lines += [f"![{cap}]({path})" + "\n" for cap, path in figures.items()]
    return lines + [""]


KNIFE = 0.2     # mjdob.requirements.KNIFE_EDGE
def margin_cell(m, limit) -> str:
    if m is None:
        return "-"
    limit = m.get("limit", limit)
    if not m["nominal_holds"]:
        r = m.get("nominal_ratio")
        return "fails at nominal" + (f" ({100 * r:.0f} % of the bound)"
                                     if isinstance(r, (int, float)) and math.isfinite(r)
                                     else "")
    sides = m.get("sides") or {}
    parts = []
    for key, v in (("neg", m["neg"]), ("pos", m["pos"])):
        sd = sides.get(key, {})
        beyond = sd.get("beyond", abs(v) >= (min(limit, 0.999) if key == "neg" else limit)
                        - 1e-12)
        txt = (">= " if beyond else "") + _pct1(v)
        if not beyond and sd.get("resolution") is not None:
            txt += f" (first loss {_pct1(sd['fail'])})"
        parts.append(txt)
    out = f"{parts[0]} ... {parts[1]}"
    notes = []
    for key in ("neg", "pos"):
        sd = sides.get(key, {})
        for a, b in sd.get("holds_again", []):
            notes.append(f"holds again {_pct1(a)}" + (f" ... {_pct1(b)}" if b != a else ""))
        inside = [g for g in sd.get("growing", []) if abs(g) <= abs(sd.get("edge", 0)) + 1e-12]
        if inside:
            notes.append("growing at " + ", ".join(_pct1(g) for g in inside))
    if m.get("knife_edge"):
        notes.append(f"knife edge: nominal at {100 * m['nominal_ratio']:.0f} % of the bound")
    return out + (f"; {'; '.join(notes)}" if notes else "")


def _pct1(x) -> str:
    return "0 %" if abs(100 * x) < 0.05 else f"{100 * x:+.1f} %"


def replicate_lines(p: dict) -> list[str]:
    """The margins over replicates (seeds and noise), where the suite asks for them."""
    rows = [(v, k, m["replicated"]) for v in p["designs"]
            for k, m in p["margins"].get(v, {}).items() if m.get("replicated")]
    if not rows:
        return []
    r0 = rows[0][2]
    lines = ["", "### Margins over seeds and noise", "",
             f"At nominal and every scan point ({100 * r0['step']:g} % x{r0['growth']:g} per "
             f"step), {r0['replicates']} replicates (seeds; "
             + ", ".join(f"`{k} = {v}`" for k, v in r0.get("set", {}).items()) +
             f") give P(fail) with its {100 * r0['confidence']:g} % "
             f"{INTERVAL_WORDS.get(r0['method'], r0['method'])} interval. The *edge* is the "
             f"first point where P(fail) >= {r0['level']:g}; it lies between the last point "
             f"whose interval is below {r0['level']:g} (*surely holds*) and the first whose "
             f"interval is above it (*surely fails*; `>` none up to the limit).", "",
             "| parameter | design | P(fail) at nominal | - side: edge [surely holds, surely "
             "fails] | + side: edge [surely holds, surely fails] |",
             "|---|---|---|---|---|"]
    for v, k, r in rows:
        cells = []
        for key in ("neg", "pos"):
            sd = r[key]
            edge = _pct1(sd["edge"]) if sd["edge"] is not None else f"none to {_pct1(sd['limit'])}"
            outer = _pct1(sd["outer"]) if sd["outer"] is not None else f"> {_pct1(sd['limit'])}"
            cells.append(f"{edge} [{_pct1(sd['inner'])}, {outer}]")
        nom = r["nominal"]
        lines.append(f"| {k} | {_name(v)} | {nom['failed']}/{r['replicates']} "
                     f"[{nom['lo']:.2f}, {nom['hi']:.2f}] | " + " | ".join(cells) + " |")
    return lines


def stability_lines(p: dict) -> list[str]:
    st = p.get("stability") or {}
    if not st:
        return []
    ds = [v for v in p["designs"] if v in st]
    lines = ["", "### Linear stability limits (mjdob/amb_stability.py)", "",
             "The closed loop (true plant (24) with one parameter off, the nominal controller "
             "(25)-(26), the BDO (27) in continuous time) linearized at its rest point; the "
             "relative error at which its rightmost pole crosses the imaginary axis, nearest "
             "to nominal on each side (searched to +-50 %, or the parameter's margin limit). "
             "The 1e-4-s sample-and-hold is neglected.", "",
             "| parameter | " + " | ".join(f"stable interval {_name(v)}" for v in ds) + " |",
             "|---" * (1 + len(ds)) + "|"]
    for k in st[ds[0]]:
        lines.append(f"| {k} | " + " | ".join(
            f"{_pct1(st[v][k][0])} ... {_pct1(st[v][k][1])}" for v in ds) + " |")
    return lines


def stops_helping(p: dict) -> tuple[list[str], list[str]]:
    """(hurts, not enough): levels where a design other than the reference failed more
    often than the reference or did not have the smaller paired error; and levels where
    it helped but still failed."""
    ds, hurts, short = p["designs"], [], []
    for s in p["studies"]:
        for lev in s["levels"]:
            where = ", ".join(f"{k} = {_g(v) if isinstance(v, float) else v}"
                              for k, v in zip(s["factors"], lev["level"])) or "all runs"
            for v in ds[1:]:
                b, r = lev["per_design"][v], lev["paired"][v]
                ref = lev["per_design"][ds[0]]
                fails = (f"fails {b['lost']}/{b['runs']} (reference {ref['lost']}/"
                         f"{ref['runs']})")
                worse = r["pairs"] and not r["q50"] > 1
                ratio = (f"median paired ratio {_g(r['q50'])}" if r["pairs"] else
                         "no pair where both runs finished")
                line = f"- {s['name']}, {where}: {_name(v)} {fails}, {ratio}"
                if b["lost"] > ref["lost"] or worse:
                    hurts.append(line)
                elif b["lost"]:
                    short.append(line)
    return hurts, short


def headline_lines(summary: dict) -> list[str]:
    """The table of headline numbers: per plant and design."""
    ci = _ci(summary["plants"][0]) if summary["plants"] else "95 % Wilson"
    lines = [f"| plant | design | P(fail) +-20 % [{ci}] | P(fail) +-50 % [{ci}] | "
             "nominal (value / bound) | tightest margin (first loss) |",
             "|---|---|---|---|---|---|"]
    for p in summary["plants"]:
        for v in p["designs"]:
            h = p["headlines"][v]
            mc = [(_p(h[g]) if g in h else "-") for g in ("mc20", "mc50")]
            nom = ("holds" if h.get("nominal_holds") else "fails") if "nominal_holds" in h \
                else "-"
            if h.get("nominal_ratio") is not None:
                nom += f" ({100 * h['nominal_ratio']:.0f} %)"
                if h.get("knife_edge"):
                    nom += ", knife edge"
            t = h.get("tightest")
            tight = (f"{t['param']}: {_pct1(t['neg'])} ... {_pct1(t['pos'])}"
                     if t and h.get("nominal_holds") else "-")
            lines.append(f"| {p['plant']} | {_name(v)} | {mc[0]} | {mc[1]} | {nom} | {tight} |")
    return lines


def write_summary(summary: dict, path: Path) -> Path:
    """``summary.md`` of a suite run (no figures)."""
    from .results import atomic_write_bytes
    lines = [f"# mjdob robust ({summary['size']}): {summary['runs']} sweep runs in "
             f"{summary['seconds']:.0f} s", ""] + headline_lines(summary) + [""]
    for p in summary["plants"]:
        lines += plant_lines(p)
    atomic_write_bytes(Path(path), ("\n".join(lines) + "\n").encode())
    return Path(path)


def buys_lines(summary: dict) -> list[str]:
    """One sentence per plant: what the estimate changes, from the numbers."""
    out = []
    for p in summary["plants"]:
        ref, ds = p["designs"][0], p["designs"][1:]
        for v in ds:
            parts = []
            for g in ("mc20", "mc50"):
                a, b = p["headlines"][ref].get(g), p["headlines"][v].get(g)
                if a and b:
                    parts.append(f"P(fail) at +-{g[2:]} % {a['p_fail']:.2f} -> {b['p_fail']:.2f}")
            ratios = [s["paired"][v]["q50"] for s in p["studies"]
                      if s["paired"][v]["pairs"] and s["paired"][v]["q50"] is not None
                      and math.isfinite(s["paired"][v]["q50"])]
            if ratios:
                parts.append(f"the paired error ratio {_name(ref)}/{_name(v)} has a median of "
                             f"{min(ratios):.3g} ... {max(ratios):.3g} over the studies")
            out.append(f"- **{p['plant']}**, {_name(v)}: " + "; ".join(parts) + ".")
    return out


INTRO = """\
Generated by `mjdob robust --doc` from one run of the shipped suite (`mjdob/suites/*.toml`,
read by `mjdob/robust.py`); do not edit by hand, rerun it. Numbers below are from that run:
size `{size}`, {runs} sweep runs plus the margin searches, {seconds:.0f} s wall time on
{jobs} process(es) (the tasks' own times add up to {task_seconds:.0f} s; {versions}).

**How to read it.** Every plant is run with and without the disturbance estimate
(`controller.use_estimate = none` / `continuous`: the same observer runs in both; only the
controller's use of its estimate differs). The two designs of one grid point and replicate
are *paired*: they share the seed, the random mismatch draw, the noise and the disturbance
(common random numbers, `mjdob sweep`). A run **fails** when it does not finish (diverged)
or misses its plant's requirement, stated in the suite file's `[[requirement]]` tables
(`mjdob/requirements.py`, docs/SWEEP.md): the controlled outputs stay within a band over
the last third of the horizon (`steady_max_tracking_error`, `mjdob/metrics.py`: HVAC x2
{hvac_band}, AMB x1 {amb_band}, U-CAT X and Y {ucat_band}, twice the event threshold eps,
argued in its section), and for the AMB no touchdown on the backup bearings. P(fail) comes
with its 95 % interval (`scipy.stats.binomtest`; few runs give wide intervals: read the
brackets), and each plant lists why its runs failed. *error / bound* (the figures) is a
run's largest requirement value over its bound: above 1 the requirement is lost. The
*paired ratio* is the headline error (steady-state RMS of the named output) without the
estimate over that with it, on the same pair: above 1 the estimate has the smaller error.
Margins are the **first loss scanning outward from nominal** on one true parameter at a
time (`mjdob.margin.search`: a scan from a 1 % step growing by x1.5, then bisection of the
first holding/failing pair), on the plant's base scenario (seed 0, no sensor noise) against
the same requirement; where the requirement holds again further out, or a run ends with its
error still growing, the table says so. For the U-CAT the margins are also taken over
replicates with sensor noise (P(fail) with its interval per scan point). A nominal run
within 20 % of its bound is flagged as a **knife edge**.

Each study's own sweep report (per-factor figures with quantile bands, design tables,
CVaR) is in the output folder as `<plant>/<study>/report.md` (`mjdob report`).
"""

LIMITS = """\
## What this suite does not cover

- Sensor bias, dropouts and outliers, actuator rate limits and input delay exist
  (docs/PERTURBATIONS.md) but have no study here. Studies with a sensor or actuator
  section, drift or the water current run in the generic loop, one member at a time
  (docs/PERTURBATIONS.md, docs/DRIFT.md): they have few levels and one replicate, and
  the HVAC ones run at a 10-s period instead of the paper's 0.1 s (the same design
  behaviour there: steady max |e| 0.021 K with the estimate, 4.56 K without).
- Margins are one parameter at a time on the deterministic base (no noise; the U-CAT's
  also over replicates with noise); the Monte Carlo studies cover joint errors. The
  margin scan can miss a failure window narrower than its spacing at that distance from
  nominal (1 % next to nominal, growing by x1.5 per step). A relative error of a temperature in degC (HVAC `Ts`,
  `To`) is a large absolute error: +-20 % of Ts = 17 degC is +-3.4 K.
- The requirement is fixed per plant (above); another specification changes every
  P(fail). Each study's `runs.csv` holds every metric, so other specifications can be
  evaluated from the same runs without rerunning them.
"""


def _band(summary: dict, plant: str, label: str) -> float:
    """The bound of a plant's steady max tracking requirement on ``label`` (from the
    summary; the kpis settling band when that plant is not in it)."""
    from .kpis import settling_bands
    for p in summary["plants"]:
        if p["plant"] == plant:
            return p.get("bands", {}).get(label, settling_bands(plant)[label])
    return settling_bands(plant)[label]


def write_doc(summary: dict, out: Path, doc: Path) -> list[Path]:
    """``doc`` (markdown) with its figures in ``doc.parent / "robustness"``."""
    from .results import atomic_write_bytes
    from .viz.plots_robust import margins_figure, mismatch_figure, pfail_figure, studies_figure
    doc = Path(doc)
    figdir = doc.parent / "robustness"
    written = []
    versions = ", ".join(f"{k} {v}" for k, v in summary["versions"].items())
    lines = ["# Robustness: what the disturbance estimate buys, and where it stops helping",
             "", INTRO.format(size=summary["size"], runs=summary["runs"],
                              seconds=summary["seconds"],
                              task_seconds=summary.get("task_seconds", summary["seconds"]),
                              jobs=summary.get("jobs", 1), versions=versions,
                              hvac_band=f"{_band(summary, 'hvac', 'x2'):g} K",
                              amb_band=f"{_band(summary, 'amb', 'x1') * 1e6:g} um",
                              ucat_band=f"{_band(summary, 'ucat', 'X'):g} m"),
             "## Headline numbers", ""] + headline_lines(summary) + [""]
    fig = pfail_figure(summary, figdir / "pfail.png")
    if fig:
        written.append(fig)
        lines += [f"![failure probabilities]({fig.relative_to(doc.parent).as_posix()})", ""]
    lines += ["## What the estimate buys", ""] + buys_lines(summary) + [""]
    for p in summary["plants"]:
        figs = {}
        for cap, fn, name in (("one parameter off", mismatch_figure, "mismatch"),
                              ("studies", studies_figure, "studies"),
                              ("margins", margins_figure, "margins")):
            path = fn(p, figdir / f"{p['plant']}_{name}.png")
            if path:
                written.append(path)
                figs[f"{p['plant']}: {cap}"] = path.relative_to(doc.parent).as_posix()
        lines += plant_lines(p, figs)
        lines += _level_table(p)
    lines += [LIMITS]
    atomic_write_bytes(doc, ("\n".join(lines) + "\n").encode())
    return [doc, *written]


def _level_table(p: dict) -> list[str]:
    """Every level of every study: P(fail) and median headline per design (the numbers
    behind the figures; levels numbered as in the studies figure)."""
    ds = p["designs"]
    lines = ["<details><summary>Every level of every study</summary>", "",
             "| study | level | " + " | ".join(f"P(fail) {_name(v)}" for v in ds) + " | " +
             " | ".join(f"median headline {_name(v)}" for v in ds) + " |",
             "|---" * (2 + 2 * len(ds)) + "|"]
    for s in p["studies"]:
        for k, lev in enumerate(s["levels"]):
            where = ", ".join(f"{f} = {_g(v) if isinstance(v, float) else v}"
                              for f, v in zip(s["factors"], lev["level"])) or "-"
            pd = lev["per_design"]
            lines.append(f"| {s['name']} | {k + 1}: {where} | " +
                         " | ".join(_p(pd[v]) for v in ds) + " | " +
                         " | ".join(_g(pd[v]["headline"]["q50"]) for v in ds) + " |")
    return lines + ["", "</details>", ""]
