"""Every registered scenario, shortened: runs, finite, right shapes, deterministic."""
import numpy as np
import pytest

import mjdob
from mjdob.paths import xml_models_dir
from mjdob.registry import PLANTS
from mjdob.scenarios import names, reports
from mjdob.sim import run


def shortened(name):
    sc = mjdob.get_scenario(name)
    return mjdob.apply_overrides(sc, [f"horizon={min(sc.horizon, 100 * sc.dt_control)}",
                                      "record_period=0"])


@pytest.mark.parametrize("name", names())
def test_scenario_runs_finite_with_right_shapes_and_same_seed_same_bits(name):
    sc = shortened(name)
    a, b = run(sc), run(sc)
    assert a.ok, a.failure
    T = sc.n_ticks + 1
    for key, arr in a.arrays.items():
        assert arr.shape[0] == T, key
        assert arr.ndim == 1 or arr.shape[1] == len(a.signals[key]), key
        assert np.array_equal(arr, b.arrays[key], equal_nan=True), f"{key} not reproducible"
    for key in ("t", "x", "y", "u", "w", "z", "y_ref"):
        assert np.all(np.isfinite(a.arrays[key])), key
    assert a.signals["y_ref"].labels == a.signals["z"].labels


def test_paper_reports_name_registered_scenarios():
    known = set(names())
    for rep in reports():
        assert set(rep.scenarios) <= known, rep.name


@pytest.mark.parametrize("kind", sorted(k for k, v in PLANTS.items() if v.scene))
def test_every_mjcf_scene_is_shipped_and_compiles_without_warnings(kind):
    import mujoco
    path = xml_models_dir().joinpath(*PLANTS[kind].scene)
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    for _ in range(100):
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), kind
    assert np.all(np.isfinite(data.qpos))
