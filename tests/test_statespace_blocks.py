"""Every block of the exported linearizations (issue 23, item 8, class 6): A, B against
finite differences of the nominal model written here (own step, own loop), C and D
against what the module docstring says the outputs are (the measurements and, for the
closed loop, the held input; no feedthrough), for the toy double integrator and the HVAC
(measures x1 only). tests/test_statespace.py reads A and B of the toy closed loop and of
the toy plant; C and D were read by no test."""
import numpy as np
import pytest

import mjdob
from mjdob import statespace
from mjdob.sim import build
from toy_plant import toy_spec

control = pytest.importorskip("control")


def toy():
    return mjdob.from_spec(toy_spec(horizon=0.5))


def hvac():
    return mjdob.get_scenario("hvac-discrete-60s")


def selector(rows, n):
    C = np.zeros((len(rows), n))
    for i, j in enumerate(rows):
        C[i, j] = 1.0
    return C


def test_the_toy_exports_c_and_d():
    systems = statespace.all_systems(toy())
    cl = systems["closed"]
    # states (x1, x2, observer..., u:u); outputs x1, x2 (measured) and u
    n = cl.A.shape[0]
    assert cl.outputs == ("x1", "x2", "u:u") and cl.states[-1] == "u:u"
    np.testing.assert_array_equal(cl.C, selector([0, 1, n - 1], n))
    np.testing.assert_array_equal(cl.D, np.zeros((3, 1)))
    for key in ("plant_c", "plant_d"):
        p = systems[key]
        assert p.outputs == ("x1", "x2") and p.inputs == ("u:u", "w")
        np.testing.assert_array_equal(p.C, np.eye(2))
        np.testing.assert_array_equal(p.D, np.zeros((2, 2)))
    ss = statespace.to_statespace(cl)
    np.testing.assert_array_equal(ss.C, cl.C)
    np.testing.assert_array_equal(ss.D, cl.D)


def fd_jacobian(f, v, rel=1e-6):
    """Central differences with a step relative to each coordinate (own implementation)."""
    J = []
    for i in range(len(v)):
        h = rel * max(1.0, abs(v[i]))
        up, dn = v.copy(), v.copy()
        up[i] += h
        dn[i] -= h
        J.append((np.asarray(f(up)) - np.asarray(f(dn))) / (2 * h))
    return np.stack(J, axis=1)


def test_hvac_plant_blocks_against_finite_differences_of_the_nominal_model():
    sc = hvac()
    op = statespace.operating_point(sc)
    parts = build(sc)
    parts.plant.close()
    nom = parts.nominal
    n, m = op.x.size, op.u.size
    v0 = np.concatenate([op.x, op.u, op.w])
    J = fd_jacobian(lambda v: nom.dynamics(v[:n], v[n:n + m], v[n + m:]), v0)
    c = statespace.plant_linear(sc, False, op)
    np.testing.assert_allclose(c.A, J[:, :n], rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(c.B, J[:, n:], rtol=1e-5, atol=1e-12)
    # HVAC measures x1 only: C picks x1; no feedthrough from u or w
    assert c.outputs == ("x1",) and c.states == ("x1", "x2")
    np.testing.assert_array_equal(c.C, [[1.0, 0.0]])
    np.testing.assert_array_equal(c.D, np.zeros((1, 2)))
    d = statespace.plant_linear(sc, True, op)
    np.testing.assert_array_equal(d.C, [[1.0, 0.0]])
    np.testing.assert_array_equal(d.D, np.zeros((1, 2)))
    # the discrete A, B: the Jacobian of 60 s of RK4 steps with u, w held (own loop)
    from mjdob.integrate import rk4_step

    def step(v):
        x = v[:n]
        for _ in range(sc.substeps):
            x = rk4_step(nom.dynamics, x, sc.dt_physics, v[n:n + m], v[n + m:])
        return x
    Jd = fd_jacobian(step, v0)
    np.testing.assert_allclose(d.A, Jd[:, :n], rtol=1e-5, atol=1e-10)
    np.testing.assert_allclose(d.B, Jd[:, n:], rtol=1e-5, atol=1e-10)


def test_hvac_closed_loop_c_and_d_read_the_measurement_and_the_held_input():
    cl = statespace.linear(hvac())
    N = cl.A.shape[0]
    assert cl.outputs == ("x1", "u:u") and cl.states[0] == "x1" and cl.states[-1] == "u:u"
    np.testing.assert_array_equal(cl.C, selector([0, N - 1], N))
    np.testing.assert_array_equal(cl.D, np.zeros((2, 1)))
    assert cl.B.shape == (N, 1) and cl.dt == 60.0
