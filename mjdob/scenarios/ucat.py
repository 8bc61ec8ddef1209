"""U-CAT scenarios of paper Sec. 4.3 (Figs. 3-4, Table 5) and the figures/table made from them."""
from __future__ import annotations

from ..plants import ucat  # noqa: F401  (registers the plant kind)
from . import report, scenario

#: Table 5 of the paper: number of events per estimate use
PAPER_EVENTS = {"none": 64, "continuous": 15, "events": 20}


def _paper(use_estimate: str) -> dict:
    return {
        "plant": "ucat",
        "description": "Sec. 4.3 / Figs. 3-4 / Table 5: circle of radius 2 m from (-4, 4), "
                       "BDO (k = 1) + event-based flatness control (19)-(20), estimate "
                       f"use: {use_estimate}",
        "tags": ["paper", "ucat"],
        "params": {"x0": [-4.0, 0.0, 4.0, 0.0, 0.0, 0.0]},
        "disturbances": [  # world-frame wrench: mean + seeded OU noise (tau = 0.2 s)
            {"kind": "constant", "channel": "wrench", "value": [1.0, -1.0, 0.03]},
            {"kind": "ou", "channel": "wrench", "std": [0.5, 0.5, 0.02], "tau": 0.2},
        ],
        "observer": {"type": "bdo", "order": 1, "poles": [-5.0]},
        "controller": {"type": "event", "K": [2.0, 2.0, 2.0], "eps": 0.05,
                       "use_estimate": use_estimate},
        "reference": {"type": "circle", "radius": 2.0, "omega": 0.2,
                      "phase": 3 * 3.141592653589793 / 4, "center": [0.0, 0.0],
                      "psi_start": 0.0, "psi_end": 3.141592653589793 / 2,
                      "psi_duration": 10.0},
        "horizon": 60.0, "dt_control": 0.01, "dt_physics": 0.002, "seed": 0,
    }


@scenario("ucat-paper")
def ucat_paper() -> dict:
    return _paper("continuous")


@scenario("ucat-paper-events")
def ucat_paper_events() -> dict:
    spec = _paper("events")
    spec["description"] = ("Twin of ucat-paper: the disturbance estimate is sent to the "
                           "controller only at event times (Fig. 4a)")
    return spec


@scenario("ucat-paper-nodob")
def ucat_paper_nodob() -> dict:
    spec = _paper("none")
    spec["description"] = ("Twin of ucat-paper: the BDO runs but the controller ignores its "
                           "estimate (Fig. 4b)")
    return spec
