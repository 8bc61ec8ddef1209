import numpy as np
import pytest

import mjdob


@pytest.fixture
def short():
    """A named scenario shortened to ``horizon`` seconds (validated like any other)."""
    def make(name: str, horizon: float, *overrides: str):
        return mjdob.apply_overrides(mjdob.get_scenario(name), [f"horizon={horizon}", *overrides])
    return make


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


#: the tests whose numbers depend on how the machine rounds: the compiled and lockstep
#: loops against the reference loop, the placement checks, the bindings check. .ci/run
#: runs them again under other OpenBLAS kernels and numba compiled for a generic CPU
#: (``pytest -m numeric_path``), so a tolerance tuned to one machine shows up there.
NUMERIC_PATH = ("test_kernel_hvac", "test_kernel_amb", "test_kernel_ucat", "test_batch",
                "test_batch_loop", "test_observers", "test_observer_forms_edges",
                "test_kernel_bindings", "test_filters", "test_bdo_tick")


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.module is not None and item.module.__name__ in NUMERIC_PATH:
            item.add_marker(pytest.mark.numeric_path)
