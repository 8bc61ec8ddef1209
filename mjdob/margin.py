"""Mismatch margins: how far one true parameter may be off before a requirement is lost.

``search(scenario, "C2", Requirement("x", "x1", bound=0.5, target=20.0, t_from=16 h))``
answers "C2 may be off by -a % ... +b % before max |x1 - 20 degC| over t >= 16 h exceeds
0.5 K" as the **first loss scanning outward from nominal**:

1. *Scan.* Along each direction the relative error runs over a grid that starts at
   ``step`` and grows by ``growth`` per point (``growth = 1``: fixed steps of ``step``)
   up to ``limit``; both directions' points are one batch (``run_batch``).
2. *Bisect* the first holding/failing pair of each direction (the failing point nearest
   to nominal and the holding one before it) with ``probes`` points per round, one batch
   for both directions per round, until the pair is at most ``tol`` apart. The edge is
   the last holding point; its *resolution* is the distance to the first failing one.
3. *Report what lies beyond.* Scan points past the first loss where the requirement
   holds again are reported as ``holds_again`` windows (at the scan's resolution): they
   are not margin. A holding run whose error is still growing at the end of its window
   (:func:`growing`: its envelope rises by >= 30 % of the bound over the window, peaks at
   the end, at >= half the bound) is flagged: a longer run could lose the requirement
   there.

What the search can miss, stated: a failure window narrower than the scan spacing at its
distance from nominal (the spacing is ``step * growth ** i``) between two holding scan
points. The first step bounds what is missed next to nominal.

``replicate_margin`` is the margin over seeds and noise: at every scan point ``n``
replicates (seeds ``seed + 0 .. n - 1``) give P(fail) with its interval
(:func:`mjdob.requirements.interval`); the edge is the first point where P(fail) reaches
``level``, bracketed by the last point whose interval lies below ``level`` and the first
whose interval lies above it.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ConfigError

#: defaults of the scan: first step 1 %, each next step 1.5 times the last
STEP, GROWTH = 0.01, 1.5
#: a holding run is "still growing" (:func:`growing`) when the envelope of its error (max
#: per tenth of the window) rises by >= GROWING_RISE of the bound over the window, peaks
#: in the last two tenths and ends at >= GROWING_SHARE of the bound
SEGMENTS, GROWING_RISE, GROWING_SHARE = 10, 0.3, 0.5


@dataclass(frozen=True)
class Requirement:
    """Column ``label`` of recorded array ``array`` stays within ``bound`` of ``target``
    for t >= ``t_from`` s, in a run that did not fail. ``target`` None: the matching
    column of the reference ``y_ref`` (for ``array = "z"``)."""

    array: str
    label: str
    bound: float
    target: float | None = None
    t_from: float = 0.0

    def series(self, res) -> tuple[np.ndarray, np.ndarray]:
        """(t, |value - target|) over the window."""
        col = res.column(self.array, self.label)
        ref = self.target if self.target is not None else res.column("y_ref", self.label)
        win = res.t >= self.t_from - 1e-9
        if not np.any(win):
            raise ConfigError(f"requirement: no recorded row at t >= {self.t_from} s")
        return res.t[win], np.abs((col - ref)[win])

    def error(self, res) -> float:
        """max |value - target| over the window (inf for a failed run)."""
        if not res.ok:
            return math.inf
        return float(np.max(self.series(res)[1]))

    def ratio(self, res) -> float:
        e = self.error(res)
        return e / self.bound if self.bound > 0 else (math.inf if e > 0 else 0.0)

    def holds(self, res) -> bool:
        return self.ratio(res) <= 1.0

    def growing(self, res) -> bool:
        if not res.ok:
            return False
        return growing(*self.series(res), self.bound)

    def words(self) -> str:
        target = f"{self.target:g}" if self.target is not None else "reference"
        return (f"max |{self.label} - {target}| over t >= {self.t_from:g} s exceeds "
                f"{self.bound:g}")


def growing(t: np.ndarray, e: np.ndarray, bound: float) -> bool:
    """The run ended while the error was still growing: the envelope of the window (the
    max per tenth of it) rises by at least GROWING_RISE of the bound over the window
    (least-squares line through the ten maxima), its peak is in the last two tenths, and
    the last tenth is at >= GROWING_SHARE of the bound. A steady jitter (event timing)
    or a decay is not growth."""
    if e.size < 10 or not t[-1] > t[0]:
        return False
    edges = np.linspace(t[0], t[-1], SEGMENTS + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, SEGMENTS - 1)
    m = np.array([e[idx == i].max() if np.any(idx == i) else np.nan for i in range(SEGMENTS)])
    ok = np.isfinite(m)
    if ok.sum() < 3 or not ok[-1]:
        return False
    c = 0.5 * (edges[:-1] + edges[1:])
    rise = np.polyfit(c[ok], m[ok], 1)[0] * (t[-1] - t[0])
    return bool(rise >= GROWING_RISE * bound and int(np.nanargmax(m)) >= SEGMENTS - 2
                and m[-1] >= GROWING_SHARE * bound)


class FromRows:
    """Requirements of :mod:`mjdob.requirements` (runs.csv columns) for a margin search:
    a probe's verdict is the one its runs.csv row would get."""

    def __init__(self, reqs, horizon: float | None = None, dt_control: float | None = None):
        self.reqs = tuple(reqs)

    def row(self, res) -> dict:
        from .sweep import metric_columns
        return {"status": res.status, "failure": res.failure, **metric_columns(res)}

    def ratio(self, res) -> float:
        from .requirements import spec_ratio
        return spec_ratio(self.reqs, self.row(res))

    def holds(self, res) -> bool:
        return self.ratio(res) <= 1.0

    def growing(self, res) -> bool:
        """A tracking requirement (max or RMS of z - y_ref) that is still growing at the
        end of its window (from the recorded rows; False without them)."""
        if not res.ok or not len(res.t):
            return False
        from .metrics import steady_window
        for r in self.reqs:
            if r.label is None or "tracking_error" not in r.metric:
                continue
            try:
                col = res.column("z", r.label) - res.column("y_ref", r.label)
            except KeyError:
                continue
            t0 = steady_window(res)[0] if r.metric.startswith("steady_") else -math.inf
            win = res.t >= t0
            e = np.abs(col[win])
            if "rms" in r.metric:
                e = np.sqrt(np.cumsum(e ** 2) / np.arange(1, e.size + 1))
            if growing(res.t[win], e, r.bound):
                return True
        return False

    def words(self) -> str:
        return " or ".join(f"{r.title} > {r.bound:g}" for r in self.reqs)


@dataclass
class Side:
    """One direction of a margin search (signed relative errors)."""

    edge: float                      # the last holding point before the first loss
    fail: float | None               # the first failing point (None: held to the limit)
    limit: float                     # the searched limit (signed)
    holds_again: list = field(default_factory=list)   # [(from, to)] past the first loss
    growing: list = field(default_factory=list)       # holding points still growing

    @property
    def beyond(self) -> bool:
        return self.fail is None

    @property
    def resolution(self) -> float:
        return 0.0 if self.fail is None else abs(self.fail - self.edge)


@dataclass
class MarginResult:
    param: str
    nominal_ratio: float             # nominal value / bound (<= 1 holds)
    neg: Side
    pos: Side
    runs: int
    step: float
    growth: float
    tol: float
    words: str = ""

    @property
    def nominal_holds(self) -> bool:
        return self.nominal_ratio <= 1.0

    @property
    def knife_edge(self) -> bool:
        from .requirements import knife_edge
        return knife_edge(self.nominal_ratio)

    def edges(self) -> tuple[float, float]:
        return (self.neg.edge, self.pos.edge)

    def to_dict(self) -> dict:
        def side(s):
            return {"edge": s.edge, "fail": s.fail, "limit": s.limit, "beyond": s.beyond,
                    "resolution": s.resolution, "holds_again": [list(w) for w in s.holds_again],
                    "growing": list(s.growing)}
        return {"param": self.param, "nominal_ratio": self.nominal_ratio,
                "nominal_holds": self.nominal_holds, "knife_edge": self.knife_edge,
                "neg": self.neg.edge, "pos": self.pos.edge,
                "sides": {"neg": side(self.neg), "pos": side(self.pos)}, "runs": self.runs,
                "step": self.step, "growth": self.growth, "tol": self.tol}

    def sentence(self, name: str = "") -> str:
        """One line: the margin, its resolution and what lies beyond."""
        from .requirements import knife_words
        head = f"{name}: " if name else ""
        if not self.nominal_holds:
            return (f"{head}{self.param}: the requirement fails at nominal (value at "
                    f"{100 * self.nominal_ratio:.0f} % of the bound): no margin; {self.words}")
        out = [f"{head}{self.param} may be off by {_pc(self.neg.edge)} ... {_pc(self.pos.edge)} "
               f"before {self.words}"]
        for s, sign in ((self.neg, "-"), (self.pos, "+")):
            if s.beyond:
                out.append(f"the {sign} side holds beyond the searched limit {_pc(s.limit)}")
            else:
                out.append(f"{sign} edge resolved to {100 * s.resolution:.2g} % "
                           f"(first loss at {_pc(s.fail)})")
            for a, b in s.holds_again:
                out.append(f"holds again at {_pc(a)}" + (f" ... {_pc(b)}" if b != a else "") +
                           " (past the first loss: not margin)")
            if s.growing:
                out.append("error still growing at run end at "
                           f"{', '.join(map(_pc, s.growing))}")
        if self.knife_edge:
            out.append(knife_words(self.nominal_ratio))
        out.append(f"scan from {100 * self.step:g} % x {self.growth:g} per step, "
                   f"bisected to {100 * self.tol:g} %; {self.runs} runs")
        return "; ".join(out)


def _pc(v: float) -> str:
    return f"{100 * v:+.1f} %"


def scan_points(step: float, growth: float, limit: float) -> list[float]:
    """Magnitudes step, step * growth, ... (growth 1: step, 2 step, ...) up to the limit,
    the limit included."""
    if not (step > 0 and growth >= 1 and limit > 0):
        raise ConfigError(f"margin scan: need step > 0, growth >= 1, limit > 0; got step = "
                          f"{step}, growth = {growth}, limit = {limit}")
    out, x = [], step
    while x < limit - 1e-12:
        out.append(x)
        x = step * (len(out) + 1) if growth == 1 else step * growth ** len(out)
    return out + [limit]


def search(scenario, param: str, req, limit: float = 0.9, tol: float = 0.005,
           probes: int = 8, step: float = STEP, growth: float = GROWTH) -> MarginResult:
    """The first loss of ``req`` along each direction of ``param`` (see the module)."""
    _check_param(scenario, param)
    if not (0 < tol) or not probes >= 1:
        raise ConfigError(f"margin: need tol > 0 and probes >= 1; got {tol}, {probes}")
    lims = {-1: -min(limit, 0.999), 1: limit}
    pts = {d: [d * x for x in scan_points(step, growth, abs(lims[d]))] for d in (-1, 1)}
    values = [0.0] + pts[-1] + pts[1]
    res = _run(scenario, param, values)
    nominal = req.ratio(res[0])
    runs = len(values)
    ratios = {d: [req.ratio(r) for r in (res[1:1 + len(pts[-1])] if d < 0
                                        else res[1 + len(pts[-1]):])] for d in (-1, 1)}
    grow = {d: [p for p, r, x in zip(pts[d], ratios[d],
                                     res[1:1 + len(pts[-1])] if d < 0 else res[1 + len(pts[-1]):])
                if r <= 1.0 and req.growing(x)] for d in (-1, 1)}
    if not nominal <= 1.0:
        empty = {d: Side(0.0, 0.0, lims[d]) for d in (-1, 1)}
        return MarginResult(param, nominal, empty[-1], empty[1], 1, step, growth, tol,
                            req.words())
    sides, brackets = {}, {}
    for d in (-1, 1):
        held = [r <= 1.0 for r in ratios[d]]
        if all(held):
            sides[d] = Side(lims[d], None, lims[d], growing=grow[d])
            continue
        i = held.index(False)
        brackets[d] = [pts[d][i - 1] if i else 0.0, pts[d][i]]
        again, cur = [], None
        for p, h in zip(pts[d][i + 1:], held[i + 1:]):
            if h:
                cur = [p, p] if cur is None else [cur[0], p]
            elif cur is not None:
                again.append(tuple(cur))
                cur = None
        if cur is not None:
            again.append(tuple(cur))
        sides[d] = Side(0.0, None, lims[d], again, grow[d])
    # bisect the first holding/failing pair of each open direction, one batch per round
    while any(abs(b - a) > tol for a, b in brackets.values()):
        todo = {d: list(np.linspace(a, b, probes + 2)[1:-1]) for d, (a, b) in brackets.items()
                if abs(b - a) > tol}
        flat = [p for d in todo for p in todo[d]]
        out = _run(scenario, param, flat)
        runs += len(flat)
        k = 0
        for d, ps in todo.items():
            rs = out[k:k + len(ps)]
            k += len(ps)
            a, b = brackets[d]
            for p, r in zip(ps, rs):
                if req.ratio(r) <= 1.0:
                    a = p
                    if req.growing(r):
                        sides[d].growing.append(float(p))
                else:
                    b = p
                    break
            brackets[d] = [a, b]
    for d, (a, b) in brackets.items():
        sides[d].edge, sides[d].fail = float(a), float(b)
    for s in sides.values():
        s.growing = sorted({float(g) for g in s.growing}, key=abs)
    return MarginResult(param, nominal, sides[-1], sides[1], runs, step, growth, tol,
                        req.words())


def margin(scenario, param: str, req, limit: float = 0.9, tol: float = 0.005,
           probes: int = 8, step: float = STEP, growth: float = GROWTH) -> tuple[float, float]:
    """(negative, positive) relative errors of ``param`` at the first loss of ``req``
    (:func:`search`): the last holding point of each side, +-limit where a side holds up
    to the searched limit, (0, 0) when the nominal run already fails."""
    return search(scenario, param, req, limit, tol, probes, step, growth).edges()


@dataclass
class ReplicateSide:
    points: list                     # signed relative errors
    failed: list                     # failures per point
    lo: list
    hi: list
    edge: float | None               # first point with P(fail) >= level (None: none)
    inner: float                     # last point (from nominal) whose interval is below level
    outer: float | None              # first point whose interval is above level


def replicate_margin(scenario, param: str, req, replicates: int = 8, level: float = 0.5,
                     limit: float = 0.9, step: float = 0.025, growth: float = 1.6,
                     method: str = "wilson", confidence: float = 0.95) -> dict:
    """P(fail) of ``req`` over ``replicates`` seeds at nominal and every scan point (see
    the module): per side the first point where P(fail) >= ``level`` with the bracket
    [inner, outer] its intervals give."""
    from .requirements import interval
    _check_param(scenario, param)
    if replicates < 1 or not 0 < level < 1:
        raise ConfigError(f"replicate margin: need replicates >= 1 and 0 < level < 1; got "
                          f"{replicates}, {level}")
    lims = {-1: -min(limit, 0.999), 1: limit}
    pts = {d: [d * x for x in scan_points(step, growth, abs(lims[d]))] for d in (-1, 1)}
    values = [0.0] + pts[-1] + pts[1]
    scs = []
    from .scenario import with_values
    for v in values:
        sc = with_values(scenario, {f"mismatch.{param}": float(v)})
        scs += [with_values(sc, {"seed": scenario.seed + r}) for r in range(replicates)]
    res = _batch(scs)
    fails = [sum(not req.holds(r) for r in res[i * replicates:(i + 1) * replicates])
             for i in range(len(values))]
    cis = [interval(k, replicates, method, confidence) for k in fails]
    out = {"param": param, "replicates": replicates, "level": level, "method": method,
           "confidence": confidence, "runs": len(scs), "step": step, "growth": growth,
           "nominal": {"failed": fails[0], "lo": cis[0][0], "hi": cis[0][1]}}
    i = 1
    for d, name in ((-1, "neg"), (1, "pos")):
        n = len(pts[d])
        f, c = fails[i:i + n], cis[i:i + n]
        i += n
        edge = next((p for p, k in zip(pts[d], f) if k / replicates >= level), None)
        inner = 0.0
        for p, (lo, hi) in zip(pts[d], c):
            if hi < level:
                inner = p
            else:
                break
        outer = next((p for p, (lo, hi) in zip(pts[d], c) if lo > level), None)
        out[name] = dataclasses.asdict(ReplicateSide(
            pts[d], f, [x[0] for x in c], [x[1] for x in c], edge, inner, outer))
        out[name]["limit"] = lims[d]
    return out


def _check_param(scenario, param: str) -> None:
    floats = [f.name for f in dataclasses.fields(scenario.params)
              if isinstance(getattr(scenario.params, f.name), float)]
    if param not in floats:
        raise ConfigError(f"--param: unknown parameter {param!r}; allowed: {', '.join(floats)}")


def _run(base, param: str, rel: list[float]) -> list:
    from .scenario import with_values
    return _batch([with_values(base, {f"mismatch.{param}": float(v)}) for v in rel])


def _batch(scs) -> list:
    from .batch import run_batch
    return run_batch(scs)
