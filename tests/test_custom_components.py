"""Components registered from a user's own script: scripts/custom_observer.py's high-gain
ESO against ucat-paper, and a controller registered for a plant kind."""
import importlib.util
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import mjdob
from mjdob import metrics
from mjdob.controllers.base import Controller
from mjdob.registry import OBSERVERS, plant_kind
from mjdob.signals import ControlOutput

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "custom_observer.py"
HORIZON = 20.0   # s: the approach (10 s) and 10 s on the circle


@pytest.fixture(scope="module")
def script():
    """The script imported by path (it registers its observer); unregistered afterwards."""
    spec = importlib.util.spec_from_file_location("custom_observer_script", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    yield mod
    OBSERVERS.pop(mod.NAME, None)


@pytest.fixture(scope="module")
def results(script):
    return script.runs(horizon=HORIZON)


def test_the_custom_observer_ran_and_was_recorded(script, results):
    res = results["custom"]
    assert res.ok, res.failure
    assert res.spec["observer"]["type"] == script.NAME
    assert res.signals["w_hat"].labels == tuple(f"{w}_hat" for w in res.signals["w"].labels)
    assert np.all(np.isfinite(res.w_hat)) and np.any(res.w_hat != 0)
    # its own state estimate is recorded too, and follows the measured state closely
    assert res.signals["x_hat"] == res.signals["x"]
    span = np.ptp(res.x, axis=0)
    settled = res.t >= 1.0
    assert np.all(np.max(np.abs(res.x_hat - res.x)[settled], axis=0) < 0.02 * span)


def test_the_custom_estimate_explains_most_of_the_disturbance(script, results):
    res = results["custom"]
    late = res.t >= script.SETTLED
    rms_w = np.sqrt(np.mean(res.w[late] ** 2, axis=0))
    assert np.all(metrics.rms_estimation_error(res, t_from=script.SETTLED) < 0.5 * rms_w)


def test_the_custom_estimate_reduces_the_tracking_error(script, results):
    """It recovers at least half of what the package's own BDO gains over no estimate."""
    err = {k: script.position_error(r) for k, r in results.items()}
    assert err["package"] < err["no estimate"]
    assert err["custom"] < err["no estimate"] - 0.5 * (err["no estimate"] - err["package"])


def test_the_script_prints_one_comparison_line(script, capsys):
    script.main(["--horizon", "11"])
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].count(" mm") == 3 and script.NAME in out[0]


def test_register_observer_refuses_a_taken_name_and_a_non_component(script):
    comp = OBSERVERS[script.NAME]
    with pytest.raises(mjdob.ConfigError, match="already registered"):
        mjdob.register_observer("bdo", comp)
    with pytest.raises(mjdob.ConfigError, match="expected a mjdob.Component"):
        mjdob.register_observer("other", comp.build)


# ---- a controller from a user's script ----------------------------------------------------
@dataclass(frozen=True)
class HoldParams:
    """A constant input (kg/s) for the HVAC plant: an open-loop baseline."""

    u: float = 0.5


class Hold(Controller):
    """Built as ``build(params, nominal, reference)``, like every controller."""

    def __init__(self, params, nominal, reference):
        self.u = np.full(len(nominal.inputs), params.u)

    def reset(self, t, y, est):
        pass

    def step(self, t, y, est):
        return ControlOutput(self.u)


@pytest.fixture
def hvac_controllers(monkeypatch):
    kind = plant_kind("hvac")
    monkeypatch.setattr(kind, "controllers", dict(kind.controllers))  # restored afterwards
    return kind.controllers


def test_register_controller_runs_a_users_controller(hvac_controllers):
    mjdob.register_controller("hvac", "hold", mjdob.Component(HoldParams, Hold, "constant u"))
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"),
                               ["horizon=600", "controller={type = 'hold', u = 0.25}",
                                "observer.type=none"])
    assert sc.controller_type == "hold"
    res = mjdob.run(sc)
    assert res.ok and np.all(res.u == 0.25)
    assert mjdob.from_spec(res.spec).controller == HoldParams(0.25)   # round trip


def test_register_controller_refuses_a_shared_parameter_type(hvac_controllers):
    taken = hvac_controllers["flatness"]
    with pytest.raises(mjdob.ConfigError, match="already used by 'flatness'"):
        mjdob.register_controller("hvac", "copy", mjdob.Component(taken.params, taken.build))


def test_the_custom_observer_runs_in_the_compiled_loop_as_in_the_generic_one(script):
    """Its start / step functions, called through C pointers by U-CAT's kernel
    (kernels/user), give the generic loop's run within the derived tolerance (bit for bit
    here): the same functions, the same nominal drift at the same three points."""
    import sys
    sys.path.insert(0, str(Path(__file__).parent))
    from equivalence import assert_same_run
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), [
        "horizon=4", f"observer.type={script.NAME}", f"observer.poles=[{script.POLE}]",
        "observer.order=1", "mismatch.a22=0.2"])
    got = mjdob.run(sc)
    ref = mjdob.run(sc, engine="numpy")
    assert got.engine == "kernel" and ref.engine == "numpy"
    assert_same_run(got, ref, sc, "compiled user observer",
                    runner=lambda s: mjdob.run(s, engine="numpy"))
    assert np.any(got.x_hat != 0) and np.any(got.w_hat != 0)
