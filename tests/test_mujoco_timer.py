"""MuJoCo's stage timer (the C global ``mjcb_time`` that ``import mujoco`` sets) is off
while a compiled kernel steps and restored afterwards (issue 24)."""
from __future__ import annotations

import threading

import numpy as np
import pytest

import mjdob
from mjdob.kernels import base


@pytest.fixture
def timer():
    before = base.mjcb_time()
    if before is None:
        pytest.skip("these bindings leave mjcb_time unset: nothing to turn off")
    yield before
    assert base.mjcb_time() == before


def test_off_inside_restored_after_also_on_an_error(timer):
    with base.timer_off():
        assert base.mjcb_time() is None
    assert base.mjcb_time() == timer
    with pytest.raises(RuntimeError):
        with base.timer_off():
            raise RuntimeError("boom")
    assert base.mjcb_time() == timer


def test_nested_and_concurrent_users_restore_once_the_last_leaves(timer):
    inside, release = threading.Event(), threading.Event()

    def other():
        with base.timer_off():
            inside.set()
            release.wait(30)

    t = threading.Thread(target=other)
    with base.timer_off():
        t.start()
        assert inside.wait(30)
        with base.timer_off():
            assert base.mjcb_time() is None
    assert base.mjcb_time() is None        # the other thread still steps
    release.set()
    t.join(30)
    assert base.mjcb_time() == timer


def test_a_kernel_run_steps_with_the_timer_off_and_restores_it(timer, monkeypatch):
    """The C global as the kernel group's run sees it (a spy on the U-CAT group), the
    run's numbers are those of the numpy loop (which keeps the timer), and it is back
    after the run."""
    from mjdob.kernels import ucat
    seen = []
    real = ucat.Group.run

    def spy(self, *args):
        seen.append(base.mjcb_time())
        return real(self, *args)
    monkeypatch.setattr(ucat.Group, "run", spy)
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), ["horizon=0.3"])
    res = mjdob.run(sc)
    assert res.engine == "kernel" and seen and all(v is None for v in seen), seen
    assert base.mjcb_time() == timer
    assert np.array_equal(res.x, mjdob.run(sc, engine="numpy").x)
