"""The AMB's flux-channel BDO (observer.lumped = "flux", lumped_poles) and its use in (25)
(controller.flux_estimate; docs/FLUX_OBSERVER.md) in the compiled AMB loop (issue 24),
against the generic loop within the derived tolerance (tests/equivalence.py): the robust
level amb_flux's two designs, a flux error the channels must carry, both engines, a
batch, and failing members. Each case checks that the flux channels acted (estimates e3,
e4 away from zero, the cancellation changing the input), so a comparison never passes on
a path the run did not take."""
import numpy as np
import pytest

import mjdob
from mjdob import sim
from equivalence import assert_same_run

pytest.importorskip("numba")
from mjdob.kernels import amb, driver  # noqa: E402


def scenario(horizon, *overrides):
    return mjdob.apply_overrides(mjdob.get_scenario("amb-robust"),
                                 [f"horizon={horizon}", *overrides])


@pytest.fixture
def generic(monkeypatch):
    monkeypatch.setenv("MJDOB_KERNELS", "0")
    return sim.run


def kernel(scenarios):
    parts = [sim.build(sc) for sc in scenarios]
    assert [amb.unsupported(p, sc) for p, sc in zip(parts, scenarios)] == [None] * len(parts)
    return driver.run_group(amb, parts, scenarios)


CASES = {
    "flux-estimate": (),                                   # the level's design `true`
    "force-only": ("controller.flux_estimate=false",),     # and `false`
    "R-error": ("mismatch.R=0.4", "mismatch.N=-0.2"),      # the channels carry it
    "ode-third-order": ("params.engine=ode", "observer.order=3",
                        "observer.poles=[-40, -100, -160]",
                        "observer.lumped_poles=[-200, -500, -800]", "mismatch.mu0=0.3",
                        "noise=[1e-7, 1e-6, 1e-9, 1e-9]"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_flux_channels_match_generic_loop(generic, case):
    sc = scenario(0.1, *CASES[case])
    got, = kernel([sc])
    ref = generic(sc)
    assert ref.ok and ref.w_hat.shape[1] == 3 * sc.observer.order
    assert_same_run(got, ref, what=case)
    e = ref.w_hat[len(ref.t) // 2:, 1:3]          # e3, e4 once settled, Wb/s
    if case in ("R-error", "ode-third-order"):
        assert np.max(np.abs(e)) > 1e-4, "the flux channels estimated nothing"
    if case != "force-only":    # the cancellation acted: not the force-only design's input
        other = generic(mjdob.apply_overrides(sc, ["controller.flux_estimate=false"]))
        assert np.max(np.abs(ref.u - other.u)) > 1e-6 * np.max(np.abs(ref.u))


def test_batch_and_failing_members(generic):
    """Members differing in poles, mismatch and design in one group; one driven through
    the validity bound: each stops where its generic run does, with its text."""
    scs = [scenario(0.06, "seed=2", "noise=[1e-7, 1e-6, 1e-9, 1e-9]"),
           scenario(0.06, "controller.flux_estimate=false", "mismatch.R=-0.3"),
           scenario(0.06, "observer.lumped_poles=[-300, -600]", "mismatch.A=0.25"),
           scenario(0.06, "disturbances.0.amplitude=1e9")]
    refs = [generic(sc) for sc in scs]
    assert [r.status for r in refs] == ["ok", "ok", "ok", "failed"]
    for got, ref, sc in zip(kernel(scs), refs, scs):
        assert_same_run(got, ref, sc, what=sc.name)


def test_flux_estimate_without_the_flux_bdo_is_not_claimed():
    """The kernel refuses (with a reason) a run whose controller would cancel flux
    estimates that its observer does not make."""
    sc = scenario(0.01)
    parts = sim.build(sc)
    plain = sim.build(scenario(0.01, 'observer.lumped=""', "observer.lumped_poles=[]",
                               "controller.flux_estimate=false"))
    mixed = sim.Parts(**{**parts.__dict__, "observer": plain.observer})
    assert amb.unsupported(mixed, sc) is not None
