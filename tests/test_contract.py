"""The plant-kind contract, checked the same way for every registered plant kind (dm_control
``suite_test`` style: no literals per plant).

For one scenario per plant kind: the truth (``kind.plant(true_params, dt)``) and the belief
(``kind.nominal(params)``, built from the parameter dataclass alone) agree on their
signals, and every array the loop exchanges with them has the shape their signals say.
"""
import numpy as np
import pytest

import mjdob
from mjdob.registry import PLANTS
from mjdob.scenario import Scenario
from mjdob.scenarios import names

ONE_PER_PLANT = {mjdob.get_scenario(n).plant: n for n in names()}


def shortened(name):
    sc = mjdob.get_scenario(name)
    return mjdob.apply_overrides(sc, [f"horizon={min(sc.horizon, 10 * sc.dt_control)}"])


@pytest.fixture(params=sorted(ONE_PER_PLANT.values()))
def built(request):
    """(kind, scenario, plant, nominal) of one scenario; the plant is closed afterwards."""
    sc = shortened(request.param)
    kind = sc.kind
    plant = kind.plant(sc.true_params(), sc.dt_physics)
    try:
        yield kind, sc, plant, kind.nominal(sc.params)
    finally:
        plant.close()


def test_every_package_plant_kind_has_a_scenario():
    # kinds registered by tests (e.g. the toy plant) need none
    ours = {k for k, v in PLANTS.items() if v.plant.__module__.startswith("mjdob.")}
    assert ours <= set(ONE_PER_PLANT)


def test_truth_and_belief_agree_on_state_and_input_signals(built):
    _, _, plant, nominal = built
    assert plant.state_signals == nominal.state
    assert plant.input_signals == nominal.inputs


def test_plant_arrays_have_the_shapes_of_their_signals(built):
    _, _, plant, nominal = built
    n, m = len(nominal.state), len(nominal.inputs)
    assert plant.state().shape == (n,)
    assert plant.measure().shape == (len(plant.output_signals),)
    assert plant.controlled().shape == (len(plant.controlled_signals),)
    assert plant.input_low.shape == plant.input_high.shape == (m,)
    assert np.all(plant.input_low <= plant.input_high)
    if plant.state_bound is not None:
        assert plant.state_bound.shape == (n,) and np.all(plant.state_bound > 0)
    assert len(plant.extras()) == len(plant.extra_signals())


def test_nominal_model_shapes_and_finite_dynamics_at_the_initial_state(built):
    _, _, plant, nominal = built
    n, m, rho = len(nominal.state), len(nominal.inputs), len(nominal.disturbance)
    assert nominal.g2 is None or np.shape(nominal.g2) == (n, rho)
    dx = np.asarray(nominal.dynamics(plant.state(), np.zeros(m), np.zeros(rho)))
    assert dx.shape == (n,) and np.all(np.isfinite(dx))


def _zero_disturbance(plant):
    return {ch.name: np.zeros(len(ch.signals)) for ch in plant.channels}


def test_each_channel_is_consumed_whole_by_nominal_disturbance(built):
    """Channel lengths match what ``nominal_disturbance`` reads: the declared values give
    the nominal model's ``w`` and every one of them reaches it."""
    _, _, plant, nominal = built
    rho = len(nominal.disturbance)
    base = np.asarray(plant.nominal_disturbance(_zero_disturbance(plant)), float)
    assert base.shape == (rho,) and np.all(np.isfinite(base))
    for ch in plant.channels:
        for i, label in enumerate(ch.signals.labels):
            d = _zero_disturbance(plant)
            d[ch.name][i] = 1.0
            moved = np.asarray(plant.nominal_disturbance(d), float)
            assert not np.allclose(moved, base), f"{ch.name}.{label} does not reach w"


def test_plant_steps_and_resets(built):
    _, _, plant, nominal = built
    plant.reset()
    x0 = plant.state()
    plant.step(np.zeros(len(nominal.inputs)), _zero_disturbance(plant))
    assert plant.time == pytest.approx(plant.dt)
    assert np.all(np.isfinite(plant.state()))
    plant.reset()
    assert plant.time == 0.0 and np.array_equal(plant.state(), x0)


def test_nominal_model_is_built_from_the_params_dataclass_alone(built):
    kind, sc, _, nominal = built
    assert isinstance(sc.params, kind.params) and not isinstance(sc.params, Scenario)
    fresh = kind.nominal(kind.params())        # defaults: nothing but a params dataclass
    assert fresh.state == nominal.state and fresh.disturbance == nominal.disturbance
    reached = [v for v in vars(nominal).values() if isinstance(v, Scenario)]
    assert not reached
