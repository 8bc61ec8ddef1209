"""Fig. 2 of the paper (AMB, Sec. 4.2) as a PNG (matplotlib, headless)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..results import Result  # noqa: E402
from .plots import save  # noqa: E402


def _touchdowns(res: Result) -> int:
    return int(res.column("extra", "touchdowns")[-1]) if len(res.t) else 0


def amb_figure(with_dob: Result, without: Result, path: Path) -> Path:
    """Fig. 2: (a) w, w' and their BDO (27) estimates; (b) x1..x4 with and without the
    estimate in controller (25)-(26). The clearance of the touchdown bearings is drawn in
    the x1 panel."""
    fig = plt.figure(figsize=(10, 9))
    grid = fig.add_gridspec(4, 2)
    t = with_dob.t
    w = with_dob.column("w", "w")
    if np.array_equal(w, with_dob.column("d", "Fx")):
        w_dot, dot_label = with_dob.column("d_dot", "d(Fx)/dt"), "w' (true)"
    else:  # w has a part the physics makes (mass unbalance): no analytic derivative
        w_dot, dot_label = np.gradient(w, t), "w' (true, differentiated)"
    a1, a2 = fig.add_subplot(grid[0:2, 0]), fig.add_subplot(grid[2:4, 0])
    a1.plot(t, w, "k", label="w (true)")
    a1.plot(t, with_dob.w_hat[:, 0], "C1--", label="w estimate (BDO)")
    a1.set_ylabel("w [N]")
    a1.set_title("(a) disturbance, its derivative and their estimates")
    a1.legend(loc="upper right", fontsize=8)
    a2.plot(t, w_dot, "k", label=dot_label)
    a2.plot(t, with_dob.w_hat[:, 1], "C1--", label="w' estimate (BDO)")
    a2.set_ylabel("w' [N/s]")
    a2.set_xlabel("time [s]")
    a2.legend(loc="upper right", fontsize=8)
    tn = without.t
    clearance = with_dob.spec["params"].get("clearance", 2e-4)
    scales = (1e6, 1e3, 1e3, 1e3)
    units = ("x1 [um]", "x2 [mm/s]", "x3 [mWb]", "x4 [mWb]")
    for i in range(4):
        ax = fig.add_subplot(grid[i, 1])
        ax.plot(t, with_dob.x[:, i] * scales[i], "C0", lw=1, label="with estimate")
        ax.plot(tn, without.x[:, i] * scales[i], "C3:", lw=1, label="without estimate")
        ax.set_ylabel(units[i])
        if i == 0:
            for s in (-1, 1):
                ax.axhline(s * clearance * 1e6, color="0.5", lw=0.8, ls="--")
            ax.set_title(f"(b) states; touchdowns: {_touchdowns(with_dob)} with, "
                         f"{_touchdowns(without)} without estimate", fontsize=10)
            ax.legend(loc="upper right", fontsize=8)
        if i == 3:
            ax.set_xlabel("time [s]")
    for res, name in ((with_dob, "with"), (without, "without")):
        if not res.ok:
            fig.text(0.01, 0.005 if name == "with" else 0.02,
                     f"run {name} estimate failed: {res.failure}", fontsize=7, color="r")
    return save(fig, path)
