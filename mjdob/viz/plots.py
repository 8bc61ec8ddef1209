"""Figures like the paper's, as PNG files (matplotlib, headless)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..results import Result  # noqa: E402

HOUR = 3600.0


def save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def hvac_figure(with_dob: Result, without: Result, path: Path) -> Path:
    """Fig. 1: (a) load w and its ESO estimate; (b) x1, x2 with and without the estimate."""
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    t = with_dob.t / HOUR
    w = with_dob.column("w", "w") * HOUR
    w_hat = with_dob.column("w_hat", "w") * HOUR
    a.plot(t, w, "k", label="w (true)")
    a.plot(t, w_hat, "C1--", label="w estimate (ESO)")
    # The ESO peaks far beyond the load right after t = 0 and the 12-h step (x2 is only
    # weakly observable, so the poles need large gains); keep the load itself readable.
    span = w.max() - w.min()
    a.set_ylim(w.min() - 0.6 * span - 1, w.max() + 0.6 * span + 1)
    a.text(0.01, 0.04, f"estimate peaks: {w_hat.max():.0f} / {w_hat.min():.0f} K/h "
           "(observer peaking, clipped)", transform=a.transAxes, fontsize=8)
    a.set_ylabel("thermal load [K/h]")
    a.set_title("(a) disturbance and its estimate")
    a.legend(loc="upper left")
    tn = without.t / HOUR
    b.plot(t, with_dob.column("x", "x1"), "C0", label="x1 room air, with estimate")
    b.plot(t, with_dob.column("x", "x2"), "C1", label="x2 walls, with estimate")
    b.plot(tn, without.column("x", "x1"), "C0:", label="x1, without estimate")
    b.plot(tn, without.column("x", "x2"), "C1:", label="x2, without estimate")
    b.plot(t, with_dob.y_ref[:, 0], "k--", lw=1, label="reference for x2")
    b.set_xlabel("time [h]")
    b.set_ylabel("temperature [°C]")
    b.set_title("(b) states with and without the disturbance estimate")
    b.legend(loc="best", fontsize=8)
    return save(fig, path)
