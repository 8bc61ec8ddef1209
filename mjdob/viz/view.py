"""3D views of a recorded run: the generic layers of any MJCF plant, the per-plant hook,
the offline HTML recording and (re-exported) the live meshcat viewer.

Everything here reads only the MJCF model (through ``PlantKind.scene``), ``MjData`` it
poses itself, and the :class:`~mjdob.results.Result` (arrays, signal labels, spec dict) —
so a ``result.npz`` loaded with ``Result.load`` replays exactly like a fresh run.

A plant kind chooses its own layers through ``PlantKind.view(result, model, qpos_fn,
speed, fps, max_frames) -> View`` (e.g. :mod:`mjdob.viz.view_ucat`), built from the
helpers below; a plant without a hook gets :func:`generic_view`.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from ..registry import PLANTS, plant_kind
from ..results import Result
from . import overlays as ov
from .live import LiveServer, play_live, serve  # the live viewer, re-exported
from .numbers import plain_number
from .recorder import html_page, offline_visualizer, write_page
from .scene import AnimationSink, ModelLayer, Replay, View, moving_bodies, world_points

__all__ = ["LiveServer", "View", "add_events", "add_force_arrow", "build_view",
           "generic_overlays", "generic_view", "html_for_result", "model_view", "nice_down",
           "play_live", "record", "reproduce_views", "serve", "time_line", "write_html"]


# ---- building a view --------------------------------------------------------------------
def load_scene_model(kind) -> mujoco.MjModel:
    from ..paths import model_path
    return mujoco.MjModel.from_xml_path(str(model_path(*kind.scene)))


def build_view(result: Result, speed: float | None = None, fps: float = 30.0,
               max_frames: int = 1500, model: mujoco.MjModel | None = None,
               qpos_fn: Callable | None = None) -> View:
    """The view of ``result``: the plant's MJCF model (or its own picture) and overlays.

    ``model`` / ``qpos_fn`` default to the plant kind's scene and ``qpos_from_result``;
    passing them replays any MJCF model (tests use a fixture with every geom type). A plant
    kind with a ``view`` hook draws its own layers; any other gets :func:`generic_view`.
    """
    plant = result.spec.get("plant", "")
    if model is None:
        kind = plant_kind(plant)
        if kind.scene is not None:
            model = load_scene_model(kind)
            qpos_fn = kind.qpos_from_result
    else:
        kind = PLANTS.get(plant)   # a caller's own model may replay any result
    if kind is not None and kind.view is not None:
        return kind.view(result, model, qpos_fn, speed, fps, max_frames)
    return generic_view(result, model, qpos_fn, speed, fps, max_frames)


def generic_view(result: Result, model: mujoco.MjModel | None, qpos_fn: Callable | None,
                 speed: float | None = None, fps: float = 30.0,
                 max_frames: int = 1500) -> View:
    """Any MJCF plant: the model as recorded, the travelled path, the injected force and
    the controller's events; without a model, an empty view saying so."""
    rep = Replay.build(result, model, qpos_fn, speed, fps, max_frames)
    if model is None:
        return View(rep, legend=[_no_model(result.spec.get("plant", ""))])
    view = model_view(rep)
    generic_overlays(view)
    return view


def _no_model(plant: str) -> str:
    return f"plant {plant!r} has no MJCF scene and no 3D picture"


def model_view(rep: Replay) -> View:
    """The MJCF model as recorded, framed on what moves, with the time line in the legend."""
    layer = ModelLayer(rep)
    m = rep.model
    # frame what moves (the vehicle, the rotor), not the tank or the floor
    focus = world_points(m, rep.body_T, bodies=moving_bodies(m) or None)
    if focus.size == 0:
        focus = world_points(m, rep.body_T)
    view = View(rep, [layer], focus=focus,
                has_floor=bool(np.any(m.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)))
    view.legend.append(time_line(rep))
    return view


def time_line(rep: Replay) -> str:
    """Legend line: run name, recorded span, frames, and the failure if it failed."""
    r = rep.result
    status = "" if r.status == "ok" else f" — run FAILED: {r.failure}"
    span = float(r.t[-1] - r.t[0]) if r.t.size else 0.0
    hours = f" ({plain_number(span / 3600)} h)" if span >= 7200 else ""
    return (f"{r.name or 'run'}: {plain_number(span, 4)} s{hours} recorded, "
            f"{rep.rows.size} frames{status}")


def body_id(model: mujoco.MjModel, name: str) -> int:
    """Body index of ``name`` (-1 when the model has no such body)."""
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)


def root_moving_body(model: mujoco.MjModel) -> int:
    """The first moving body attached to the world (-1: nothing moves)."""
    movers = [b for b in moving_bodies(model) if model.body_parentid[b] == 0]
    return movers[0] if movers else -1


def force_columns(result: Result) -> np.ndarray | None:
    """World-frame force (T, 3) from the injected disturbance's columns in N, if any."""
    sig = result.signals.get("d")
    if sig is None:
        return None
    idx = [i for i, u in enumerate(sig.units) if u == "N"][:3]
    if not idx:
        return None
    F = np.zeros((result.t.size, 3))
    F[:, :len(idx)] = result.d[:, idx]
    return F


def add_force_arrow(view: View, body: int, size: float, where: str = "",
                    lift: float = 0.0) -> float | None:
    """Arrow of the injected force at ``body``, scaled so the largest is ``size`` m long;
    returns its m per N (None: no force to draw)."""
    rep = view.replay
    F = force_columns(rep.result)
    if F is None or body < 0:
        return None
    F = F[rep.rows]
    peak = float(np.max(np.linalg.norm(F, axis=1)))
    if not np.isfinite(peak) or peak <= 0:
        return None
    k = nice_down(size / peak)  # m per N: the largest force is about `size` long
    origins = rep.body_T[:, body, :3, 3] + [0.0, 0.0, lift]
    view.layers.append(ov.ForceArrow("force", origins, F, k, radius=size * 0.025))
    view.legend.append(f"red arrow: injected disturbance force{where}, "
                       f"{plain_number(k)} m per N (largest {plain_number(peak)} N)")
    view.readouts.append(("|force|", "N", np.linalg.norm(F, axis=1)))
    view.probes.append(f"{ov.ROOT}/overlay/force/shaft")
    return k


def add_estimate_arrow(view: View, origins: np.ndarray, F_hat: np.ndarray, k: float,
                       radius: float, how: str) -> None:
    """The observer's estimate as a blue force arrow beside the red injected one, at the
    same ``k`` m per N, so that their lengths and directions compare directly."""
    view.layers.append(ov.ForceArrow("estimate", origins, F_hat, k, radius=radius,
                                     rgb_hex=ESTIMATE_RGB))
    view.legend.append(f"blue arrow: the observer's estimate w-hat as a force ({how}), "
                       f"same {plain_number(k)} m per N")
    view.readouts.append(("|estimate|", "N", np.linalg.norm(F_hat, axis=1)))
    view.probes.append(f"{ov.ROOT}/overlay/estimate/shaft")


#: the estimate's arrow (the disturbance's is red)
ESTIMATE_RGB = 0x1F77B4


def add_events(view: View, body: int, radius: float, offset=(0.0, 0.0, 0.0),
               where: str = "") -> None:
    """Dots where ``body`` was when the controller replanned (``event`` ticks)."""
    rep = view.replay
    ev = np.flatnonzero(rep.result.event > 0)
    if ev.size == 0 or body < 0:
        return
    frames = np.searchsorted(rep.rows, ev)
    frames = np.clip(frames, 0, rep.rows.size - 1)
    pos = rep.body_T[frames, body, :3, 3] + np.asarray(offset)
    layer = ov.EventMarks(rep, pos, frames, radius)
    view.layers.append(layer)
    more = f" ({layer.dropped} more not drawn)" if layer.dropped else ""
    view.legend.append(f"purple dots{where}: {ev.size} events (controller replanned){more}")


def generic_overlays(view: View) -> None:
    """Travelled path (if it moved visibly), force arrow and event dots on the root body."""
    rep = view.replay
    b = root_moving_body(rep.model)
    if b < 0:
        return
    pos = rep.body_T[:, b, :3, 3]
    size = float(np.ptp(view.focus, axis=0).max()) if view.focus.size else 1.0
    if np.ptp(pos, axis=0).max() > 0.05 * size:
        view.layers.append(ov.Trail(rep, pos))
        view.legend.append("orange line: travelled path")
    add_force_arrow(view, b, 0.3 * size)
    add_events(view, b, 0.01 * size)


def nice_down(x: float) -> float:
    """The largest of 1, 2, 5 x 10^k not above ``x``."""
    if x <= 0:
        return x
    e = math.floor(math.log10(x))
    for m in (5, 2, 1):
        if m * 10**e <= x:
            return m * 10**e
    return 10**e


# ---- recording --------------------------------------------------------------------------
def record(view: View) -> tuple:
    """Draw ``view`` into an offline visualizer and key every frame into one animation."""
    vis, win = offline_visualizer()
    view.draw(vis)
    rep = view.replay
    sink = AnimationSink(rep.fps)
    t = rep.times
    for i in range(rep.rows.size):
        # keyed at the recorded time of the row shown (rows sit on the tick grid)
        sink.frame = float((t[i] - t[0]) / rep.speed * rep.fps)
        view.update(sink, i)
    vis.set_animation(sink.anim, play=True, repetitions=1)
    return vis, win


def write_html(view: View, path: str | Path, title: str | None = None) -> Path:
    """One self-contained HTML file that plays the whole run offline."""
    _, win = record(view)
    rep = view.replay
    title = title or f"mjdob: {rep.result.name or 'run'}"
    page = html_page(win, title, view.legend + [
        "drag: rotate, scroll: zoom; Open Controls > Animations: play, pause, scrub, speed"],
        t0=float(rep.result.t[0]) if rep.result.t.size else 0.0, speed=rep.speed,
        fps=rep.fps, readouts=view.readouts, probes=view.probes)
    return write_page(path, page)


def html_for_result(result: Result, path: str | Path, speed: float | None = None) -> Path:
    return write_html(build_view(result, speed=speed), path)


def reproduce_views(results: dict, out_dir: Path, quiet: bool = False) -> list[Path]:
    """``mjdob reproduce`` hook: ``out_dir/NAME/view.html`` for every result."""
    written = []
    for name, res in results.items():
        if res.t.size < 2:
            continue
        path = html_for_result(res, Path(out_dir) / name / "view.html")
        if not quiet:
            print(f"wrote {path}")
        written.append(path)
    return written
