"""The paper's AMB claims (Sec. 4.2, Fig. 2) on the MuJoCo plant, the Fig. 2 report, and a
robustness check against parameter errors and a 2 N step load."""
import numpy as np
import pytest

import mjdob
from mjdob.plants.amb import touchdown_summary
from mjdob.scenarios import reports

SINE = '{kind="sine", channel="force", amplitude=0.2, frequency=2.0}'
STEP = '{kind="step", channel="force", time=0.3, value=2.0}'


@pytest.fixture(scope="module")
def paper_runs():
    """The full 2-s amb-paper and amb-paper-nodob (1e-5 s physics steps, 200k each)."""
    return {n: mjdob.run(mjdob.get_scenario(n)) for n in ("amb-paper", "amb-paper-nodob")}


def peak_last_second(res):
    return float(np.max(np.abs(res.x[res.t >= res.t[-1] - 1.0 - 1e-12, 0])))


def test_paper_scenarios_are_as_the_paper_says():
    sc = mjdob.get_scenario("amb-paper")
    assert "paper" in sc.tags and sc.horizon == 2.0
    assert sc.dt_control == 1e-4 and sc.dt_physics <= 1e-5
    assert sc.params.x0 == (1e-4, 0.0, 0.0, 0.5e-3)
    assert sc.controller.q1 == (64000.0, 4800.0, 120.0) and sc.controller.q2 == (40.0,)
    assert sc.observer.order == 2 and sc.observer.poles == (-40.0, -160.0)
    twin = mjdob.get_scenario("amb-paper-nodob")
    assert twin.controller.use_estimate == "none" and "paper" in twin.tags


def test_estimate_shrinks_the_rotor_motion_at_least_five_times(paper_runs):
    """Paper: 'the addition of disturbance observer ... improves the performance ...
    significantly'. Peak |x1| over the last second >= 5x smaller; no touchdown with it."""
    with_dob, without = paper_runs["amb-paper"], paper_runs["amb-paper-nodob"]
    assert with_dob.ok and without.ok
    assert len(with_dob.t) == len(without.t) == 20001
    ratio = peak_last_second(without) / peak_last_second(with_dob)
    assert ratio >= 5.0
    # measured (README): 8.8 um with, 141 um without (16x); bounds: measured + 30 %, and
    # the ratio at least 12x
    assert peak_last_second(with_dob) < 1.3 * 8.8e-6
    assert ratio >= 12.0
    assert touchdown_summary(with_dob)["count"] == 0


def test_without_estimate_the_motion_is_the_sampled_data_prediction(paper_runs):
    """Without the estimate, continuous (25)-(26) leave y1''' + q12 y1'' + q11 y1' + q10 y1
    = (w' + q12 w) / m: amplitude |jw + q12| / (m |(jw + 40)^3|) W = 131 um. At the 1e-4 s
    controller period the held u1 does not cancel the change of th3 x1 x4 over the period,
    which adds th1 th3 x4^2 (T/2) x2 to y1''': q11 is effectively 4800 - 560, and the
    amplitude 141 um. Either is inside the 0.2 mm clearance: no touchdown expected."""
    om, T = 4 * np.pi, 1e-4
    p = mjdob.get_scenario("amb-paper-nodob").params
    s = 1j * om
    continuous = abs((s + 120) / (2.5 * (s + 40) ** 3)) * 0.2
    q11 = 4800 - p.theta1 * p.theta3 * 1e-3**2 * T / 2
    sampled = abs((s + 120) / (2.5 * (s**3 + 120 * s**2 + q11 * s + 64000))) * 0.2
    assert continuous == pytest.approx(131e-6, rel=0.01)
    peak = peak_last_second(paper_runs["amb-paper-nodob"])
    assert peak == pytest.approx(sampled, rel=0.01)
    assert touchdown_summary(paper_runs["amb-paper-nodob"])["count"] == 0

def test_fig2_report_writes_a_png(paper_runs, tmp_path):
    rep = {r.name: r for r in reports()}["fig2-amb"]
    assert rep.scenarios == ("amb-paper", "amb-paper-nodob")
    paths = rep.make(paper_runs, tmp_path)
    assert len(paths) == 1 and paths[0].suffix == ".png"
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and paths[0].stat().st_size > 20000


def run_loaded(mismatch: str, use_estimate: str = "continuous", horizon: float = 0.8):
    sc = mjdob.apply_overrides(mjdob.get_scenario("amb-paper"), [
        f"horizon={horizon}", f"mismatch={mismatch}", f"disturbances=[{SINE}, {STEP}]",
        f'controller.use_estimate="{use_estimate}"'])
    return mjdob.run(sc)


# m +-20 % (the true theta1 = kf / (mu0 m A) then follows the true mass) and theta1 +-20 %
# alone (through the force constant kf, mass right), unknown to observer and controller
@pytest.mark.parametrize("mismatch", ["{m=0.2}", "{m=-0.2}", "{kf=0.2}", "{kf=-0.2}"])
def test_robust_to_parameter_errors_and_a_2N_step_load(mismatch):
    """Measured over the 4 cases: peak |x1| 105-170 um, |x1| after 0.6 s 7.3-10.8 um with
    the estimate; the no-estimate twin touches down (3 times) and sits on the 200-um
    bearing. Bounds: 200 um (the clearance) and 14 um (the worst + 30 %)."""
    res = run_loaded(mismatch)
    assert res.ok
    assert touchdown_summary(res)["count"] == 0
    assert np.max(np.abs(res.x[:, 0])) < 2e-4
    # the k = 2 observer absorbs the step and the model error: back near x1 = 0 (the
    # static 2 N displacement without it would be 1.5 mm)
    late = np.max(np.abs(res.x[res.t > 0.6, 0]))
    assert late < 1.4e-5
    twin = run_loaded(mismatch, use_estimate="none")
    assert twin.ok and touchdown_summary(twin)["count"] >= 1
    assert np.max(np.abs(twin.x[twin.t > 0.6, 0])) > 10 * late


@pytest.mark.slow
@pytest.mark.parametrize("dm, dth", [(0.2, 0.2), (0.2, -0.2), (-0.2, 0.2),
                                     pytest.param(-0.2, -0.2, marks=pytest.mark.xfail(
                                         strict=True, reason="measured: peak 200.1 um, one "
                                         "0.4 ms touchdown (force constant 36 % low)"))])
def test_combined_mass_and_theta1_errors(dm, dth):
    """Both wrong at once: theta1 off by dth *as the controller sees it*, so the true force
    constant is off by (1 + dth)(1 + dm) - 1 (the true theta1 also carries the mass)."""
    kf = (1 + dth) * (1 + dm) - 1
    res = run_loaded(f"{{m={dm}, kf={kf}}}", horizon=1.0)
    assert res.ok and touchdown_summary(res)["count"] == 0
