"""Which runs the compiled kernels take (found by mutation testing: every kernel-vs-loop
test compares the two paths, so a selection that silently fell back to the numpy loop
passed them all), and the kernel's failure words built from a member's stored state."""

import numpy as np
import pytest

import mjdob
from mjdob.kernels import base, select
from mjdob.kernels import hvac as K
from mjdob.sim import build

pytest.importorskip("numba")


@pytest.mark.parametrize("value, enabled", [(None, True), ("1", True), ("", True),
                                            ("0", False)])
def test_kernels_are_on_unless_mjdob_kernels_is_0(monkeypatch, value, enabled):
    if value is None:
        monkeypatch.delenv("MJDOB_KERNELS", raising=False)
    else:
        monkeypatch.setenv("MJDOB_KERNELS", value)
    assert base.kernels_enabled() is enabled


def test_the_module_of_a_plant_kind():
    assert select.module_for("hvac") is K
    assert select.module_for("no_such_plant") is None


def test_a_supported_hvac_run_takes_its_kernel_and_mjdob_kernels_0_the_loop(monkeypatch):
    monkeypatch.delenv("MJDOB_KERNELS", raising=False)
    sc = mjdob.get_scenario("hvac-paper")
    pt = build(sc)
    assert select.kernel_for(pt, sc) is K
    monkeypatch.setenv("MJDOB_KERNELS", "0")
    assert select.kernel_for(pt, sc) is None
    monkeypatch.delenv("MJDOB_KERNELS")
    pt.controller.use = "events"  # a component the kernel does not implement
    assert select.kernel_for(pt, sc) is None


def test_a_plant_kind_without_a_kernel_module_takes_the_loop(monkeypatch):
    monkeypatch.delenv("MJDOB_KERNELS", raising=False)
    from toy_plant import toy_spec
    from mjdob.scenario import from_spec
    toy = from_spec(toy_spec())
    assert select.kernel_for(build(toy), toy) is None


def _group(n=2):
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), ["horizon=1.0"])
    return K.Group([build(sc) for _ in range(n)], [sc] * n)


def test_failure_words_name_the_state_beyond_its_bound_and_nothing_when_ok():
    g = _group()
    g.status[:] = (base.STATE_BOUND, base.OK)
    g.fail_t[0] = 2.5
    g.fail_v[0] = (-10.0, 250.0)  # x2 is the one beyond 200
    assert g.failure_text(0) == ("PlantFailure: diverged: |x2| = 250 degC exceeds the "
                                 "plant's validity bound 200 at t = 2.5 s")
    g.fail_v[0] = (-201.0, 150.0)
    assert g.failure_text(0).startswith("PlantFailure: diverged: |x1| = 201 degC")
    assert g.failure_text(1) == ""
    g.status[1] = base.NOT_FINITE_STATE
    g.fail_t[1] = 0.25
    assert g.failure_text(1) == "PlantFailure: plant state is not finite at t = 0.25 s"


def test_the_bound_is_per_state(monkeypatch):
    g = _group(1)
    g.parts[0].plant.state_bound = np.array([400.0, 100.0])
    g.status[0] = base.STATE_BOUND
    g.fail_v[0] = (300.0, 150.0)  # 300 / 400 < 150 / 100: x2 is further beyond
    assert "|x2| = 150 degC exceeds the plant's validity bound 100" in g.failure_text(0)


@pytest.mark.parametrize("name, sets, reason", [
    ("amb-unbalance", ["drift.0.param=unbalance_mass", "drift.0.amount=0.1"],
     "drift of unbalance_mass (MuJoCo's stat.meaninertia not found)"),
    ("amb-paper", ["drift.0.param=m", "drift.0.amount=0.1"],
     "drift of m (MuJoCo's stat.meaninertia not found)"),
])
def test_a_run_leaving_the_compiled_loop_says_why_once(monkeypatch, capsys, name, sets,
                                                       reason):
    """One line on stderr per reason and process (issue 24), the engine in the result;
    nothing with --quiet's switch off. (The AMB kernel runs every drift and the flux
    channel now; a model-field drift leaves it where stat.meaninertia is not found.)"""
    from mjdob.kernels import jitcache, mjconst
    monkeypatch.setattr(mjconst, "available", lambda: False)
    monkeypatch.setattr(jitcache, "_TOLD", set())
    horizon = {"ucat": "horizon=0.1", "amb": "horizon=0.01"}.get(name[:4].rstrip("-"),
                                                                  "horizon=600")
    sc = mjdob.apply_overrides(mjdob.get_scenario(name), [horizon, *sets])
    assert mjdob.run(sc).engine == "numpy" and mjdob.run(sc).engine == "numpy"
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "generic loop" in ln]
    slower = "10x slower" if name.startswith("amb") else "700x slower"
    assert len(lines) == 1 and reason in lines[0] and slower in lines[0], lines
    monkeypatch.setattr(jitcache, "_TOLD", set())
    monkeypatch.setattr(jitcache, "compile_notices", False)
    mjdob.run(sc)
    assert "generic loop" not in capsys.readouterr().err


def test_the_kernel_is_the_plant_kinds_hook(monkeypatch):
    """module_for reads PlantKind.kernel, not a module named after the plant: a kind whose
    hook is None has no compiled loop, and the hook may name any module."""
    import dataclasses

    from mjdob.kernels import select
    from mjdob.registry import PLANTS
    assert select.module_for("hvac").__name__ == "mjdob.kernels.hvac"
    hvac = PLANTS["hvac"]
    monkeypatch.setitem(PLANTS, "hvac", dataclasses.replace(hvac, kernel=None, compiled=None))
    assert select.module_for("hvac") is None
    # declared ticks and no kernel of its own: the composed loop (kernels/composed.py)
    monkeypatch.setitem(PLANTS, "hvac", dataclasses.replace(hvac, kernel=None))
    assert select.module_for("hvac").__name__ == "mjdob.kernels.composed"
    monkeypatch.setitem(PLANTS, "hvac", hvac)   # both: its own, unless MJDOB_COMPOSED says
    monkeypatch.setenv("MJDOB_COMPOSED", "amb, hvac")
    assert select.module_for("hvac").__name__ == "mjdob.kernels.composed"
    assert select.module_for("amb").__name__ == "mjdob.kernels.amb"   # declares no ticks
    monkeypatch.delenv("MJDOB_COMPOSED")
    monkeypatch.setitem(PLANTS, "hvac", dataclasses.replace(PLANTS["hvac"],
                                                            kernel="mjdob.kernels.amb"))
    assert select.module_for("hvac").__name__ == "mjdob.kernels.amb"
    assert select.module_for("no-such-plant") is None
