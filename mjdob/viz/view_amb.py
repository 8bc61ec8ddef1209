"""AMB's 3D layers (the ``PlantKind.view`` hook of :mod:`mjdob.plants.amb`): the bearing
at true size and a gauge magnifying the micrometre rotor motion x1."""
from __future__ import annotations

from typing import Callable

import mujoco
import numpy as np

from ..results import Result
from . import overlays as ov
from .numbers import plain_number
from .scene import Replay, View
from .view import add_estimate_arrow, body_id, force_columns, generic_view, model_view, nice_down

#: default playback speed of AMB runs (slow motion: its transients last milliseconds)
AMB_SPEED = 0.1


def amb_view(result: Result, model: mujoco.MjModel | None, qpos_fn: Callable | None,
             speed: float | None = None, fps: float = 30.0, max_frames: int = 1500) -> View:
    """The bearing at true size, plus a gauge in front of it: the rotor displacement x1
    times a gain G (stated in the legend and in the scene) between red blocks at
    G x clearance (the touchdown bearings), with the force arrow riding on the cursor.
    Without a model: the generic (empty) view."""
    if model is None:
        return generic_view(result, model, qpos_fn, speed, fps, max_frames)
    clearance = float(result.spec.get("params", {}).get("clearance", 2e-4))
    gain = nice_down(0.1 / clearance)  # clearance drawn 10 cm (at most)
    # the interesting motion lasts tens of milliseconds: slow motion unless asked
    rep = Replay.build(result, model, qpos_fn, speed or AMB_SPEED, fps, max_frames)
    view = model_view(rep)
    x1 = result.column("x", "x1")[rep.rows]
    rotor = body_id(model, "rotor")
    z = float(rep.body_T[0, rotor, 2, 3]) if rotor >= 0 else 0.0
    centre = np.array([0.0, -0.2, z])
    view.layers.append(ov.Gauge("gauge", centre, gain * x1, gain * clearance))
    touch = _touchdown_frames(result, rep.rows)
    if touch.size:
        pos = centre + np.stack([gain * x1[touch], np.zeros(touch.size),
                                 np.full(touch.size, 0.02)], 1)
        view.layers.append(ov.EventMarks(rep, pos, touch, 0.006, rgb_hex=0xD62728))
    view.layers.append(ov.Label("gain", f"rotor x1 x {gain:g}", centre + [0, 0, 0.06], 0.16))
    view.readouts = [("x1", "um", result.column("x", "x1")[rep.rows] * 1e6)]
    view.legend += [
        f"gauge in front of the bearing: rotor displacement x1 MAGNIFIED {gain:g} times "
        f"(orange cursor); the rotor itself is drawn at true size (micrometres)",
        f"red blocks: touchdown bearings at x1 = +-{clearance * 1e3:.3g} mm "
        f"(drawn at +-{gain * clearance * 1e3:.3g} mm); green tick: x1 = 0",
        f"peak |x1| = {np.max(np.abs(result.column('x', 'x1'))) * 1e6:.3g} um; "
        f"{touch.size} touchdown(s) marked red on the gauge",
    ]
    F = force_columns(result)
    if F is not None:
        view.readouts.append(("force", "N", F[rep.rows, 0]))
    w = result.signals.get("w_hat")
    if w is not None and w.units and w.units[0] == "N" and result.w_hat.shape[0] == result.t.size:
        view.readouts.append(("estimate", "N", result.w_hat[rep.rows, 0]))
    F = F[rep.rows] if F is not None else None
    # the peak over the frames shown (a short run may show only rows of zero force)
    peak = float(np.max(np.linalg.norm(F, axis=1))) if F is not None and len(F) else 0.0
    if np.isfinite(peak) and peak > 0:
        k = nice_down(0.08 / peak)
        origins = centre + np.stack([gain * x1, np.zeros_like(x1), np.full_like(x1, 0.025)], 1)
        view.layers.append(ov.ForceArrow("force", origins, F, k, radius=0.003))
        view.legend.append(f"red arrow on the cursor: injected radial force on the rotor, "
                           f"{plain_number(k)} m per N (largest {plain_number(peak)} N)")
        view.probes.append("mjdob/overlay/force/shaft")
        w = result.signals.get("w_hat")
        if w is not None and w.units and w.units[0] == "N" and \
                result.w_hat.shape[0] == result.t.size:
            F_hat = np.zeros_like(F)
            F_hat[:, 0] = result.w_hat[rep.rows, 0]
            add_estimate_arrow(view, origins + [0.0, 0.0, 0.012], F_hat, k, 0.003,
                               f"the BDO's {w.labels[0]}, 12 mm above the red one")
    # ghost runs: the orbit (x1, x1') on the gauge, x1' scaled so the nominal's is 5 cm
    v_peak = float(np.max(np.abs(result.column("x", "x2")))) or 1.0
    s_v = nice_down(0.05 / v_peak)
    view.trace = lambda res: centre + np.stack(
        [gain * res.column("x", "x1"), np.zeros(res.t.size), s_v * res.column("x", "x2")], 1)
    view.trace_words = (f"rotor orbits on the gauge: x1 x {plain_number(gain)} across, "
                        f"x1' x {plain_number(s_v)} s up")
    # frame the bearing plane and the gauge, not the whole 0.6 m shaft
    view.focus = np.array([[-0.13, -0.25, z - 0.1], [0.13, 0.12, z + 0.1]])
    return view


def _touchdown_frames(result: Result, rows: np.ndarray) -> np.ndarray:
    labels = result.signals["extra"].labels
    if "contact" not in labels:
        return np.zeros(0, dtype=int)
    c = result.column("extra", "contact") > 0.5
    starts = np.flatnonzero(c & ~np.concatenate([[False], c[:-1]]))
    return np.unique(np.clip(np.searchsorted(rows, starts), 0, rows.size - 1))
