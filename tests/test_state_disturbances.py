"""Scheduled and state-dependent disturbances against closed forms: the AMB spin run-up
(phase = integral of the ramped speed, frequency sweeping), the HVAC daily occupancy and
solar schedule, the U-CAT water-current field (its force at known positions and
velocities, the terminal drift velocity it gives an unpowered hull); the loop records d as
applied; kernels and run_batch agree with the loop; the estimate's effect in closed loop;
bad terms get one line."""
import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

import mjdob
from mjdob.batch import run_batch
from mjdob.disturbances import DisturbanceSignals, term_from_dict
from mjdob.errors import ConfigError
from mjdob.kernels.select import module_for
from mjdob.plants.base import Channel, Signals
from mjdob.sim import build, run

HOUR = 3600.0


def scenario(name, **changes):
    d = mjdob.get_scenario(name).to_dict()
    d.update({"record_period": 0.0, **changes})
    return mjdob.from_spec(d)


def signals(term, channels, dt, horizon):
    built = [term_from_dict(term, "disturbances[0]")]
    return DisturbanceSignals(built, channels, horizon, dt, np.random.default_rng(0))


def close(a, b, what):
    """Kernel against loop: 1e-9 relative; absolute 1e-10 of the array's scale (where the
    HVAC input leaves its lower limit, u = 4e-6 kg/s is a difference of terms 1e4 times
    larger, which the two engines sum in their own order)."""
    scale = max(np.max(np.abs(b)), 1e-300)
    assert np.allclose(a, b, rtol=1e-9, atol=1e-10 * scale), what


# ---- AMB spin run-up -----------------------------------------------------------------
FX = (Channel("force", Signals(("Fx",), ("N",))),)
ME = 0.2 / (2 * math.pi * 2.0) ** 2          # kg m: the paper's 0.2 N at 2 Hz
RUNUP = {"kind": "runup", "channel": "force", "mass": 0.03, "radius": ME / 0.03,
         "omega0": 2 * math.pi * 0.5, "omega1": 2 * math.pi * 4.0, "start": 0.2,
         "duration": 1.5}


def omega_of(t, w0=RUNUP["omega0"], w1=RUNUP["omega1"], s=RUNUP["start"],
             D=RUNUP["duration"]):
    return np.where(t < s, w0, np.where(t < s + D, w0 + (w1 - w0) * (t - s) / D, w1))


def test_runup_phase_is_the_integral_of_the_ramped_speed():
    dt = 1e-4
    sig = signals(RUNUP, FX, dt, 3.0)
    t = np.arange(30001) * dt                   # contains start and start + duration
    phi = cumulative_trapezoid(omega_of(t), t, initial=0.0)   # exact for piecewise linear
    term = sig._det[0][1]
    v = sig.block(0, len(t))[:, 0]
    om = omega_of(t)
    alpha = np.where((t >= 0.2) & (t < 1.7), (RUNUP["omega1"] - RUNUP["omega0"]) / 1.5, 0.0)
    want = ME * (om ** 2 * np.sin(phi) - alpha * np.cos(phi))
    # (the quadrature sums 30000 steps: its rounding, ~1e-11 relative, is the tolerance)
    np.testing.assert_allclose(v, want, rtol=0, atol=1e-10 * np.max(np.abs(want)))
    # before the run-up: the paper's kind of sine at omega0; after: at omega1, amplitude
    # m_u e omega1^2 (its frequency swept from 0.5 to 4 Hz)
    assert np.max(np.abs(v[t >= 1.7])) == pytest.approx(ME * RUNUP["omega1"] ** 2, rel=1e-4)
    assert np.max(np.abs(v[t < 0.2])) <= ME * RUNUP["omega0"] ** 2 + 1e-15
    # local frequency from zero crossings of the late part: omega1 / 2 pi
    late = t >= 1.8
    cross = t[late][np.flatnonzero(np.diff(np.signbit(v[late]).astype(int)) != 0)]
    assert 0.5 / np.mean(np.diff(cross)) == pytest.approx(4.0, rel=1e-3)
    # the analytic derivative against a central difference (away from the ramp's kinks)
    d = sig.derivative_block(t)[:, 0]
    fd = (v[2:] - v[:-2]) / (2 * dt)
    smooth = (np.abs(t[1:-1] - 0.2) > 2 * dt) & (np.abs(t[1:-1] - 1.7) > 2 * dt)
    np.testing.assert_allclose(d[1:-1][smooth], fd[smooth], rtol=0,
                               atol=1e-5 * np.max(np.abs(d)))


def test_a_runup_from_rest_matches_the_amb_unbalance_force_once_at_speed():
    """Spun up from 0 to 2 Hz, the term's force is the amb-unbalance scenario's
    m_u e Omega^2 sin(Omega t + c) after the ramp, with the phase c the ramp left."""
    term = dict(RUNUP, omega0=0.0, omega1=4 * math.pi, start=0.0, duration=1.0)
    sig = signals(term, FX, 1e-3, 3.0)
    t = np.arange(1000, 3000) * 1e-3
    v = sig.block(1000, 2000)[:, 0]
    c = -4 * math.pi * 0.5       # phi = Omega (t - D / 2) after a ramp from rest
    np.testing.assert_allclose(v, 0.2 * np.sin(4 * math.pi * t + c), atol=1e-12)


def phase_of(t, w0, w1, s, D):
    """phi = integral of omega: the closed form checked against quadrature above."""
    tau, after = np.clip(t - s, 0.0, D), np.maximum(t - s - D, 0.0)
    return w0 * t + (w1 - w0) * (tau ** 2 / (2 * D) + after)


def test_runup_in_the_amb_loop_kernel_and_batch():
    term = dict(RUNUP, start=0.01, duration=0.03, omega1=2 * math.pi * 40.0)
    sc = scenario("amb-paper", horizon=0.05, disturbances=[term])
    loop = run(sc, engine="numpy")
    t = loop.t
    w0, w1 = term["omega0"], term["omega1"]
    om = omega_of(t, w0, w1, 0.01, 0.03)
    al = np.where((t >= 0.01) & (t < 0.04), (w1 - w0) / 0.03, 0.0)
    phi = phase_of(t, w0, w1, 0.01, 0.03)
    np.testing.assert_allclose(loop.d[:, 0], ME * (om ** 2 * np.sin(phi) - al * np.cos(phi)),
                               rtol=0, atol=1e-9 * ME * w1 ** 2)
    np.testing.assert_allclose(loop.d_dot[:, 0],
                               ME * (3 * al * om * np.sin(phi) + om ** 3 * np.cos(phi)),
                               rtol=0, atol=1e-9 * ME * w1 ** 3)
    parts = build(sc)
    assert module_for("amb").supports(parts, sc)     # a time-only term: the kernel has it
    parts.plant.close()
    kernel = run(sc)
    (batch,) = run_batch([sc])
    for k in ("x", "u", "w_hat", "d", "d_dot"):
        close(kernel.arrays[k], loop.arrays[k], k)
        assert np.array_equal(batch.arrays[k], kernel.arrays[k]), k


def test_the_estimate_holds_the_rotor_through_a_runup():
    """amb-paper with a spin run-up 0 -> 4 Hz (0.2 N at 2 Hz, 0.8 N at 4 Hz) instead of the
    sine: with the BDO's estimate the rotor stays off the touchdown bearings and its RMS
    x1 after 0.5 s is below 0.4 times the run without (measured 3.6e-5 vs 1.27e-4 m;
    0 vs 15 touchdowns)."""
    out = {}
    for use in ("continuous", "none"):
        sc = scenario("amb-paper", disturbances=[dict(RUNUP, omega0=0.0)])
        res = run(mjdob.apply_overrides(sc, [f"controller.use_estimate={use}"]))
        late = res.t >= 0.5
        out[use] = (np.sqrt(np.mean(res.x[late, 0] ** 2)), res.column("extra", "touchdowns")[-1])
    assert out["continuous"][0] < 0.4 * out["none"][0]
    assert out["continuous"][1] == 0 < out["none"][1]


# ---- HVAC daily schedule ----------------------------------------------------------------
W = (Channel("w", Signals(("w",), ("K/s",))),)
DAILY = {"kind": "daily", "channel": "w", "occupancy": 0.014, "occupied_from": 8.0,
         "occupied_to": 18.0, "solar": 0.015, "sunrise": 6.0, "sunset": 20.0, "clock": 6.0}


def daily_at(hour, occ=0.014, a=8.0, b=18.0, sol=0.015, rise=6.0, set_=20.0):
    on = (a <= hour < b) if a <= b else (hour >= a or hour < b)
    sun = math.sin(math.pi * (hour - rise) / (set_ - rise)) if rise <= hour <= set_ else 0.0
    return occ * on + sol * sun


@pytest.mark.parametrize("hour", [0.0, 5.5, 6.0, 7.0, 7.999, 8.0, 12.0, 13.0, 17.999, 18.0,
                                  19.5, 20.0, 23.0])
def test_daily_schedule_values_at_known_hours(hour):
    sig = signals(DAILY, W, 0.4, 3 * 24 * HOUR)
    for day in (0, 1, 2):                         # clock 6 h: hour h is at t = (h - 6) h
        t = ((hour - 6.0) % 24 + 24 * day) * HOUR
        n = int(round(t / 0.4))                   # the physics step nearest to it
        h = (6.0 + n * 0.4 / HOUR) % 24
        assert abs(h - hour) < 1e-4
        assert sig.block(n, 1)[0, 0] == pytest.approx(daily_at(h), abs=1e-12)
    assert daily_at(13.0) == pytest.approx(0.014 + 0.015)    # solar peak at solar noon


def test_daily_overnight_occupancy_and_the_derivative():
    night = dict(DAILY, occupied_from=22.0, occupied_to=6.0, solar=0.0, clock=0.0)
    sig = signals(night, W, 60.0, 24 * HOUR)
    for hour, want in ((23.0, 0.014), (2.0, 0.014), (6.0, 0.0), (12.0, 0.0), (22.0, 0.014)):
        assert sig.block(int(hour * 60), 1)[0, 0] == pytest.approx(want, abs=1e-15)
    sig = signals(DAILY, W, 1.0, 24 * HOUR)
    t = np.arange(0, 24 * HOUR, 1.0)
    v = sig.block(0, len(t))[:, 0]
    d = sig.derivative_block(t)[:, 0]
    fd = (v[2:] - v[:-2]) / 2.0
    hour = (6.0 + t[1:-1] / HOUR) % 24
    smooth = np.min(np.abs(hour[:, None] - np.array([6.0, 8.0, 18.0, 20.0])), axis=1) > 0.01
    np.testing.assert_allclose(d[1:-1][smooth], fd[smooth], atol=1e-9)
    assert np.max(np.abs(d)) == pytest.approx(0.015 * math.pi / (14 * HOUR), rel=1e-6)


def test_daily_schedule_in_the_hvac_kernel_and_the_estimates_effect():
    """hvac-paper with the daily gains instead of its load: the kernel agrees with the
    loop, and over the last 8 h max |x2 - ref| with the load estimate is below 0.2 times
    the run without (measured values in docs/DRIFT.md)."""
    # one hour across the occupancy's start at 8:00, at a 1-s period
    sc = scenario("hvac-paper", horizon=HOUR, dt_control=1.0, dt_physics=1.0,
                  disturbances=[dict(DAILY, clock=7.5)])
    loop, kernel = run(sc, engine="numpy"), run(sc)
    for k in ("x", "u", "w_hat", "d", "d_dot"):
        close(kernel.arrays[k], loop.arrays[k], k)
    hours = (7.5 + loop.t / HOUR) % 24
    np.testing.assert_allclose(loop.d[:, 0], [daily_at(h) for h in hours], atol=1e-12)
    assert loop.d[0, 0] < 0.014 < loop.d[-1, 0]
    errs = {}
    for use in ("continuous", "none"):
        s = scenario("hvac-paper", disturbances=[DAILY], record_period=10.0)
        res = run(mjdob.apply_overrides(s, [f"controller.use_estimate={use}"]))
        last = res.t >= res.t[-1] - 8 * HOUR
        errs[use] = np.max(np.abs(res.z[last, 0] - res.y_ref[last, 0]))
    assert errs["continuous"] < 0.2 * errs["none"]


# ---- U-CAT water current ----------------------------------------------------------------
CURRENT = {"kind": "current", "channel": "wrench", "speed": 0.1, "direction": 0.0,
           "center": [0.0, 0.0], "width": 1.5}


def ucat_at_rest(**changes):
    return scenario("ucat-paper", horizon=1.0, **{"params": {"x0": [0.0] * 6}, **changes})


def test_current_velocity_field_at_known_positions():
    jet = term_from_dict(dict(CURRENT, direction=math.pi / 6, center=[1.0, -1.0]), "d")
    e, n = np.array([math.cos(math.pi / 6), math.sin(math.pi / 6)]), \
        np.array([-math.sin(math.pi / 6), math.cos(math.pi / 6)])
    for along, across, factor in ((0.0, 0.0, 1.0), (5.0, 0.0, 1.0), (-3.0, 1.5, math.exp(-1)),
                                  (2.0, -3.0, math.exp(-4))):
        p = np.array([1.0, -1.0]) + along * e + across * n
        np.testing.assert_allclose(jet.velocity(*p), 0.1 * factor * e, atol=1e-15)
    uniform = term_from_dict({k: v for k, v in CURRENT.items() if k != "width"}, "d")
    assert uniform.velocity(40.0, -70.0) == (0.1, 0.0)


@pytest.mark.parametrize("psi, want", [
    (0.0, (56.0 * 0.01, 0.0)),               # surge into the current: Xuu vc^2
    (math.pi / 2, (551.0 * 0.01, 0.0)),      # broadside: Yvv vc^2
    (math.pi / 4, None),
])
def test_current_force_on_a_hull_at_rest(psi, want):
    sc = ucat_at_rest(disturbances=[dict(CURRENT, width=None)],
                      params={"x0": [2.0, 0.0, 3.0, 0.0, psi, 0.0]})
    parts = build(sc)
    row = np.zeros(3)
    parts.live.before_step(parts.plant, 0, row)
    if want is None:   # 45 deg: relative flow (-vc, +vc) / sqrt 2 in the body frame
        f1, f2 = 56.0 * 0.005, -551.0 * 0.005
        c = s = math.sqrt(0.5)
        want = (c * f1 - s * f2, s * f1 + c * f2)
    np.testing.assert_allclose(row, [*want, 0.0], rtol=1e-12, atol=1e-15)
    parts.plant.close()


def test_a_hull_moving_with_the_water_feels_no_drag():
    """Moving at the current's own velocity the relative flow is zero: the term's force is
    exactly the plant's damping at that velocity (so the two cancel)."""
    sc = ucat_at_rest(disturbances=[dict(CURRENT, width=None, direction=0.3)],
                      params={"x0": [0.0, 0.1 * math.cos(-0.5), 0.0, 0.1 * math.sin(-0.5),
                                     0.8, 0.0]})
    parts = build(sc)
    row = np.zeros(3)
    parts.live.before_step(parts.plant, 0, row)
    uu, vv = 0.1 * math.cos(-0.5), 0.1 * math.sin(-0.5)    # body frame, psi = 0.8
    fb = np.array([56.0 * uu * abs(uu), 551.0 * vv * abs(vv)])
    c, s = math.cos(0.8), math.sin(0.8)
    np.testing.assert_allclose(row[:2], [c * fb[0] - s * fb[1], s * fb[0] + c * fb[1]],
                               rtol=1e-12)
    parts.plant.close()


def test_an_unpowered_hull_drifts_up_to_the_current_speed():
    """No thrust, uniform current vc along x: m11 u' = -Xuu (u - vc)|u - vc|, so
    vc - u(t) = 1 / (1/vc + Xuu t / m11) (eq. (28) with the relative-flow drag)."""
    sc = ucat_at_rest(disturbances=[dict(CURRENT, width=None)])
    parts = build(sc)
    plant, dist, live = parts.plant, parts.disturbances, parts.live
    plant.reset()
    dt, n_steps = sc.dt_physics, 5000
    for n in range(n_steps):
        row = dist.block(n, 1)[0]
        live.before_step(plant, n, row)
        plant.step(np.zeros(3), dist.split(row))
    t = n_steps * dt
    want = 0.1 - 1.0 / (1.0 / 0.1 + 56.0 * t / 59.0)
    x = plant.state()
    assert x[1] == pytest.approx(want, rel=1e-3)
    assert abs(x[3]) < 1e-12 and abs(x[5]) < 1e-12
    parts.plant.close()


def test_current_in_the_loop_is_recorded_as_applied():
    sc = scenario("ucat-paper", horizon=1.0, disturbances=[
        {"kind": "constant", "channel": "wrench", "value": [1.0, -1.0, 0.03]}, CURRENT])
    res = run(sc)
    assert res.ok
    X, uu, Y, vv, psi = res.x[:, 0], res.x[:, 1], res.x[:, 2], res.x[:, 3], res.x[:, 4]
    vc = 0.1 * np.exp(-(Y / 1.5) ** 2)
    c, s = np.cos(psi), np.sin(psi)
    ur, vr = uu - c * vc, vv + s * vc
    f1 = 56.0 * (uu * np.abs(uu) - ur * np.abs(ur))
    f2 = 551.0 * (vv * np.abs(vv) - vr * np.abs(vr))
    want = np.stack([1.0 + c * f1 - s * f2, -1.0 + s * f1 + c * f2, np.full_like(X, 0.03)], 1)
    np.testing.assert_allclose(res.d, want, rtol=1e-12, atol=1e-12)
    assert np.all(np.isnan(res.d_dot))            # unknown at the tick: NaN, documented
    # w is the truth as the plant sees it: the body-frame force over the true masses
    np.testing.assert_allclose(res.w[:, 0], (c * res.d[:, 0] + s * res.d[:, 1]) / 59.0,
                               rtol=1e-12)
    assert np.max(np.abs(want[:, :2] - [1.0, -1.0])) > 0.1   # the current is felt


def test_current_runs_deterministically_and_run_batch_agrees():
    sc = scenario("ucat-paper", horizon=0.5,
                  disturbances=[*mjdob.get_scenario("ucat-paper").to_dict()["disturbances"],
                                CURRENT])
    parts = build(sc)
    assert module_for("ucat").supports(parts, sc)     # the kernel adds the current itself
    parts.plant.close()
    a, b = run(sc), run(sc)
    (c,) = run_batch([sc])
    for k, v in a.arrays.items():
        assert np.array_equal(v, b.arrays[k], equal_nan=True), k
        assert np.array_equal(v, c.arrays[k], equal_nan=True), k


def test_the_estimate_compensates_a_current_jet():
    """ucat-paper crossing a 0.1 m/s jet (Gaussian half width 1.5 m along y = 0): RMS
    position error after 10 s with the BDO's estimate below 0.3 times the run without
    (measured over 60 s: 0.014 m vs 0.091 m)."""
    errs = {}
    for use in ("continuous", "none"):
        sc = scenario("ucat-paper", horizon=30.0,
                      disturbances=[*mjdob.get_scenario("ucat-paper").to_dict()["disturbances"],
                                    CURRENT])
        res = run(mjdob.apply_overrides(sc, [f"controller.use_estimate={use}"]))
        late = res.t >= 10.0
        e = res.z[late, :2] - res.y_ref[late, :2]
        errs[use] = np.sqrt(np.mean(np.sum(e ** 2, axis=1)))
    assert errs["continuous"] < 0.3 * errs["none"]


# ---- refusals ---------------------------------------------------------------------------
@pytest.mark.parametrize("name, term, message", [
    ("hvac-paper", dict(CURRENT, channel="w"), "disturbances[0].kind: a water current needs a plant that moves in water"),
    ("amb-paper", dict(CURRENT, channel="force"), "the AMBPlant has none"),
    ("ucat-paper", dict(CURRENT, speed=-0.1), "disturbances[0].speed: must be >= 0 m/s"),
    ("ucat-paper", dict(CURRENT, width=0.0), "disturbances[0].width: must be > 0 m"),
    ("amb-paper", dict(RUNUP, omega1=2 * math.pi * 6e4), "disturbances[0].omega1: 60000 Hz of spin is at or above"),
    ("amb-paper", dict(RUNUP, duration=0.0), "disturbances[0].duration: must be > 0 s"),
    ("amb-paper", dict(RUNUP, mass=-1.0), "disturbances[0].mass: must be >= 0"),
    ("hvac-paper", dict(DAILY, sunrise=21.0), "disturbances[0].sunset: must be after sunrise"),
    ("hvac-paper", dict(DAILY, clock=25.0), "disturbances[0].clock: expected an hour of the day in 0..24"),
    ("hvac-paper", dict(DAILY, occupancy=[1.0, 2.0]), "disturbances[0].occupancy: expected 1 value"),
])
def test_bad_terms_get_one_line(name, term, message):
    with pytest.raises(ConfigError) as err:
        sc = scenario(name, horizon=10 * mjdob.get_scenario(name).dt_control,
                      disturbances=[term])
        run(sc)
    assert message in str(err.value) and "\n" not in str(err.value)
