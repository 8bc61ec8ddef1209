"""Issue 20's options in the compiled U-CAT loop (issue 24): observer conditioning
(controller.u_max, du_max, condition), limited replans (controller.limit_replans) and the
Transfer reference, each against the generic numpy loop within the derived tolerance
(tests/equivalence.py). Each case also checks, on the generic loop's own controller, that
the option acted (a clipped command, a replan slowed below K, the circle after the join),
so a comparison never passes on a path the run did not take."""
import numpy as np
import pytest

pytest.importorskip("numba")

import mjdob  # noqa: E402
from mjdob.controllers.conditioning import Conditioned  # noqa: E402
from mjdob.controllers.event import EventFlatness  # noqa: E402
from mjdob.kernels import ucat as kernel  # noqa: E402
from mjdob.kernels.driver import run_group  # noqa: E402
from mjdob.sim import build, run_loop  # noqa: E402
from equivalence import assert_same_run  # noqa: E402

def scenario(name, horizon, *overrides):
    return mjdob.apply_overrides(mjdob.get_scenario(name), [f"horizon={horizon}", *overrides])


def generic(sc, monkeypatch):
    """The generic loop's run, the decay rates of every replan it made over K (its own
    EventFlatness._replan, observed) and how many commands conditioning changed."""
    rates, changed = [], [0]
    replan, condition = EventFlatness._replan, Conditioned.condition

    def observed_replan(self, t, x, w):
        out = replan(self, t, x, w)
        rates.append(np.asarray(out[1], float) / self.K)
        return out

    def observed_condition(self, t, u):
        c = condition(self, t, u)
        changed[0] += int(np.any(c != u))
        return c

    monkeypatch.setattr(EventFlatness, "_replan", observed_replan)
    monkeypatch.setattr(Conditioned, "condition", observed_condition)
    res = run_loop(sc, build(sc))
    monkeypatch.undo()
    return res, np.array(rates), changed[0]


def kernel_runs(scenarios):
    parts = [build(sc) for sc in scenarios]
    reasons = [kernel.unsupported(pt, sc) for pt, sc in zip(parts, scenarios)]
    assert reasons == [None] * len(parts)
    return run_group(kernel, parts, scenarios)


def numpy_reference(sc):
    return mjdob.run(sc, engine="numpy")


CASES = {
    # the robust level's design as it is: the turn, conditioning, limited replans
    "real-thrust": ("ucat-real-thrust", 4.0),
    # off the reference at rest: the first plan is slowed to K/4; a finite rate limit too
    "offset-rate": ("ucat-real-thrust", 4.0, "params.x0=[-3.5, 0.0, 3.5, 0.0, 0.2, 0.0]",
                    "controller.du_max=[4.0, 4.0, 1.0]"),
    # a little off: the first plan at K/2, a replan at K
    "small-offset": ("ucat-real-thrust", 4.0, "params.x0=[-3.9, 0.0, 3.9, 0.0, 0.05, 0.0]",
                     "controller.eps=0.01"),
    # a join at 2.5 s: the transfer's quintics, then the circle; replans at every tick
    "fast-join": ("ucat-real-thrust", 4.0, "reference.turn_duration=1.0",
                  "reference.duration=2.5", "controller.eps=0.02"),
    # the paper's circle under conditioning and limited replans, events estimate use
    "circle": ("ucat-paper-events", 4.0, "controller.u_max=[3.6, 3.6, 0.72]",
               "controller.condition=true", "controller.limit_replans=true"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_issue20_options_match_generic_loop(case, monkeypatch):
    name, horizon, *overrides = CASES[case]
    sc = scenario(name, horizon, *overrides)
    g, rates, changed = generic(sc, monkeypatch)
    k, = kernel_runs([sc])
    assert g.ok
    assert_same_run(k, g, sc, what=case, runner=numpy_reference)
    # the options acted in this run (else the comparison proves nothing about them)
    if case not in ("real-thrust", "small-offset"):  # (these stay within the limits)
        assert changed > 0, "conditioning never changed a command"
    if case != "real-thrust":   # (starts on the reference: a zero plan, any K)
        assert np.any(rates < 1.0), "no replan was slowed"
    if case in ("offset-rate", "small-offset"):  # an intermediate decay was chosen
        assert np.any((rates > 0.125) & (rates < 1.0))
    if case == "offset-rate":   # the rate limit held on the command sent
        assert np.all(np.abs(np.diff(g.arrays["u_cmd"], axis=0))
                      <= np.array([4.0, 4.0, 1.0]) * 0.01 + 1e-12)
    if case == "fast-join":
        assert np.sum(g.event) >= 5 and g.t[-1] > 2.5


def test_mixed_batch_each_member_its_own_options(monkeypatch):
    """Members with and without the options in one group: per-member flags, limits and
    references (Transfer and Circle)."""
    limits = ["controller.u_max=[3.6, 3.6, 0.72]", "controller.condition=true",
              "controller.limit_replans=true"]
    scs = [scenario("ucat-real-thrust", 3.0, *CASES["offset-rate"][2:]),
           scenario("ucat-real-thrust", 3.0, *CASES["small-offset"][2:]),
           scenario("ucat-limited", 3.0, "seed=4"),     # the same actuator, no options
           scenario("ucat-limited", 3.0, *limits[:2], "controller.eps=0.03"),
           scenario("ucat-limited", 3.0, *limits[::2], "controller.K=[1.5, 2.5, 3.0]")]
    ks = kernel_runs(scs)
    for k, sc in zip(ks, scs):
        g, _, _ = generic(sc, monkeypatch)
        assert_same_run(k, g, sc, what=sc.name, runner=numpy_reference)


def test_options_the_kernel_lacks_give_a_reason():
    """A limited replan with other checks than the kernel's is not claimed."""
    sc = scenario("ucat-real-thrust", 1.0)
    pt = build(sc)
    pt.controller.inner.CHECKS = 8
    assert "limit_replans" in kernel.unsupported(pt, sc)
