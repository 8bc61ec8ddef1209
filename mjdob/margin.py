"""Mismatch margins: how far one true parameter may be off before a specification is lost.

``margin(scenario, "C2", Requirement("x", "x1", bound=0.5, target=20.0, t_from=16 h))``
answers "C2 may be off by -a % ... +b % before max |x1 - 20 degC| over t >= 16 h exceeds
0.5 K". Along each direction it brackets the first failing relative error with a batch of
probes at once (``run_batch``), then narrows the bracket the same way until it is
narrower than ``tol``. It assumes that the requirement, once lost along a direction,
stays lost further out (the bracket is the first loss it finds).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError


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

    def error(self, res) -> float:
        """max |value - target| over the window (inf for a failed run)."""
        if not res.ok:
            return math.inf
        col = res.column(self.array, self.label)
        ref = self.target if self.target is not None else res.column("y_ref", self.label)
        win = res.t >= self.t_from - 1e-9
        if not np.any(win):
            raise ConfigError(f"requirement: no recorded row at t >= {self.t_from} s")
        return float(np.max(np.abs((col - ref)[win])))

    def holds(self, res) -> bool:
        return self.error(res) <= self.bound

    def words(self) -> str:
        target = f"{self.target:g}" if self.target is not None else "reference"
        return (f"max |{self.label} - {target}| over t >= {self.t_from:g} s exceeds "
                f"{self.bound:g}")


def margin(scenario, param: str, req: Requirement, limit: float = 0.9,
           tol: float = 0.005, probes: int = 8) -> tuple[float, float]:
    """(negative, positive) relative errors of ``param`` at the edge of ``req``.

    Each is the largest |error| found to hold (within ``tol``), searched up to ``limit``
    (relative; the negative side stops short of -1). A side that holds everywhere up to
    the limit returns +-limit; a nominal run that already fails returns (0, 0)."""
    _check_param(scenario, param)
    if not req.holds(_run([scenario], param, [0.0])[0]):
        return (0.0, 0.0)
    neg = _edge(scenario, param, req, -min(limit, 0.999), tol, probes)
    pos = _edge(scenario, param, req, limit, tol, probes)
    return (neg, pos)


def _check_param(scenario, param: str) -> None:
    floats = [f.name for f in dataclasses.fields(scenario.params)
              if isinstance(getattr(scenario.params, f.name), float)]
    if param not in floats:
        raise ConfigError(f"--param: unknown parameter {param!r}; allowed: {', '.join(floats)}")


def _edge(scenario, param, req, far: float, tol: float, probes: int) -> float:
    """The last holding relative error between 0 and ``far`` (within ``tol``)."""
    ok, bad = 0.0, None
    points = list(np.linspace(0.0, far, probes + 1)[1:])  # the first round reaches far
    while True:
        held = [req.holds(r) for r in _run([scenario] * len(points), param, points)]
        if all(held):
            if bad is None:
                return far  # holds up to the limit
            ok = points[-1]
        else:
            i = held.index(False)
            bad, ok = points[i], (points[i - 1] if i else ok)
        if abs(bad - ok) <= tol:
            return float(ok)
        points = list(np.linspace(ok, bad, probes + 2)[1:-1])


def _run(scenarios, param: str, rel: list[float]) -> list:
    from .batch import run_batch
    from .scenario import apply_overrides
    base = scenarios[0]
    scs = [apply_overrides(base, [f"mismatch.{param}={float(v)!r}"]) for v in rel]
    return run_batch(scs)
