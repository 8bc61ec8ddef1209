"""U-CAT's 3D layers (the ``PlantKind.view`` hook of :mod:`mjdob.plants.ucat`): the hull
as recorded, the reference path, the travelled path, the injected force and the events."""
from __future__ import annotations

from typing import Callable

import mujoco
import numpy as np

from ..results import Result
from . import overlays as ov
from .scene import Replay, View
from .view import (add_estimate_arrow, add_events, add_force_arrow, body_id,
                   generic_overlays, generic_view, model_view)

HULL_BODY = "hull"


def ucat_view(result: Result, model: mujoco.MjModel | None, qpos_fn: Callable | None,
              speed: float | None = None, fps: float = 30.0, max_frames: int = 1500) -> View:
    """The U-CAT replay with its overlays; without a model, the generic (empty) view."""
    if model is None:
        return generic_view(result, model, qpos_fn, speed, fps, max_frames)
    view = model_view(Replay.build(result, model, qpos_fn, speed, fps, max_frames))
    ucat_overlays(view)
    return view


def ucat_overlays(view: View) -> None:
    """Reference path (X, Y), hull trail, force arrow, events, distance readout."""
    rep, r = view.replay, view.replay.result
    b = body_id(rep.model, HULL_BODY)
    if b < 0:
        return generic_overlays(view)
    pos = rep.body_T[:, b, :3, 3]
    z = float(pos[0, 2])
    ref = r.y_ref
    labels = r.signals["y_ref"].labels
    if "X" in labels and "Y" in labels:
        pts = np.stack([ref[:, labels.index("X")], ref[:, labels.index("Y")],
                        np.full(len(ref), z)], axis=1)
        view.layers.append(ov.StaticPath("reference", pts[::max(1, len(pts) // 2000)],
                                         0x2CA02C))
        view.legend.append("green line: reference path (X, Y)")
        view.focus = np.concatenate([view.focus, pts])
    view.layers.append(ov.Trail(rep, pos))
    view.legend.append("orange line: travelled path of the hull")
    view.trace = lambda res: np.stack([res.column("x", "X"), res.column("x", "Y"),
                                       np.full(res.t.size, z)], axis=1)
    view.trace_words = "hull paths (X, Y)"
    k = add_force_arrow(view, b, 1.0, " (Fx, Fy on the hull, drawn 0.2 m above it)", lift=0.2)
    F_hat = estimate_force(r, rep.rows)
    if k is not None and F_hat is not None:
        add_estimate_arrow(view, pos + [0.0, 0.0, 0.35], F_hat, k, 0.025,
                           "R(psi) diag(m11, m22) (w1_hat, w2_hat), nominal masses; "
                           "0.35 m above the hull")
    add_events(view, b, 0.04, offset=(0, 0, 0.2), where=" (0.2 m above the hull's place)")
    g = mujoco.mj_name2id(rep.model, mujoco.mjtObj.mjOBJ_GEOM, HULL_BODY)
    if g >= 0:
        dims = " x ".join(f"{2 * s:.2g}" for s in rep.model.geom_size[g])
        view.legend.append(f"yellow: U-CAT hull ({dims} m)")
    if "X" in labels and "Y" in labels:
        err = np.hypot(r.column("z", "X") - ref[:, labels.index("X")],
                       r.column("z", "Y") - ref[:, labels.index("Y")])[rep.rows]
        view.readouts.append(("distance to reference", "m", err))
    view.readouts.append(("events so far", "", np.cumsum(r.event)[rep.rows]))


def estimate_force(r: Result, rows: np.ndarray) -> np.ndarray | None:
    """The estimate of eq. (28)'s body-frame accelerations (w1_hat, w2_hat) as the world
    force that would cause them under the nominal model: R(psi) diag(m11, m22) w_hat,
    m11 = m + a11, m22 = m + a22 (the scenario's nominal parameters), (T, 3) N."""
    w = r.signals.get("w_hat")
    if w is None or len(w.labels) < 2 or r.w_hat.shape[0] != r.t.size:
        return None
    p = r.spec.get("params", {})
    if not all(k in p for k in ("m", "a11", "a22")):
        return None
    m11, m22 = p["m"] + p["a11"], p["m"] + p["a22"]
    psi = r.column("x", "psi")[rows]
    bx, by = m11 * r.w_hat[rows, 0], m22 * r.w_hat[rows, 1]
    c, s = np.cos(psi), np.sin(psi)
    return np.stack([c * bx - s * by, s * bx + c * by, np.zeros(rows.size)], axis=1)
