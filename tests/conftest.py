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
