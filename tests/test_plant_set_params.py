"""Changing a plant's true parameters mid-run (drift's ``set_true_params``) against a plant
built with them: from the same state, the two step alike, and ``reset`` returns to the
built parameters (the plant then steps like a fresh one). Also U-CAT's ``position``, which
the water current reads, at a start off the diagonal."""
import dataclasses

import numpy as np
import pytest

from mjdob.plants.amb import AMBODEPlant, AMBParams, AMBPlant
from mjdob.plants.ucat import UCATParams, UCATPlant

DT = 1e-4
U = np.array([0.3, -0.2])


def states(plant, n=40):
    out = []
    for _ in range(n):
        plant.step(U, {"force": np.zeros(1)})
        out.append(plant.state().copy())
    return np.array(out)


@pytest.mark.parametrize("make, base, changes", [
    (AMBODEPlant, AMBParams(engine="ode"), {"N": 440.0, "mu0": 1.3e-6, "kf": 0.8}),
    (AMBPlant, AMBParams(), {"N": 440.0, "kf": 0.8, "m": 2.8}),
    (AMBPlant, AMBParams(unbalance_mass=0.05, unbalance_radius=0.01, spin_speed=120.0),
     {"N": 440.0, "unbalance_mass": 0.08}),
])
def test_a_plant_given_new_parameters_steps_like_one_built_with_them(make, base, changes):
    new = dataclasses.replace(base, **changes)
    drifted, fresh, built = make(base, DT), make(new, DT), make(base, DT)
    try:
        for p in (drifted, fresh, built):
            p.reset()
        drifted.set_true_params(new)
        np.testing.assert_allclose(states(drifted), states(fresh), rtol=1e-9, atol=1e-15)
        drifted.reset()                       # back to the built parameters
        assert drifted.p is base
        np.testing.assert_allclose(states(drifted), states(built), rtol=1e-9, atol=1e-15)
    finally:
        for p in (drifted, fresh, built):
            p.close()


def test_a_new_spin_speed_is_the_spin_motors_set_point_until_reset():
    """(A plant built with another spin speed also starts spinning at it, so it is not
    the comparison here: the set point is.)"""
    base = AMBParams(unbalance_mass=0.05, unbalance_radius=0.01, spin_speed=120.0)
    plant = AMBPlant(base, DT)
    try:
        plant.reset()
        assert plant.data.ctrl[0] == 120.0
        plant.set_true_params(dataclasses.replace(base, spin_speed=60.0))
        assert plant.data.ctrl[0] == 60.0
        plant.reset()
        assert plant.data.ctrl[0] == 120.0
    finally:
        plant.close()


def test_ucat_position_is_x_then_y():
    p = UCATParams()
    x0 = (1.5, 0.0, -2.0, 0.0, 0.3, 0.0)       # X, u, Y, v, psi, r
    plant = UCATPlant(dataclasses.replace(p, x0=x0), 1e-3)
    try:
        plant.reset()
        assert plant.position() == (1.5, -2.0)
    finally:
        plant.close()
