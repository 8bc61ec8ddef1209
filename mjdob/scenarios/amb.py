"""AMB scenarios of paper Sec. 4.2 (Fig. 2) and the figure made from them."""
from __future__ import annotations

import math

from ..plants import amb  # noqa: F401  (registers the plant kind)
from .catalog import report, scenario


def _paper(use_estimate: str) -> dict:
    return {
        "plant": "amb",
        "description": "Sec. 4.2 / Fig. 2: hold the rotor at x1 = 0 against a 0.2 N, 2 Hz "
                       "radial force, BDO (27) (k = 2) + flatness control (25)-(26)",
        "tags": ["paper", "amb"],
        "params": {"x0": [1e-4, 0.0, 0.0, 0.5e-3]},
        "disturbances": [  # w(t) = 0.2 sin(2 pi 2 t) N
            {"kind": "sine", "channel": "force", "amplitude": 0.2, "frequency": 2.0},
        ],
        # poles -40, -160: L0 = 200 m = 500 and L1 = 6400 m = 16000 on x2, as in (27)
        "observer": {"type": "bdo", "order": 2, "poles": [-40.0, -160.0]},
        "controller": {"type": "flatness", "q1": [64000.0, 4800.0, 120.0], "q2": [40.0],
                       "use_estimate": use_estimate},
        "reference": {"type": "setpoint", "x1": 0.0, "x4": 1e-3},
        "horizon": 2.0, "dt_control": 1e-4, "dt_physics": 1e-5, "seed": 0,
    }


@scenario("amb-paper")
def amb_paper() -> dict:
    return _paper("continuous")


@scenario("amb-paper-nodob")
def amb_paper_nodob() -> dict:
    spec = _paper("none")
    spec["description"] = ("Twin of amb-paper: the BDO runs but controller (25)-(26) ignores "
                           "its estimates (static compliance 0.75 mm/N)")
    return spec


@scenario("amb-unbalance")
def amb_unbalance() -> dict:
    """No injected force: a 30 g mass on the rotor spinning at 2 Hz, at the radius
    e = 0.2 N / (m_u Omega^2) = 42.2 mm, pushes the rotor with the paper's 0.2 N, 2 Hz force
    through the physics (the spin phase is chosen so that it is 0.2 sin(Omega t) N)."""
    spec = _paper("continuous")
    omega = 2 * math.pi * 2.0
    m_u = 0.03
    spec["params"] = {"x0": [1e-4, 0.0, 0.0, 0.5e-3], "unbalance_mass": m_u,
                      "unbalance_radius": 0.2 / (m_u * omega**2), "spin_speed": omega}
    spec["disturbances"] = []
    spec["tags"] = ["amb"]
    spec["description"] = ("Mass unbalance on the rotor spinning at 2 Hz produces the "
                           "paper's 0.2 N, 2 Hz force through the physics; BDO (27) + (25)-(26)")
    return spec


@scenario("amb-unbalance-nodob")
def amb_unbalance_nodob() -> dict:
    spec = amb_unbalance()
    spec["controller"]["use_estimate"] = "none"
    spec["description"] = "Twin of amb-unbalance without the estimate in the controller"
    return spec


@report("fig2-amb", "amb-paper", "amb-paper-nodob")
def fig2(results, out_dir):
    from ..viz.plots_amb import amb_figure
    return [amb_figure(results["amb-paper"], results["amb-paper-nodob"],
                       out_dir / "fig2_amb.png")]


@scenario("amb-robust")
def amb_robust() -> dict:
    """amb-paper with the flux-channel estimate (docs/FLUX_OBSERVER.md): the BDO also
    estimates the lumped errors e3, e4 of the flux equations (24), with the same gain
    design per channel (poles -200, -800 1/s; the force keeps (27)'s -40, -160), and (25)
    cancels them through the voltages."""
    spec = _paper("continuous")
    spec["tags"] = ["amb", "robust"]
    # e3, e4 on poles five times the force channel's: the linearized loop then holds
    # R, N, mu0, A errors of +-50 % (with -40, -160 R only up to +9.5 %; FLUX_OBSERVER.md)
    spec["observer"] = {**spec["observer"], "lumped": "flux",
                        "lumped_poles": [-200.0, -800.0]}
    spec["controller"] = {**spec["controller"], "flux_estimate": True}
    spec["description"] = ("amb-paper plus the flux-channel estimate: BDO (27) extended with "
                           "the lumped errors of the flux equations (24), cancelled in (25)")
    return spec
