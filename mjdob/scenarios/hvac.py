"""HVAC scenarios of paper Sec. 4.1 (Fig. 1) and the figure made from them."""
from __future__ import annotations

from ..plants import hvac  # noqa: F401  (registers the plant kind)
from ..plants.hvac import HOUR
from .catalog import report, scenario


def _paper(use_estimate: str) -> dict:
    return {
        "plant": "hvac",
        "description": "Sec. 4.1 / Fig. 1: cool the zone from 27 to 20 degC against an "
                       "unmeasured thermal load, ESO (23) + flatness control (18) on y = x2",
        "tags": ["paper", "hvac"],
        "params": {"x0": [27.0, 27.0], "To": 27.0, "Ts": 17.0, "u_max": 5000.0 / HOUR},
        "disturbances": [  # w(t) = 30 + 50 [t >= 12 h] + 5 sin(2 pi t / 24 h) K/h
            {"kind": "constant", "channel": "w", "value": 30.0 / HOUR},
            {"kind": "step", "channel": "w", "time": 12 * HOUR, "value": 50.0 / HOUR},
            {"kind": "sine", "channel": "w", "amplitude": 5.0 / HOUR,
             "frequency": 1.0 / (24 * HOUR)},
        ],
        "observer": {"type": "eso", "poles": [-60.0 / HOUR, -70.0 / HOUR, -80.0 / HOUR],
                     "x0": [27.0, 27.0, 0.0]},
        "controller": {"type": "flatness", "poles": [-2.0 / HOUR, -2.0 / HOUR],
                       "use_estimate": use_estimate},
        "reference": {"type": "quintic", "start": 27.0, "end": 20.0, "duration": 10 * HOUR},
        "horizon": 24 * HOUR, "dt_control": 0.1, "dt_physics": 0.1, "seed": 0,
        # the loop runs every 0.1 s; a row every 10 s resolves the hour-long transients
        # and keeps the 24-h result at 8641 rows
        "record_period": 10.0,
    }


@scenario("hvac-paper")
def hvac_paper() -> dict:
    return _paper("continuous")


@scenario("hvac-paper-nodob")
def hvac_paper_nodob() -> dict:
    spec = _paper("none")
    spec["description"] = ("Twin of hvac-paper: the ESO runs but the controller ignores "
                           "its load estimate")
    return spec


def _sixty(spec: dict) -> dict:
    # a building-control period (hvac-paper with these three values is the continuous
    # design at 60 s, 0.208 K); the plant's RK4 step stays at 10 s, below its own
    # stability limit 2.785 / |lambda_max| = 14 s (lambda_max ~ -0.2 /s at full flow):
    # with dt_physics = dt_control >= 20 s it is the truth-side integration that diverges
    spec.update({"dt_control": 60.0, "dt_physics": 10.0, "record_period": 60.0})
    spec["tags"] = ["hvac", "sampling"]
    return spec


@scenario("hvac-discrete-60s")
def hvac_discrete_60s() -> dict:
    spec = _sixty(_paper("continuous"))
    spec["description"] = ("hvac-paper at a 60-s period with the ESO designed in discrete "
                           "time: current estimator, poles z = exp(s T), y held by a "
                           "first-order hold (docs/SAMPLING.md)")
    spec["observer"].update({"form": "current", "hold": "foh"})
    return spec


@report("fig1-hvac", "hvac-paper", "hvac-paper-nodob")
def fig1(results, out_dir):
    from ..viz.plots import hvac_figure
    return [hvac_figure(results["hvac-paper"], results["hvac-paper-nodob"],
                        out_dir / "fig1_hvac.png")]
