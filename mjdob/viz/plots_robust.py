"""Figures of ``mjdob robust`` (docs/ROBUSTNESS.md), drawn from its summary alone: the
spec ratio (largest value / bound of the requirement; <= 1 holds) per mismatch level, per
study, the margins, and the failure probabilities. Each names its requirement (with
units); runs whose median did not finish are drawn in a strip of their own above the
axes, not at a sentinel value; study levels are labelled with their values."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .plots import plt

#: figures are small: this resolution keeps each PNG well under 200 kB
DPI = 80
STYLE = {0: ("C3", "o", "--"), 1: ("C0", "s", "-"), 2: ("C2", "^", ":")}


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _finite(v) -> tuple[np.ndarray, np.ndarray]:
    """(values with non-finite as NaN, mask of the non-finite ones: failed runs or a zero
    bound broken)."""
    v = np.array([np.inf if x is None else x for x in v], float)
    bad = ~np.isfinite(v)
    return np.where(bad, np.nan, v), bad


def _strip(ax, x, bad, color, marker):
    """Mark the non-finite points in a strip just above the axes."""
    if np.any(bad):
        ax.plot(np.asarray(x)[bad], np.full(int(np.sum(bad)), 1.04), marker, color=color,
                ms=5, mfc="none", transform=ax.get_xaxis_transform(), clip_on=False)


def _req(plant: dict, width: int = 110) -> str:
    """The requirement in words, wrapped for a figure title."""
    import textwrap
    return "\n".join(textwrap.wrap("requirement: " + plant.get("requirement", ""), width))


def _label(v):
    from ..robust_words import name as _name
    return _name(v)


def mismatch_figure(plant: dict, path: Path) -> Path | None:
    """Spec ratio (median over replicates) against the mismatch of each parameter; a
    median run that did not finish (or broke a zero bound) in the strip above the axes."""
    studies = [s for s in plant["studies"] if s["param"]]
    if not studies:
        return None
    n = len(studies)
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(max(2.6 * cols, 7.0), 2.3 * rows + 0.9),
                             squeeze=False, sharey=True)
    for ax, s in zip(axes.flat, studies):
        x = [100 * lev["level"][0] for lev in s["levels"]]
        for j, v in enumerate(plant["designs"]):
            c, m, ls = STYLE[j % 3]
            y, bad = _finite([lev["per_design"][v]["ratio"]["q50"] for lev in s["levels"]])
            ax.semilogy(x, y, color=c, marker=m, ls=ls, ms=4, label=_label(v))
            _strip(ax, x, bad, c, m)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_title(s["param"], fontsize=9, pad=10)
        ax.tick_params(labelsize=7)
        ax.set_xlabel(f"{s['param']} mismatch [%]", fontsize=7)
    for ax in axes.flat[n:]:
        ax.axis("off")
    axes[0, 0].set_ylabel("error / bound (median)", fontsize=8)
    axes[0, 0].legend(fontsize=6)
    fig.suptitle(f"{plant['plant']}: one parameter off (above 1: requirement lost; open "
                 "markers above an axis: the median run did not finish or broke a zero "
                 f"bound, e.g. a touchdown)\n{_req(plant)}", fontsize=8)
    return _save(fig, path)


def _level_tag(s: dict, lev: dict) -> str:
    """A study level by its values: 'noise: noise = 0.01' (lists by their first value)."""
    def val(v):
        if isinstance(v, str) and v.startswith("["):
            v = v.strip("[]").split(",")[0]
            try:
                v = float(v)
            except ValueError:
                return v
        if isinstance(v, list):
            v = v[0] if v else "[]"
        return f"{v:g}" if isinstance(v, float) else str(v)
    parts = [f"{f.split('.')[-1]}={val(v)}" for f, v in zip(s["factors"], lev["level"])]
    return s["name"] + (": " + ", ".join(parts) if parts else "")


def studies_figure(plant: dict, path: Path) -> Path | None:
    """Spec ratio (median, 5-95 % bar) per level of every study other than the
    one-parameter mismatch, per design."""
    entries = []
    for s in plant["studies"]:
        if s["param"]:
            continue
        for lev in s["levels"]:
            entries.append((_level_tag(s, lev), lev))
    if not entries:
        return None
    fig, ax = plt.subplots(figsize=(0.55 * len(entries) + 2.5, 3.4))
    x = np.arange(len(entries))
    nd = len(plant["designs"])
    for j, v in enumerate(plant["designs"]):
        c, m, _ = STYLE[j % 3]
        r = [lev["per_design"][v]["ratio"] for _, lev in entries]
        (mid, bad), (lo, _), (hi, hib) = (_finite([e[q] for e in r])
                                          for q in ("q50", "q05", "q95"))
        xs = x + (j - (nd - 1) / 2) * 0.25
        top = np.where(hib, mid, hi)        # a 95 % that did not finish: no upper bar
        err = [np.nan_to_num(np.maximum(mid - lo, 0)), np.nan_to_num(np.maximum(top - mid, 0))]
        ax.errorbar(xs, mid, yerr=err, fmt=m, color=c, ms=4, capsize=2,
                    lw=1, label=_label(v))
        _strip(ax, xs, bad, c, m)
    ax.set_yscale("log")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xticks(x, [t for t, _ in entries], rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("error / bound (median, 5-95 %)", fontsize=8)
    ax.set_title(f"{plant['plant']}: studies by level (open markers above the axes: the "
                 f"median run did not finish)\n{_req(plant)}", fontsize=8, pad=12)
    ax.legend(fontsize=7)
    return _save(fig, path)


def margins_figure(plant: dict, path: Path) -> Path | None:
    """The margin interval of every parameter, per design: the first loss on each side
    with its resolution as an error bar, an arrow where a side held beyond the searched
    limit, hatched windows where the requirement holds again past the first loss, x for
    a nominal run that fails, and 'knife edge' where the nominal run is near the bound."""
    ds = plant["designs"]
    params = list(plant["margins"].get(ds[-1], {}) or plant["margins"].get(ds[0], {}))
    if not params:
        return None
    lim = plant["margin_settings"]["limit"]
    fig, ax = plt.subplots(figsize=(6.4, 0.42 * len(params) * len(ds) + 1.6))
    y = np.arange(len(params))
    for j, v in enumerate(ds):
        c = STYLE[j % 3][0]
        for i, p in enumerate(params):
            m = plant["margins"].get(v, {}).get(p)
            yy = i + (j - (len(ds) - 1) / 2) * 0.35
            if m is None:
                continue
            if not m["nominal_holds"]:
                ax.plot([0], [yy], "x", color=c, ms=7,
                        label=f"{_label(v)}: fails at nominal" if i == 0 else None)
                continue
            ax.barh(yy, 100 * (m["pos"] - m["neg"]), left=100 * m["neg"], height=0.3,
                    color=c, alpha=0.7, label=_label(v) if i == 0 else None)
            for key, edge in (("neg", m["neg"]), ("pos", m["pos"])):
                sd = (m.get("sides") or {}).get(key, {})
                sign = -1 if key == "neg" else 1
                if sd.get("beyond", False):
                    ax.annotate("", xy=(100 * edge + sign * 4, yy), xytext=(100 * edge, yy),
                                arrowprops={"arrowstyle": "->", "color": c, "lw": 1.2})
                elif sd.get("resolution") is not None:
                    ax.errorbar([100 * edge + sign * 50 * sd["resolution"]], [yy],
                                xerr=[[50 * sd["resolution"]], [50 * sd["resolution"]]],
                                color="k", lw=1, capsize=2)
                for a, b in sd.get("holds_again", []):
                    lo, hi = sorted((100 * a, 100 * b))
                    ax.barh(yy, max(hi - lo, 2.0), left=lo, height=0.3, color="none",
                            ec=c, hatch="///", lw=0.8)
            if m.get("knife_edge"):
                ax.text(100 * m["pos"] + 6, yy, f"knife edge ({100 * m['nominal_ratio']:.0f} %"
                        " of bound)", fontsize=6, va="center", color=c)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlim(-100 * lim - 8, 100 * lim + 8)
    ax.set_yticks(y, params, fontsize=8)
    ax.set_xlabel("relative error of the true parameter [%]\nx: fails at nominal; arrow: "
                  "holds beyond the searched limit; error bar: resolution;\nhatched: holds "
                  "again past the first loss (not margin)", fontsize=7)
    ax.set_title(f"{plant['plant']}: mismatch margins (first loss from nominal)\n"
                 f"{_req(plant, 85)}", fontsize=8)
    ax.legend(fontsize=7, loc="lower right")
    return _save(fig, path)


def pfail_figure(summary: dict, path: Path) -> Path | None:
    """P(fail) with its Wilson interval, per plant, design and Monte Carlo study."""
    bars = []
    for p in summary["plants"]:
        for v in p["designs"]:
            for g, b in p["headlines"][v].items():
                if g.startswith("mc"):
                    bars.append((f"{p['plant']} {g}", v, b))
    if not bars:
        return None
    groups = list(dict.fromkeys(b[0] for b in bars))
    designs = list(dict.fromkeys(b[1] for b in bars))
    fig, ax = plt.subplots(figsize=(0.9 * len(groups) + 2.5, 3.2))
    for j, v in enumerate(designs):
        c = STYLE[j % 3][0]
        for i, g in enumerate(groups):
            b = next((e[2] for e in bars if e[0] == g and e[1] == v), None)
            if b is None:
                continue
            xx = i + (j - (len(designs) - 1) / 2) * 0.3
            ax.bar(xx, b["p_fail"], width=0.28, color=c, alpha=0.7,
                   label=_label(v) if i == 0 else None)
            err = [[max(0.0, b["p_fail"] - b["p_lo"])], [max(0.0, b["p_hi"] - b["p_fail"])]]
            ax.errorbar(xx, b["p_fail"], yerr=err, color="k", capsize=2, lw=1)
    ax.set_xticks(range(len(groups)), groups, fontsize=8, rotation=20)
    ax.set_ylim(0, 1.05)
    from ..robust_words import ci as _ci
    ax.set_ylabel(f"P(fail), {_ci(summary['plants'][0])}", fontsize=8)
    reqs = "; ".join(f"{p['plant']}: {p.get('requirement', '')}" for p in summary["plants"])
    import textwrap
    ax.set_title("all parameters off at once: +-20 % (mc20), +-50 % (mc50)\n" +
                 "\n".join(textwrap.wrap("a run fails when it does not finish or misses: " + reqs,
                                           130)),
                 fontsize=6)
    ax.legend(fontsize=7)
    return _save(fig, path)
