"""The paper's HVAC controller, eq. (18) with the flatness maps of eq. (21), written as a
user's own function and run with ``mjdob.run(scenario, controller=f)``.

It uses only what a controller may: the nominal parameters (``scenario.params``, not the
true ones), the measured room air x1, the ESO's estimate of the walls x2 and of the load
w, and the reference. Run it to compare with the built-in controller:

    python scripts/function_controller.py [--horizon 3600]

tests/test_function_controller.py checks that the two runs agree within the tolerance
tests/equivalence.py derives.
"""
from __future__ import annotations

import argparse

import numpy as np

import mjdob


def paper_controller(scenario):
    """Eq. (18) for y = x2 (relative degree 2) with the scenario's nominal parameters."""
    p = scenario.params                        # nominal: what the engineer believes
    s1, s2 = scenario.controller.poles         # desired error poles
    q1, q0 = -(s1 + s2), s1 * s2               # (s - s1)(s - s2) = s^2 + q1 s + q0
    use_w = scenario.controller.use_estimate == "continuous"

    def f(t, y, est, reference):
        x1, x2 = y[0], est.x[1]                # room measured, walls from the ESO
        w = est.w[0] if use_w else 0.0
        dy = (x1 - x2) / (p.C2 * p.R)          # y' = x2'
        r = reference.derivatives(t, 2)[:, 0]  # r, r', r''
        v = r[2] - (q0 * (x2 - r[0]) + q1 * (dy - r[1]))
        dx1 = p.C2 * p.R * v + dy              # from x1 = y + C2 R y'
        rest = (x2 - x1) / (p.C1 * p.R) + (p.To - x1) / (p.C1 * p.Ro) + w
        return [(dx1 - rest) / (p.cp / p.C1 * (p.Ts - x1))]   # eq. (21) solved for u
    return f


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=3600.0, help="s (the paper: 86400)")
    args = ap.parse_args(argv)
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), [f"horizon={args.horizon}"])
    built_in = mjdob.run(sc)
    mine = mjdob.run(sc, controller=paper_controller(sc))
    for r, who in ((built_in, "built-in"), (mine, "function")):
        print(f"{who:9s} engine {r.engine:6s} RMS(x2 - r) = "
              f"{r.metrics['rms_tracking_error']['x2']:.6g} degC, "
              f"energy = {r.metrics['control_energy']['u']:.6g} (kg/s)^2 s")
    print(f"max |x2 difference| = {np.max(np.abs(mine.z - built_in.z)):.3g} degC")


if __name__ == "__main__":
    main()
