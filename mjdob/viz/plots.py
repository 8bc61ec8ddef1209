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
    a.plot(t, with_dob.column("w", "w") * HOUR, "k", label="w (true)")
    a.plot(t, with_dob.column("w_hat", "w") * HOUR, "C1--", label="w estimate (ESO)")
    a.set_ylabel("thermal load [K/h]")
    a.set_title("(a) disturbance and its estimate")
    a.legend(loc="best")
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
