"""U-CAT figures like the paper's Figs. 3-4 (Sec. 4.3), as PNG files."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..results import Result
from .plots import plt, save


def _outputs(ax_xy, ax_psi, res: Result, title: str) -> None:
    """(X, Y) path against the reference with the event points; psi(t) against its reference."""
    X, Y = res.column("z", "X"), res.column("z", "Y")
    ax_xy.plot(res.y_ref[:, 0], res.y_ref[:, 1], "k--", lw=1, label="reference")
    ax_xy.plot(X, Y, "C0", lw=1.2, label="U-CAT path")
    ev = res.event > 0
    ax_xy.plot(X[ev], Y[ev], "o", ms=4, mfc="none", mec="C3",
               label=f"events ({int(ev.sum())})")
    ax_xy.plot(X[0], Y[0], "ks", ms=5, label="start")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_xlabel("X [m]")
    ax_xy.set_ylabel("Y [m]")
    ax_xy.set_title(title, fontsize=10)
    ax_xy.legend(loc="upper right", fontsize=7)
    ax_psi.plot(res.t, res.column("z", "psi"), "C0", label="psi")
    ax_psi.plot(res.t, res.y_ref[:, 2], "k--", lw=1, label="reference")
    ax_psi.plot(res.t[ev], res.column("z", "psi")[ev], "o", ms=3, mfc="none", mec="C3",
                label="events")
    ax_psi.set_xlabel("time [s]")
    ax_psi.set_ylabel("psi [rad]")
    ax_psi.legend(loc="lower right", fontsize=7)


def fig3(res: Result, path: Path) -> Path:
    """Fig. 3: (a) w1..w3 and their BDO estimates; (b) outputs, estimate sent continuously."""
    fig = plt.figure(figsize=(11, 7.5))
    gs = fig.add_gridspec(2, 3)
    for i, (lab, unit) in enumerate(zip(res.signals["w"].labels, res.signals["w"].units)):
        ax = fig.add_subplot(gs[0, i])
        ax.plot(res.t, res.w[:, i], color="0.6", lw=0.6, label=f"{lab} (true, noisy)")
        ax.plot(res.t, res.w_hat[:, i], "C1", lw=1.2, label=f"{lab} estimate (BDO)")
        ax.axhline(np.mean(res.w[res.t > 5, i]), color="k", ls=":", lw=1, label="mean of w")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{lab} [{unit}]")
        ax.legend(fontsize=7, loc="upper right")
        if i == 1:
            ax.set_title("(a) disturbance (body-frame accelerations) and its estimate")
    _outputs(fig.add_subplot(gs[1, 0:2]), fig.add_subplot(gs[1, 2]), res,
             "(b) estimate sent continuously")
    return save(fig, path)


def fig4(events: Result, none: Result, path: Path) -> Path:
    """Fig. 4: outputs with the estimate sent only at events (a) and with no estimate (b)."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 8.5), gridspec_kw={"width_ratios": [1.3, 1]})
    _outputs(axes[0, 0], axes[0, 1], events, "(a) estimate sent only at event times")
    _outputs(axes[1, 0], axes[1, 1], none, "(b) no disturbance estimate")
    return save(fig, path)


def tracking_errors(results: dict[str, Result], path: Path) -> Path:
    """The three uses of the estimate on one time axis: the distance to the reference
    sqrt((X - Xr)^2 + (Y - Yr)^2) and the heading error psi - psi_r, with each run's events
    marked and its steady RMS (last third) in the legend."""
    fig, (ax_d, ax_p) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for i, (label, res) in enumerate(results.items()):
        err_d = np.hypot(res.column("z", "X") - res.y_ref[:, 0],
                         res.column("z", "Y") - res.y_ref[:, 1])
        err_p = res.column("z", "psi") - res.y_ref[:, 2]
        tail = res.t >= res.t[-1] * 2 / 3
        rms = float(np.sqrt(np.mean(err_d[tail] ** 2))) if tail.any() else float("nan")
        ev = res.event > 0
        ax_d.plot(res.t, err_d, f"C{i}", lw=1.1,
                  label=f"{label}: {int(ev.sum())} events, steady RMS {rms:.3g} m")
        ax_d.plot(res.t[ev], err_d[ev], "o", ms=3, mfc="none", mec=f"C{i}")
        ax_p.plot(res.t, err_p, f"C{i}", lw=1.1, label=label)
    ax_d.set_ylabel("distance to reference [m]")
    ax_d.set_yscale("log")
    ax_d.legend(fontsize=8, loc="upper right")
    ax_d.set_title("U-CAT tracking error: estimate not used / sent at events / sent "
                   "continuously (circles: events)", fontsize=10)
    ax_p.axhline(0.0, color="k", lw=0.6)
    ax_p.set_ylabel("psi - psi_r [rad]")
    ax_p.set_xlabel("time [s]")
    ax_p.legend(fontsize=8, loc="upper right")
    return save(fig, path)
