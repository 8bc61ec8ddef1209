"""HVAC's 3D picture (the ``PlantKind.view`` hook of :mod:`mjdob.plants.hvac`): a room
whose walls and air are coloured by the recorded temperatures."""
from __future__ import annotations

import math
from typing import Callable

import mujoco
import numpy as np

from ..results import Result
from . import overlays as ov
from .scene import Replay, View
from .view import generic_view, time_line


def hvac_view(result: Result, model: mujoco.MjModel | None, qpos_fn: Callable | None,
              speed: float | None = None, fps: float = 30.0, max_frames: int = 1500) -> View:
    """HVAC has no MJCF model: a stand-in room coloured by x1 and x2. A caller's own model
    gets the generic view."""
    if model is not None:
        return generic_view(result, model, qpos_fn, speed, fps, max_frames)
    rep = Replay.build(result, None, None, speed, fps, max_frames)
    r = rep.result
    x1, x2 = r.column("x", "x1")[rep.rows], r.column("x", "x2")[rep.rows]
    # the colour scale spans the planned move too, so a short run is not over-coloured
    ref = r.spec.get("reference", {})
    planned = [float(ref[k]) for k in ("start", "end") if k in ref]
    lo = math.floor(min(np.min(x1), np.min(x2), np.min(r.y_ref), *planned))
    hi = math.ceil(max(np.max(x1), np.max(x2), np.max(r.y_ref), *planned))
    u = r.u[rep.rows, 0]
    u_max = float(r.spec.get("params", {}).get("u_max", np.max(r.u) or 1.0))
    room = ov.Room(x1, x2, lo, hi, u, u_max)
    view = View(rep, [room], focus=np.array([-room.size / 2, room.size / 2 * [1, 1, 2]]),
                has_floor=True)  # the room's own floor: no grid through it
    view.legend += [
        time_line(rep),
        "HVAC has no MJCF model: a stand-in room (5 x 4 x 2.6 m, for the picture only)",
        f"walls: thermal-mass temperature x2; translucent volume: air temperature x1; "
        f"colour blue {lo} degC - pale yellow - red {hi} degC",
        "blue cone at the ceiling: supply-air flow u (length = u / u_max)",
    ]
    view.readouts = [("air x1", "degC", x1), ("walls x2", "degC", x2),
                     ("reference for x2", "degC", r.y_ref[rep.rows, 0]),
                     ("supply air u", "kg/h", u * 3600.0)]
    view.probes = ["mjdob/room/air", "mjdob/room/wall_n"]
    view.trace = lambda res: temperature_curve(res, room, lo, hi)
    view.trace_words = (f"air temperature x1 against time on a board above the back wall: "
                        f"left edge t = 0, right edge the horizon; bottom {lo} degC, top "
                        f"{hi} degC")
    sx, sy, sz = room.size
    view.trace_board = (np.array([0.0, sy / 2 + 0.1, sz + BOARD_GAP + BOARD_H / 2]),
                        np.array([sx + 0.2, 0.02, BOARD_H + 0.2]))
    return view


#: the ghost board above the back wall: its gap above the wall and its height, m
BOARD_GAP, BOARD_H = 0.3, 2.0


def temperature_curve(res: Result, room: ov.Room, lo: float, hi: float) -> np.ndarray:
    """A run's air temperature x1 as a line on the board above the room's back wall: time
    across (its whole horizon over the wall's width), temperature up (``lo`` at the
    board's bottom, ``hi`` at its top)."""
    sx, sy, sz = room.size
    t = res.t - res.t[0]
    span = float(t[-1]) if t.size and t[-1] > 0 else 1.0
    height = np.clip((res.column("x", "x1") - lo) / (hi - lo), 0.0, 1.0) * BOARD_H
    return np.stack([-sx / 2 + sx * t / span, np.full(t.size, sy / 2 + 0.08),
                     sz + BOARD_GAP + height], axis=1)
