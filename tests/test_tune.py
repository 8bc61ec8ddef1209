"""mjdob tune (mjdob/tune.py) against independent answers.

- The toy double integrator (tests/toy_plant.py) from x(0) = (1, 0) to 0 under a flatness
  controller with a double pole at -a: x1(t) = (1 + a t) e^(-a t), so IAE = 2 / a, and
  u = -a^2 e^(-a t) (1 - a t) peaks at |u(0)| = a^2. With the requirements IAE <= B1 and
  peak |u| <= B2 the spec ratio max(2 / (a B1), a^2 / B2) is smallest where both are
  equal: a* = (2 B2 / B1)^(1/3) (here 2). The tolerance, 2 %: the zero-order hold at
  dt = 0.01 s changes the sampled IAE by O(a dt / 2) = 1 % (a* moves by a third of it)
  and the search is stopped after 10 generations (its last step ~1 % of a).
- The certificate's eps against scipy's Beta quantile, for both designs.
- The training draws are the sweep's replicates (common random numbers, mjdob.sweep.expand);
  the validation draws share no seed and no drawn value with them.
- Tuning a true parameter, a mismatch or a disturbance is refused, word for word.
- A fixed seed gives the same history; a search stopped by Ctrl-C and resumed gives the
  same files as an unbroken one.
"""
import json
import math

import pytest
from scipy import stats
from toy_plant import toy_spec

import mjdob
from mjdob import tune
from mjdob.errors import ConfigError
from mjdob.scenario import save_toml

A_STAR = 2.0


@pytest.fixture(scope="module")
def toy_base(tmp_path_factory):
    path = tmp_path_factory.mktemp("toy") / "toy.toml"
    sc = mjdob.from_spec(toy_spec(
        controller={"type": "fl", "poles": [-1.0, -1.0], "use_estimate": "none"},
        observer={"type": "none"}, horizon=10.0, dt_control=0.01, dt_physics=0.01))
    save_toml(sc, path)
    return str(path)


def _spec(base, **tune_fields):
    t = {"train": 1, "validate": 3, "popsize": 6, "budget": 1 + 10 * 6,
         "vars": {"controller.bandwidth": {"low": 0.5, "high": 8.0, "log": True}}}
    t.update(tune_fields)
    return tune.spec_from_dict({
        "base": base,
        "requirement": [{"metric": "iae_tracking_error", "label": "x1", "bound": 2.0},
                        {"metric": "peak_input", "label": "u", "bound": A_STAR ** 3 / 1.0}],
        "tune": t})


@pytest.fixture(scope="module")
def toy_run(toy_base, tmp_path_factory):
    out = tmp_path_factory.mktemp("tuned")
    tune.run_tune(_spec(toy_base), out)
    return out


def test_toy_optimum_found_within_the_stated_tolerance(toy_run):
    cert = json.loads((toy_run / "certificate.json").read_text())
    a = cert["tuned"]["design"]["controller.bandwidth"]
    # B1 = 2, B2 = 8: a* = (2 * 8 / 2)^(1/3) = 2
    assert abs(a / A_STAR - 1) < 0.02, a
    assert cert["start"]["design"] == {"controller.bandwidth": 1.0}
    sc = mjdob.load_toml(toy_run / "tuned.toml")     # a scenario mjdob run takes
    assert sc.controller.poles == pytest.approx([-a, -a], rel=1e-12)


def test_certificate_eps_is_the_beta_quantile(toy_run):
    cert = json.loads((toy_run / "certificate.json").read_text())
    for side in ("tuned", "start"):
        c = cert[side]
        n, k, beta = c["n"], c["k"], c["beta"]
        want = 1.0 if k == n else stats.beta.ppf(1 - beta, k + 1, n - k)
        assert c["eps"] == pytest.approx(want, rel=1e-12)
    # the tuned design holds on every validation run (the start, a = 1, sits at IAE = B1)
    assert cert["tuned"]["k"] == 0 and cert["tuned"]["eps"] == pytest.approx(1 - 0.05 ** (1 / 3))


def _mismatch_spec(base="hvac-paper", n=40):
    return tune.spec_from_dict({
        "base": base, "set": {"noise": [0.05]},
        "random": {"mismatch.C2": {"dist": "uniform", "low": -0.2, "high": 0.2},
                   "mismatch.R": {"dist": "normal", "mean": 0.0, "std": 0.1}},
        "requirement": {"metric": "steady_max_tracking_error", "label": "x2", "bound": 0.5},
        "tune": {"train": n, "validate": n,
                 "vars": {"observer.bandwidth": {"low": 0.002, "high": 1.0, "log": True}}}})


def test_training_draws_are_the_sweeps_and_validation_draws_are_disjoint():
    from mjdob import sweep
    spec = _mismatch_spec()
    base = tune.base_scenario(spec)
    train = tune.draws(spec, base, 40, validation=False)
    valid = tune.draws(spec, base, 40, validation=True)
    plans = sweep.expand(sweep.spec_from_dict({**spec.sweep.to_dict(), "replicates": 40}))
    assert [(p.seed, dict(p.factors)) for p in plans] == train
    assert not {s for s, _ in train} & {s for s, _ in valid}
    drawn = {v for _, f in train for v in f.values()}
    assert not drawn & {v for _, f in valid for v in f.values()}
    # more training draws do not move the validation draws (the optimizer never sees them)
    assert tune.draws(spec, base, 40, True) == valid


@pytest.mark.parametrize("path,what", [
    ("params.C2", "a true parameter of the plant"),
    ("mismatch.C2", "a mismatch (the error of the engineer's model: the uncertainty set "
                    "the design must survive, stated in [random])"),
    ("disturbances.1.value", "a disturbance acting on the plant"),
    ("reference.end", "the reference's path (the task, not its speed)"),
    ("seed", "not a belief-side setting"),
])
def test_tuning_the_truth_is_refused_word_for_word(path, what):
    with pytest.raises(ConfigError) as err:
        tune.spec_from_dict({
            "base": "hvac-paper",
            "requirement": {"metric": "steady_max_tracking_error", "label": "x2", "bound": 0.5},
            "tune": {"vars": {path: {"low": 0.1, "high": 0.2}}}})
    assert str(err.value) == (
        f"tune.vars.{path}: refused: {what}; only belief-side settings may be tuned: "
        "observer.*, controller.*, observer.bandwidth / .spread, controller.bandwidth / "
        ".spread, reference.duration, reference.omega, reference.psi_duration")


def test_bad_tune_tables_name_the_field():
    base = {"base": "hvac-paper",
            "requirement": {"metric": "steady_max_tracking_error", "label": "x2", "bound": 0.5}}
    ok = {"observer.bandwidth": {"low": 0.002, "high": 1.0, "log": True}}
    cases = [({"vars": ok, "validate": 0},
              "tune.validate: expected a whole number in 1 .. 100000"),
             ({"vars": ok, "beta": 1.5}, "tune.beta: expected a number > 0 and < 1"),
             ({"vars": {"observer.bandwidth": {"low": 2, "high": 1}}},
              "tune.vars.observer.bandwidth: low must be < high"),
             ({"vars": {"controller.nope": {"low": 1, "high": 2}}},
              "tune.vars.controller.nope: no such field"),
             ({"vars": ok, "popsize": 1}, "tune.popsize: expected a whole number >= 2"),
             ({"vars": ok, "objective": "mean"},
              "tune.objective: expected one of cvar, soft, got 'mean'")]
    for table, words in cases:
        with pytest.raises(ConfigError, match="^" + words.replace(".", r"\.").replace("*", r"\*")):
            tune.spec_from_dict({**base, "tune": table})
    with pytest.raises(ConfigError, match="grid: not in a tune spec"):
        tune.spec_from_dict({**base, "grid": {"horizon": [1.0]}, "tune": {"vars": ok}})


def test_bandwidth_and_spread_are_the_poles():
    spec = tune.spec_from_dict({
        "base": "hvac-paper",
        "requirement": {"metric": "steady_max_tracking_error", "label": "x2", "bound": 0.5},
        "tune": {"vars": {"observer.bandwidth": {"low": 0.002, "high": 1.0, "log": True},
                          "observer.spread": {"low": 0.0, "high": 1.0}}}})
    base = tune.base_scenario(spec)
    start = tune.start_values(spec, base)      # the paper's -60, -70, -80 1/h
    assert start["observer.bandwidth"] == pytest.approx(60 / 3600, rel=1e-12)
    assert start["observer.spread"] == pytest.approx(1 / 6, rel=1e-12)
    sc = tune.design_scenario(spec, base, {"observer.bandwidth": 0.1, "observer.spread": 0.5})
    assert sc.observer.poles == pytest.approx([-0.1, -0.15, -0.2], rel=1e-12)


def _small(base):
    return _spec(base, popsize=4, budget=1 + 3 * 4, validate=2)


def _files(out):
    hist = json.loads((out / "tune.json").read_text())
    cert = json.loads((out / "certificate.json").read_text())
    for d in (hist, cert):
        d.pop("versions", None)
    cert["tuned"].pop("versions", None)
    return hist, cert, (out / "tuned.toml").read_text()


def test_fixed_seed_is_deterministic_and_resume_after_ctrl_c_is_identical(toy_base, tmp_path):
    spec = _small(toy_base)
    tune.run_tune(spec, tmp_path / "a")
    tune.run_tune(spec, tmp_path / "b")
    assert _files(tmp_path / "a") == _files(tmp_path / "b")

    def ctrl_c(text):       # Ctrl-C while generation 2 runs
        if text.startswith("tune: generation 2/3:") and "runs" in text:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        tune.run_tune(spec, tmp_path / "c", log=ctrl_c)
    stored = json.loads((tmp_path / "c" / "tune.json").read_text())["generations"]
    assert [g["generation"] for g in stored] == [0, 1]
    with pytest.raises(ConfigError, match="use --resume"):
        tune.run_tune(spec, tmp_path / "c")
    tune.run_tune(spec, tmp_path / "c", resume=True)
    assert _files(tmp_path / "c") == _files(tmp_path / "a")
    other = _spec(toy_base, popsize=4, budget=1 + 3 * 4, validate=2, seed=7)
    with pytest.raises(ConfigError, match="describes another tune spec"):
        tune.run_tune(other, tmp_path / "c", resume=True)


def test_cli_tune_writes_the_files_and_refuses_in_one_line(toy_base, tmp_path, capsys):
    from mjdob.cli import main
    spec = tmp_path / "t.toml"
    spec.write_text(f'base = "{toy_base}"\n[[requirement]]\nmetric = "peak_input"\n'
                    'label = "u"\nbound = 8.0\n[tune]\nvalidate = 2\ntrain = 1\npopsize = 2\n'
                    '[tune.vars]\n"params.gain" = { low = 0.5, high = 2.0 }\n')
    assert main(["tune", str(spec), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "tune.vars.params.gain: refused: a true parameter of the plant" in err
    assert len(err.strip().splitlines()) == 1
    spec.write_text(spec.read_text().replace('"params.gain"', '"controller.bandwidth"'))
    assert main(["tune", str(spec), "--out", str(tmp_path / "o"), "--budget", "5"]) == 0
    err = capsys.readouterr().err
    assert err.splitlines()[0].startswith("tune: toy: 1 variable(s) (controller.bandwidth)")
    assert all((tmp_path / "o" / f).exists()
               for f in ("tune.json", "certificate.json", "tuned.toml", "report.md"))
    assert not math.isnan(json.loads((tmp_path / "o" / "certificate.json").read_text())
                          ["tuned"]["eps"])


def test_soft_objective_is_the_share_of_failures_as_the_width_shrinks(toy_base):
    # rows with spec ratios 0.5, 0.99, 1.01, 3 and a run that did not finish
    spec = _spec(toy_base, objective="soft", width=1e-4)
    req = "iae_tracking_error.x1 [m s]"
    rows = [{"status": "ok", req: 2.0 * r, "peak_input.u [N]": 0.0} for r in (0.5, 0.99, 1.01, 3)]
    rows.append({"status": "failed"})
    assert [round(x, 12) for x in tune.ratios(spec, rows)] == [0.5, 0.99, 1.01, 3.0, math.inf]
    assert tune.objective(spec, rows) == pytest.approx(3 / 5, abs=1e-9)
    # at the bound the step is 1/2; a ratio e^width above it counts 1 / (1 + e^-1)
    assert tune.soft_step(1.0, 0.1) == 0.5
    assert tune.soft_step(math.exp(0.1), 0.1) == pytest.approx(1 / (1 + math.exp(-1)))
    assert tune.soft_step(0.0, 0.1) == 0.0
    cvar = _spec(toy_base, alpha=0.6)     # the worst 2 of 5 capped ratios: (10 + 3) / 2
    assert tune.objective(cvar, rows) == pytest.approx(6.5)


def test_a_candidate_that_is_no_valid_design_counts_as_failed_runs():
    # q10 above q12 q11 = 120 x 4800: s^3 + q12 s^2 + q11 s + q10 is not Hurwitz, a
    # ConfigError of the scenario; the search must go on with it counted as failing
    spec = tune.spec_from_dict({
        "base": "amb-paper",
        "requirement": {"metric": "touchdowns", "bound": 0},
        "tune": {"train": 2, "vars": {"controller.q1.0": {"low": 1e4, "high": 1e6}}}})
    runner = tune.Runner(spec)
    drawn = tune.draws(spec, runner.base, 2, validation=False)
    [rows] = runner.rows([{"controller.q1.0": 6e5}], drawn)
    assert [r["status"] for r in rows] == ["failed", "failed"]
    assert rows[0]["failure"].startswith("invalid design: controller.q1: ")
    assert "Hurwitz" in rows[0]["failure"] and runner.runs == 0
    assert tune.objective(spec, rows) == spec.tune.cap
    assert tune.failures(spec, rows) == 2


def test_the_shipped_tune_studies_load_and_start_at_the_paper_design():
    from pathlib import Path
    folder = Path(tune.__file__).parent / "suites" / "tune"
    names = sorted(p.stem for p in folder.glob("*.toml"))
    assert names == ["amb-20", "amb-50", "hvac-20", "hvac-50", "ucat-20", "ucat-50"]
    for name in names:
        spec = tune.load_spec(folder / f"{name}.toml")
        base = tune.base_scenario(spec)
        start = tune.start_values(spec, base)
        assert tune.generations(spec) >= 4
        # the starting point, encoded and decoded, is the paper's own setting (inside the box)
        for v in spec.tune.vars:
            assert v.decode(v.encode(start[v.path])) == pytest.approx(start[v.path], rel=1e-9)
        spread = {float(d["high"]) for d in spec.sweep.random.values()}
        assert spread == {0.2 if name.endswith("20") else 0.5}
