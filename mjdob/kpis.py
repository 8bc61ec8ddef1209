"""Plant-specific key performance indicators of a run: each plant kind's ``kpis`` hook.

:func:`compute` gives the KPIs of ``res.spec["plant"]`` (none for a kind without the hook:
U-CAT), each labelled with its unit like the metrics of :mod:`mjdob.metrics`,
which adds them to every run's summary. They read only the recorded truth (``x``, ``u``,
``extra``, ``y_ref``) and the spec's true parameters (nominal times ``1 + mismatch``).

HVAC (as BOPTEST's core KPIs, ``kpis/kpi_calculator.py`` of ibpsa/project1-boptest: the
trapezoidal integral over the stored samples)

* ``tdis_tot`` [K h], thermal discomfort: ``(1/3600) int (max(T_low - x1, 0) + max(x1 -
  T_up, 0)) dt`` with ``x1`` the zone air temperature (BOPTEST's AirZoneTemperature) and
  the comfort band :data:`COMFORT_HALF_WIDTH` around the reference's final value (hvac-paper:
  19-21 degC, constant over the run). One zone, so BOPTEST's per-zone figure (K h/zone) is
  the total.
* ``ener_tot`` [kWh], HVAC energy: ``(1/3.6e6) int P dt`` with ``P = cp u |x1 - Ts|`` W, the
  thermal power the supply air exchanges with the zone (u in kg/s, the code's SI; the
  paper's u is kg/h with cp in kWh/(kg K), giving kW directly). There is no chiller or fan
  model (a coefficient of performance of 1) and no floor area: BOPTEST divides by the floor
  area (kWh/m^2); divide by yours.

AMB

* ``touchdowns`` [1] and ``touchdown_time`` [s]: landings on the touchdown (backup)
  bearings, whose radial clearance is ``params.clearance`` (0.2 mm, half the 0.4-mm air gap
  s0; the MJCF joint range of ``x1`` is set to it): ``N = #{k : |x1_k| >= c, |x1_(k-1)| <
  c}``, ``T = dt * #{k : |x1_k| >= c}``. From the plant's own counters in ``extra`` (every
  physics step, dt = dt_physics) when recorded, else from the recorded rows (dt the row
  weights of :mod:`mjdob.metrics`).

Settling bands (each plant kind's ``settling_bands`` hook, registered with the plant; used
by :func:`mjdob.metrics.settling_time`): the half-width, per controlled output, within
which a run counts as settled. HVAC x2: 0.5 K
(comfort grade, as in the issue's example margin); AMB x1: 20 um (a tenth of the
touchdown clearance), x4: 2e-5 Wb (2 % of the paper's 1e-3 Wb); U-CAT X, Y: 0.05 m (the
event threshold eps of the paper scenarios), psi: 0.1 rad. A kind or output without an
entry: :data:`RELATIVE_BAND` of the output's largest |error|.
"""
from __future__ import annotations

import numpy as np

from .results import Count, Labelled

#: fallback band: this share of the largest |tracking error| of the run
RELATIVE_BAND = 0.02
#: HVAC comfort band: the reference's final value +- this, K
COMFORT_HALF_WIDTH = 1.0
J_PER_KWH = 3.6e6


def _kind(plant):
    from .registry import PLANTS
    return PLANTS.get(plant)


def settling_bands(plant) -> dict[str, float]:
    """The plant kind's settling bands per controlled output (its PlantKind hook)."""
    kind = _kind(plant)
    return dict(kind.settling_bands) if kind is not None else {}


def settling_band(res) -> np.ndarray:
    """The settling band of each controlled output of ``res``, (q,)."""
    e = np.abs(res.arrays["z"] - res.arrays["y_ref"])
    sig = res.signals.get("z")
    labels = sig.labels if sig is not None else ()
    bands = settling_bands(res.spec.get("plant"))
    with np.errstate(invalid="ignore"):
        rel = RELATIVE_BAND * (np.nanmax(e, axis=0) if len(e) else np.zeros(e.shape[1]))
    out = np.array(rel, dtype=float)
    for i, lab in enumerate(labels[: len(out)]):
        if lab in bands:
            out[i] = bands[lab]
    return out


def true_param(res, name: str):
    """A true parameter of the run: nominal value times (1 + mismatch); per row (the
    recorded ``theta`` column) when it drifts (``[[drift]]``)."""
    theta = res.signals.get("theta")
    if theta is not None and name in theta.labels and "theta" in res.arrays:
        return res.column("theta", name)
    spec = res.spec
    return float(spec["params"][name]) * (1.0 + float(spec.get("mismatch", {}).get(name, 0.0)))


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t))) if len(t) > 1 else 0.0


# ---- HVAC ------------------------------------------------------------------------------
def comfort_band(res) -> tuple[float, float]:
    """(T_low, T_up), degC: the reference's final value +- :data:`COMFORT_HALF_WIDTH`."""
    end = float(res.arrays["y_ref"][-1, 0])
    return end - COMFORT_HALF_WIDTH, end + COMFORT_HALF_WIDTH


def tdis_tot(res) -> float:
    """Thermal discomfort, K h: (1/3600) int max(T_low - x1, 0) + max(x1 - T_up, 0) dt
    (trapezoidal over the recorded rows; see the module)."""
    t = res.arrays["t"]
    if len(t) < 2:
        return 0.0
    lo, hi = comfort_band(res)
    x1 = res.column("x", "x1")
    slack = np.maximum(lo - x1, 0.0) + np.maximum(x1 - hi, 0.0)
    return _trapz(slack, t) / 3600.0


def ener_tot(res) -> float:
    """HVAC energy, kWh: (1/3.6e6) int cp u |x1 - Ts| dt (trapezoidal over the recorded
    rows; cp in J/(kg K), u in kg/s (the applied input), true cp and Ts, cp per row when
    it drifts; see the module)."""
    t = res.arrays["t"]
    if len(t) < 2:
        return 0.0
    power = true_param(res, "cp") * res.arrays["u"][:, 0] * np.abs(
        res.column("x", "x1") - true_param(res, "Ts"))
    return _trapz(power, t) / J_PER_KWH


# ---- AMB -------------------------------------------------------------------------------
def touchdowns(res) -> tuple[int, float]:
    """(count, seconds) on the touchdown bearings; see the module for the formulas."""
    if len(res.arrays["t"]) == 0:
        return 0, 0.0
    extra = res.signals.get("extra")
    if extra is not None and {"touchdowns", "touchdown_time"} <= set(extra.labels):
        return (int(res.column("extra", "touchdowns")[-1]),
                float(res.column("extra", "touchdown_time")[-1]))
    from .rows import row_seconds
    touching = np.abs(res.column("x", "x1")) >= true_param(res, "clearance")
    landed = touching & ~np.r_[False, touching[:-1]]
    window = np.ones(len(touching), bool)
    return int(landed.sum()), float(row_seconds(res, window) @ touching)


# ---- each plant's KPIs (their PlantKind hook) -------------------------------------------
def hvac_kpis(res) -> dict:
    return {"tdis_tot": Labelled([tdis_tot(res)], ("x1",), ("K h",)),
            "ener_tot": Labelled([ener_tot(res)], ("u",), ("kWh",))}


def amb_kpis(res) -> dict:
    n, secs = touchdowns(res)
    return {"touchdowns": Count(n, "touchdowns", "1"),
            "touchdown_time": Labelled([secs], ("x1",), ("s",))}


#: every KPI name those functions return (a baseline naming another is refused on load)
NAMES = ("tdis_tot", "ener_tot", "touchdowns", "touchdown_time")


def compute(res) -> dict:
    """The plant-specific KPIs of ``res`` (empty for a kind without an entry)."""
    kind = _kind(res.spec.get("plant"))
    fn = kind.kpis if kind is not None else None
    if fn is None:
        return {}
    with np.errstate(over="ignore", invalid="ignore"):
        return fn(res)
