"""U-CAT scenarios of paper Sec. 4.3 (Figs. 3-4, Table 5) and the figures/table made from them."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plants import ucat  # noqa: F401  (registers the plant kind)
from .catalog import report, scenario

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


@scenario("ucat-flatness")
def ucat_flatness() -> dict:
    spec = _paper("continuous")
    spec["tags"] = ["ucat", "baseline"]
    spec["description"] = ("Baseline for ucat-paper: continuous feedback linearization (18) "
                           "on X, Y, psi with the BDO estimate, error poles -2, -2 1/s")
    spec["controller"] = {"type": "flatness", "poles": [-2.0, -2.0],
                          "use_estimate": "continuous"}
    return spec


#: U-CAT's thrust capability in its planar SLOW mode (the mode xml_models/ucat models), per
#: axis (u1 surge N, u2 sway N, u3 yaw N m). Source: U-CAT's own ROS wrench driver
#: (``tut_arrows``, WrenchDriver.cpp, Tallinn University of Technology, Centre for
#: Biorobotics; Y. Gavshin 2013, modified by W. Remmas). It maps a wrench to fin oscillation
#: amplitudes with the drag-based fin model of Remmas, Chemori & Kruusmaa, "Inverse-model
#: intelligent control of fin-actuated underwater robots based on drag force propulsion"
#: (Ocean Engineering 2021, HAL lirmm-03356874): F = 8 rho Cd At rc^2 pi^2 f^2 (1 - cos A)
#: per fin, with rho = 1000 kg/m^3, Cd = 0.15, At = 0.02 m^2, rc = 0.1 m and, in SLOW mode,
#: f = 1.1 Hz; amplitudes are capped at A = 1.2 rad. That gives 1.83 N per fin, and the
#: driver's own getMaxForce() says 4 x 1.8 N in SLOW mode (4 x 3.5 N in FAST mode, which
#: is not planar). The driver puts a surge force on the two front (or back) fins and a
#: sway force on the two right (or left) fins: 2 x 1.8 = 3.6 N each. Yaw uses a diagonal
#: pair; the moment arm 0.2 m is the driver's fin distance (DISTANCE_MULTIPLIER = 1/0.2 m):
#: 2 x 1.8 N x 0.2 m = 0.72 N m (our derivation, an upper bound: the fins' thrust lines are
#: taken perpendicular to the arm). Combined commands share the fins, so these are per-axis
#: upper bounds.
UCAT_THRUST_LIMITS = (3.6, 3.6, 0.72)


@scenario("ucat-limited")
def ucat_limited() -> dict:
    """ucat-paper with the real U-CAT's thrust limits (:data:`UCAT_THRUST_LIMITS`): the
    paper's approach from (-4, 4) asks for 1.78 kN of sway force, 500 times what the fins
    give."""
    spec = _paper("continuous")
    spec["tags"] = ["ucat", "limits"]
    f, f2, m = UCAT_THRUST_LIMITS
    spec["description"] = (
        f"ucat-paper with U-CAT's real thrust limits |u1|, |u2| <= {f} N, |u3| <= {m} N m "
        "(SLOW mode: 1.8 N per fin, two fins per axis, 0.2 m yaw arm; from U-CAT's ROS wrench "
        "driver tut_arrows/WrenchDriver.cpp and the fin model of Remmas, Chemori & Kruusmaa, "
        "Ocean Eng. 2021)")
    spec["actuator"] = {"low": [-f, -f2, -m], "high": [f, f2, m]}
    return spec


# ---- Table 5 and Figs. 3-4 -------------------------------------------------------------
MODES = (("none", "ucat-paper-nodob", "No disturbance estimate added to the controller"),
         ("continuous", "ucat-paper", "Disturbance estimate sent continuously"),
         ("events", "ucat-paper-events", "Disturbance estimate sent at event times"))
#: the approach from the start to the circle is the same in every mode; errors after it
SETTLED = 10.0


def table5_rows(results) -> list[dict]:
    """One row per estimate use: events (ours and the paper's), tracking errors, energies.

    Tracking error: RMS of the (X, Y) distance to the reference (m) over the whole run and
    for t >= 10 s, RMS psi error (rad) for t >= 10 s. Control energy: integral of
    u1^2 + u2^2 (N^2 s) and of u3^2 (N^2 m^2 s), whole run and t >= 10 s.
    """
    rows = []
    for use, name, label in MODES:
        res = results[name]
        e = res.z - res.y_ref
        d = np.hypot(e[:, 0], e[:, 1])
        late = res.t >= SETTLED
        u2 = res.u ** 2
        T = float(res.spec["dt_control"])
        rows.append({
            "scenario": name, "estimate": use, "description": label,
            "events": int(np.sum(res.event > 0)), "paper_events": PAPER_EVENTS[use],
            "rms_pos_error_m": float(np.sqrt(np.mean(d**2))),
            "rms_pos_error_after_10s_m": float(np.sqrt(np.mean(d[late] ** 2))),
            "rms_psi_error_after_10s_rad": float(np.sqrt(np.mean(e[late, 2] ** 2))),
            "energy_force_N2s": float(np.sum(u2[:, 0] + u2[:, 1]) * T),
            "energy_moment_N2m2s": float(np.sum(u2[:, 2]) * T),
            "energy_force_after_10s_N2s": float(np.sum(u2[late, 0] + u2[late, 1]) * T),
            "energy_moment_after_10s_N2m2s": float(np.sum(u2[late, 2]) * T),
            "status": res.status,
        })
    return rows


def write_table5(rows, out_dir: Path) -> list[Path]:
    """table5_ucat.md and table5_ucat.csv."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    keys = list(rows[0])
    csv = out_dir / "table5_ucat.csv"
    csv.write_text(",".join(keys) + "\n" + "".join(
        ",".join(f'"{r[k]}"' if isinstance(r[k], str) else f"{r[k]:.6g}" for k in keys) + "\n"
        for r in rows))
    md = out_dir / "table5_ucat.md"
    lines = ["# Table 5 (U-CAT, Sec. 4.3): number of events", "",
             "| scenario | events | paper | RMS (X,Y) error [m] | after 10 s [m] | "
             "RMS psi error after 10 s [rad] | int u1^2+u2^2 dt [N^2 s] (after 10 s) | "
             "int u3^2 dt [N^2 m^2 s] (after 10 s) |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['description']} (`{r['scenario']}`) | {r['events']} | "
                     f"{r['paper_events']} | {r['rms_pos_error_m']:.4f} | "
                     f"{r['rms_pos_error_after_10s_m']:.4f} | "
                     f"{r['rms_psi_error_after_10s_rad']:.4f} | {r['energy_force_N2s']:.4g} "
                     f"({r['energy_force_after_10s_N2s']:.4g}) | {r['energy_moment_N2m2s']:.4g} "
                     f"({r['energy_moment_after_10s_N2m2s']:.4g}) |")
    lines += ["", "The paper gives no horizon, circle speed or noise level (reading notes), so "
              "only the ordering and rough ratios of the event counts are comparable. The "
              "approach from (-4, 4) to the circle dominates the whole-run error and the "
              "energies and is the same in every mode; the 'after 10 s' columns show the "
              "effect of the estimate."]
    md.write_text("\n".join(lines) + "\n")
    return [md, csv]


@report("table5-ucat", "ucat-paper", "ucat-paper-events", "ucat-paper-nodob")
def table5(results, out_dir):
    return write_table5(table5_rows(results), out_dir)


@report("fig3-4-ucat", "ucat-paper", "ucat-paper-events", "ucat-paper-nodob")
def figs34(results, out_dir):
    from ..viz.plots_ucat import fig3, fig4
    return [fig3(results["ucat-paper"], Path(out_dir) / "fig3_ucat.png"),
            fig4(results["ucat-paper-events"], results["ucat-paper-nodob"],
                 Path(out_dir) / "fig4_ucat.png")]


@report("errors-ucat", "ucat-paper", "ucat-paper-events", "ucat-paper-nodob")
def tracking_error_panel(results, out_dir):
    """errors_ucat.png: the three modes' tracking errors against time, one panel."""
    from ..viz.plots_ucat import tracking_errors
    return [tracking_errors({"no estimate": results["ucat-paper-nodob"],
                             "estimate at events": results["ucat-paper-events"],
                             "estimate continuously": results["ucat-paper"]},
                            Path(out_dir) / "errors_ucat.png")]


# ---- real thrust: conditioning and a flyable reference (issue 20) ---------------------
#: share of the nominal thrust limits the planned reference's nominal input may use;
#: the rest is authority for the disturbance estimate (the mean current alone takes 1 N
#: per axis, the OU part 0.5 N rms)
REFERENCE_FRACTION = 0.7
#: the flyable reference planned for U-CAT's thrust (references.Transfer): the circle of
#: ucat-paper (radius 2 m about the origin, counter-clockwise) joined at its tangent point
#: seen from the start (-4, 4), nose forward along the path, at 0.08 rad/s (0.16 m/s; the
#: paper's 0.2 rad/s would need 9 N of surge against the drag Xuu (0.4 m/s)^2), the
#: heading turned in 10 s and the join at 40 s. These are what
#: ``references.plan_transfer(UCATModel(UCATParams()), UCAT_THRUST_LIMITS, 0.7, ...)``
#: returns for PLAN_GRID (tests/test_real_actuators.py replans it, and checks the nominal
#: input through eq. (28) by its own code).
FLYABLE = {"type": "transfer", "start": [-4.0, 4.0, 0.0], "radius": 2.0,
           "center": [0.0, 0.0], "omega": 0.08, "join_angle": 3.565623693080534,
           "heading_offset": 1.5707963267948966, "turn_duration": 10.0, "move_start": 0.0,
           "duration": 40.0}
#: the speeds (rad/s), joins (s) and turn times (s) the plan was chosen from
PLAN_GRID = {"omegas": (0.1, 0.09, 0.08, 0.07, 0.06, 0.05, 0.04),
             "durations": (30.0, 35.0, 40.0), "turn_durations": (6.0, 8.0, 10.0)}


def _real_thrust(use_estimate: str) -> dict:
    spec = ucat_limited()
    f, f2, m = UCAT_THRUST_LIMITS
    spec["tags"] = ["ucat", "limits", "robust"]
    spec["reference"] = dict(FLYABLE)
    spec["controller"] = {**spec["controller"], "use_estimate": use_estimate,
                          "u_max": [f, f2, m], "condition": True, "limit_replans": True}
    spec["description"] = (
        f"U-CAT with its real thrust (|u1|, |u2| <= {f} N, |u3| <= {m} N m): the command "
        "clipped to the nominal limits before the observer sees it (conditioning), a planned "
        f"transfer onto the ucat-paper circle at 0.08 rad/s (nominal input within "
        f"{REFERENCE_FRACTION:.0%} of the limits), replans within the limits; estimate use: "
        f"{use_estimate}")
    return spec


@scenario("ucat-real-thrust")
def ucat_real_thrust() -> dict:
    return _real_thrust("continuous")


@scenario("ucat-real-thrust-nodob")
def ucat_real_thrust_nodob() -> dict:
    return _real_thrust("none")
