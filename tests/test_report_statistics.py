"""The statistics of the sweep and robustness reports on small known samples (issue 23,
item 8, class 3), every one against numpy / scipy or a closed form written here:

- sweep.wilson_interval: both bounds against the Wilson score formula with z from
  scipy.stats.norm.ppf(0.975), the closed forms at 0 and n failures (upper z^2 / (n + z^2),
  lower n / (n + z^2)), the clipping to [0, 1];
- sweep.cvar: "mean of the worst (largest) 1 - alpha share of values (at least one
  value)": k = ceil((1 - alpha) n) largest values, on samples where (1 - alpha) n is and
  is not a whole number (0.2 x 10 is 2.0000000000000004 in floating point: still 2);
- sweep.summarize / write_report: mean, 5 / 50 / 95 % quantiles and CVaR per design
  against numpy on a hand-made runs table;
- events.inter_event_stats: min, median, mean, 5 / 95 % quantiles and the histogram
  against numpy;
- robust_doc.summarize_study: the headline and spec-ratio quantiles, P(fail) and its
  Wilson bounds against numpy and the formula."""
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import norm

from mjdob import events, robust, robust_doc, sweep

Z = norm.ppf(0.975)


def wilson_by_hand(x, n, z=Z):
    p = x / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


@pytest.mark.parametrize("x, n", [(1, 10), (3, 20), (7, 9), (1, 1), (50, 200)])
def test_wilson_bounds_are_the_score_formula(x, n):
    lo, hi = sweep.wilson_interval(x, n)
    want = wilson_by_hand(x, n)
    assert lo == pytest.approx(max(0.0, want[0]), rel=1e-12, abs=1e-15)
    assert hi == pytest.approx(min(1.0, want[1]), rel=1e-12)
    assert 0.0 <= lo < x / n < hi <= 1.0 or x == n


def test_wilson_closed_forms_at_the_ends():
    z2 = Z * Z
    for n in (1, 4, 30):
        lo, hi = sweep.wilson_interval(0, n)
        assert lo == 0.0 and hi == pytest.approx(z2 / (n + z2), rel=1e-12)
        lo, hi = sweep.wilson_interval(n, n)
        assert hi == pytest.approx(1.0, abs=1e-15) and lo == pytest.approx(n / (n + z2), rel=1e-12)
    assert sweep.wilson_interval(0, 0) == (0.0, 1.0)
    # another confidence level: z = 1 (68 %)
    lo, hi = sweep.wilson_interval(2, 5, z=1.0)
    assert (lo, hi) == pytest.approx(wilson_by_hand(2, 5, 1.0), rel=1e-12)


def test_cvar_is_the_mean_of_the_worst_share():
    v = [4.0, 1.0, 9.0, 2.0, 7.0]                     # unsorted on purpose
    assert sweep.cvar(v, 0.5) == pytest.approx((9 + 7 + 4) / 3)     # ceil(2.5) = 3
    assert sweep.cvar(v, 0.6) == pytest.approx((9 + 7) / 2)         # 0.4 x 5 = 2
    assert sweep.cvar(v, 0.9) == 9.0                                # ceil(0.5) = 1
    assert sweep.cvar(v, 0.0) == pytest.approx(np.mean(v))          # all of them
    ten = np.arange(10.0)[::-1]
    assert sweep.cvar(ten, 0.8) == pytest.approx((9 + 8) / 2)       # 2, not 3
    assert sweep.cvar(ten, 0.7) == pytest.approx((9 + 8 + 7) / 3)
    assert sweep.cvar(np.arange(1.0, 8.0), 0.9) == 7.0              # ceil(0.7) = 1
    assert math.isnan(sweep.cvar([], 0.9))


METRIC = "rms_tracking_error.x2 [degC]"
A = [0.5, 2.0, 1.0, 8.0, 4.0, 3.0, 0.25]
B = [10.0, 30.0, 20.0]


def rows_table():
    rows = [{"run": i, "d": 1, "status": "ok", "failure": "", METRIC: v}
            for i, v in enumerate(A)]
    rows += [{"run": 10 + i, "d": 2, "status": "ok", "failure": "", METRIC: v}
             for i, v in enumerate(B)]
    return rows


def stats_by_numpy(v, alpha):
    v = np.asarray(v, float)
    s = np.sort(v)[::-1]
    k = max(1, math.ceil(round((1 - alpha) * len(v), 9)))
    q = np.quantile(v, [0.05, 0.5, 0.95])
    return {"mean": v.mean(), "q05": q[0], "q50": q[1], "q95": q[2],
            f"cvar{alpha:g}": s[:k].mean()}


@pytest.mark.parametrize("alpha", [0.9, 0.5])
def test_summarize_statistics_per_design_against_numpy(alpha):
    out = sweep.summarize(rows_table(), ["d"], alpha)
    assert [(e["d"], e["runs"], e["failed"]) for e in out] == [(1, 7, 0), (2, 3, 0)]
    for e, v in zip(out, (A, B)):
        want = stats_by_numpy(v, alpha)
        assert set(e[METRIC]) == set(want)
        for k, x in want.items():
            assert e[METRIC][k] == pytest.approx(x, rel=1e-12), k


def test_the_report_prints_those_statistics(tmp_path):
    import json
    # a consistent folder: runs 0 .. 13 in order, sweep.json listing each (as checked on load)
    rows = [{"run": i, "replicate": i % 7, "seed": i % 7,
             **{k: v for k, v in r.items() if k != "run"}} for i, r in enumerate(rows_table())]
    cols = list(rows[0])
    (tmp_path / "runs.csv").write_text(
        ",".join(cols) + "\n" + "".join(",".join(str(r[c]) for c in cols) + "\n"
                                         for r in rows))
    runs = [{"index": r["run"], "replicate": r["replicate"], "seed": r["seed"],
             "factors": {"d": r["d"]}} for r in rows]
    (tmp_path / "sweep.json").write_text(json.dumps({"spec": {
        "base": "hvac-paper", "grid": {"d": [1, 2]}, "replicates": 7, "random": {}},
        "runs": runs}))
    text = sweep.write_report(tmp_path, alpha=0.9).read_text()
    for d, v in ((1, A), (2, B)):
        s = stats_by_numpy(v, 0.9)
        line = (f"| d = {d} | {s['mean']:.4g} | {s['q05']:.4g} | {s['q50']:.4g} | "
                f"{s['q95']:.4g} | {s['cvar0.9']:.4g} |")
        assert line in text, line
    lo, hi = wilson_by_hand(0, 7)
    assert f"| d = 1 | 7 | 0 | 0.000 [0.000, {hi:.3f}] |" in text


def test_inter_event_statistics_against_numpy():
    t = np.array([0.0, 0.5, 0.75, 2.0, 2.25, 4.25, 4.5, 7.0])
    d = np.diff(t)
    s = events.inter_event_stats(t[::-1], bins=4)          # any order
    assert (s["n_events"], s["n_intervals"]) == (8, 7)
    assert s["min"] == d.min() and s["median"] == np.median(d)
    assert s["mean"] == pytest.approx(d.mean(), rel=1e-12)
    assert s["q05"] == pytest.approx(np.quantile(d, 0.05), rel=1e-12)
    assert s["q95"] == pytest.approx(np.quantile(d, 0.95), rel=1e-12)
    # 4 equal bins over [0, max d] = [0, 2.5]: by hand
    assert s["hist_edges"] == pytest.approx([0.0, 0.625, 1.25, 1.875, 2.5])
    assert s["hist_counts"] == [4, 0, 1, 2]   # 0.25 x 3, 0.5 | - | 1.25 | 2, 2.5 (the last bin closed)
    counts, edges = np.histogram(d, bins=4, range=(0.0, d.max()))
    assert s["hist_counts"] == counts.tolist()


# ---- the robustness summary --------------------------------------------------------------
HEAD = "steady_rms_tracking_error.x1 [m]"
ERR = "steady_max_tracking_error.x1 [m]"
BAND = 2e-5


def amb_rows(design, heads, errs, statuses):
    return [{"run": i, "replicate": i, "controller.use_estimate": design, "status": st,
             HEAD: h, ERR: e, "touchdowns [1]": 0}
            for i, (h, e, st) in enumerate(zip(heads, errs, statuses))]


def test_robust_study_quantiles_and_pfail_against_numpy():
    suite = robust.load_plant("amb", "quick")
    assert suite.headline == HEAD and suite.design == "controller.use_estimate"
    heads = [3e-6, 1e-6, 5e-6, 2e-6, 4e-6]
    errs = [1e-5, 3e-5, 2e-5, 5e-6, 4e-5]            # 3e-5 and 4e-5 above the band
    rows = (amb_rows("none", heads, errs, ["ok"] * 5)
            + amb_rows("continuous", [h / 2 for h in heads], [e / 2 for e in errs],
                       ["ok"] * 5))
    study = SimpleNamespace(spec=SimpleNamespace(grid={}), name="s", group="mc20",
                            title="t", question="q", param=None)
    s = robust_doc.summarize_study(suite, study, rows)
    b = s["per_design"]["none"]
    assert (b["runs"], b["failed"], b["lost"]) == (5, 0, 2)
    assert b["p_fail"] == 2 / 5
    assert (b["p_lo"], b["p_hi"]) == pytest.approx(wilson_by_hand(2, 5), rel=1e-12)
    q = np.quantile(heads, [0.05, 0.5, 0.95])
    assert [b["headline"][k] for k in ("q05", "q50", "q95")] == pytest.approx(q, rel=1e-12)
    q = np.quantile(np.array(errs) / BAND, [0.05, 0.5, 0.95])
    assert [b["ratio"][k] for k in ("q05", "q50", "q95")] == pytest.approx(q, rel=1e-12)
    p = s["paired"]["continuous"]
    assert p["pairs"] == 5 and p["share_better"] == 1.0
    assert (p["q05"], p["q50"], p["q95"]) == pytest.approx((2.0, 2.0, 2.0), rel=1e-12)
