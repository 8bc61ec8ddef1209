"""The margin is the first loss scanning outward from nominal: a failure window close to
nominal is found even where the requirement holds again further out, the resolution is
stated, later holding windows and still-growing errors are reported as what they are."""
from types import SimpleNamespace

import pytest

import mjdob
import mjdob.margin as mm
from mjdob.cli import main
from mjdob.margin import Requirement, scan_points, search
from mjdob.requirements import interval


class Window:
    """A synthetic requirement: lost for relative errors in [lo, hi] only."""

    def __init__(self, lo, hi, grow=()):
        self.lo, self.hi, self.grow = lo, hi, grow

    def ratio(self, r):
        return 2.0 if self.lo <= r.v <= self.hi else 0.5

    def holds(self, r):
        return self.ratio(r) <= 1

    def growing(self, r):
        return any(abs(r.v - g) < 1e-9 for g in self.grow)

    def words(self):
        return "synthetic"


@pytest.fixture
def fake(monkeypatch):
    calls = []

    def run(base, param, rel):
        calls.append(list(rel))
        return [SimpleNamespace(v=float(v)) for v in rel]
    monkeypatch.setattr(mm, "_run", run)
    return calls


def test_a_planted_window_next_to_nominal_is_the_first_loss(fake):
    sc = mjdob.get_scenario("hvac-paper")
    res = search(sc, "Ts", Window(0.03, 0.09), tol=0.002)
    assert 0.03 - 0.002 <= res.pos.edge < 0.03 <= res.pos.fail <= 0.03 + 0.002
    assert res.pos.resolution <= 0.002
    # past the window it holds again: reported, not taken as margin
    assert res.pos.holds_again and res.pos.holds_again[0][0] > 0.09
    assert res.pos.holds_again[-1][1] == 0.9
    assert res.neg.beyond and res.neg.edge == -0.9
    s = res.sentence()
    assert "holds again at" in s and "not margin" in s and "beyond the searched limit" in s
    # scan in one batch, then one batch per bisection round for both sides
    assert len(fake[0]) == 1 + 2 * len(scan_points(0.01, 1.5, 0.9))
    assert res.runs == sum(map(len, fake))


def test_the_old_bisection_missed_that_window():
    # 8 probes over 0 .. 0.9 (the old first round) all lie outside [0.03, 0.09]
    import numpy as np
    assert not any(0.03 <= p <= 0.09 for p in np.linspace(0, 0.9, 9)[1:])
    assert any(0.03 <= p <= 0.09 for p in scan_points(0.01, 1.5, 0.9))


def test_fixed_steps_and_a_failing_nominal(fake):
    sc = mjdob.get_scenario("hvac-paper")
    assert scan_points(0.1, 1, 0.45) == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.45])
    res = search(sc, "Ts", Window(-0.35, -0.25), step=0.1, growth=1, tol=0.01)
    assert -0.25 < res.neg.edge <= -0.24 and res.pos.beyond
    res = search(sc, "Ts", Window(-0.01, 0.01))
    assert not res.nominal_holds and res.edges() == (0.0, 0.0)
    assert "fails at nominal" in res.sentence()


def test_growing_errors_are_flagged(fake):
    sc = mjdob.get_scenario("hvac-paper")
    res = search(sc, "Ts", Window(0.5, 0.6, grow=(0.0225,)))
    assert res.pos.growing == [0.0225]
    assert "still growing at run end at +2.2 %" in res.sentence()


def test_growing_from_a_series():
    import numpy as np
    t = np.linspace(0, 10, 101)
    assert mm.growing(t, t / 10, 1.0)                  # worst at the end, at the bound
    assert not mm.growing(t, t / 100, 1.0)             # at the end but small
    assert not mm.growing(t, np.exp(-t), 1.0)          # decaying


def test_hvac_ts_has_a_failure_window_above_plus_2_percent():
    """The issue's HVAC finding: +3 ... +9 % of Ts fails, +10/+12 % hold only because the
    run ends while the error grows (1-s period: the same numbers to 1 %)."""
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"),
                               ["dt_control=1.0", "dt_physics=1.0"])
    req = Requirement("z", "x2", 0.5, None, 57600.0)
    res = search(sc, "Ts", req)
    assert 0.02 < res.pos.edge < 0.04 and res.pos.fail - res.pos.edge <= 0.005
    run = lambda v: mjdob.run(mjdob.apply_overrides(sc, [f"mismatch.Ts={v!r}"]))
    assert req.holds(run(res.pos.edge)) and not req.holds(run(0.04))


def test_the_cli_reports_an_upper_edge_below_4_percent(capsys):
    """The issue's "done when", at the paper's 0.1-s period."""
    assert main(["margin", "hvac-paper", "--param", "Ts", "--label", "x2", "--bound", "0.5",
                 "--t-from", "57600"]) == 0
    out = capsys.readouterr().out
    assert "Ts may be off by -90.0 % ... +2." in out
    assert "first loss at +2." in out and "holds again" in out


def test_intervals_from_scipy():
    from scipy.stats import binomtest
    w = binomtest(3, 20).proportion_ci(method="wilson")
    assert interval(3, 20) == pytest.approx((w.low, w.high))
    e = binomtest(0, 50).proportion_ci(method="exact")
    assert interval(0, 50, "exact") == pytest.approx((0.0, e.high))
    assert interval(0, 0) == (0.0, 1.0)


def test_a_margin_over_replicates_brackets_the_pfail_crossing(monkeypatch):
    """replicate_margin: P(fail) per scan point from seeds; the edge is where P(fail)
    reaches the level, bracketed by the intervals (surely holds / surely fails)."""
    sc = mjdob.get_scenario("ucat-paper")
    seen = []

    def batch(scs):
        seen.extend(scs)
        # fails with probability rising linearly from 0 at +10 % to 1 at +40 %, by seed
        out = []
        for s in scs:
            v = s.mismatch.get("a22", 0.0)
            frac = min(max((v - 0.1) / 0.3, 0.0), 1.0)
            out.append(SimpleNamespace(fail=(s.seed % 8) < round(8 * frac)))
        return out
    monkeypatch.setattr(mm, "_batch", batch)

    class Req:
        def holds(self, r):
            return not r.fail
    res = mm.replicate_margin(sc, "a22", Req(), replicates=8, level=0.5, limit=0.9,
                              step=0.05, growth=1)
    assert res["runs"] == len(seen) == 8 * (1 + 2 * len(scan_points(0.05, 1, 0.9)))
    assert sorted({s.seed for s in seen}) == list(range(8))
    pos = res["pos"]
    assert pos["edge"] == pytest.approx(0.25)          # 4/8 at +25 %
    assert 0.1 <= pos["inner"] < pos["edge"] < pos["outer"] <= 0.4
    lo, hi = interval(4, 8)
    i = pos["points"].index(pos["edge"])
    assert (pos["lo"][i], pos["hi"][i]) == pytest.approx((lo, hi))
    assert res["neg"]["edge"] is None and res["neg"]["outer"] is None
    assert res["nominal"]["failed"] == 0
