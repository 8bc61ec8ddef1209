"""3D views of a recorded run: which layers each plant gets, the offline HTML recording
and the live meshcat viewer.

Everything here reads only the MJCF model (through ``PlantKind.scene``), ``MjData`` it
poses itself, and the :class:`~mjdob.results.Result` (arrays, signal labels, spec dict) —
so a ``result.npz`` loaded with ``Result.load`` replays exactly like a fresh run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from ..results import Result
from . import overlays as ov
from .recorder import frame_camera, html_page, offline_visualizer, write_page
from .scene import AnimationSink, ModelLayer, Replay, moving_bodies, world_points

HULL_BODY = "hull"
#: default playback speed of AMB runs (slow motion: its transients last milliseconds)
AMB_SPEED = 0.1


@dataclass
class View:
    """The layers of one replay, the legend lines and the points the camera frames."""

    replay: Replay
    layers: list = field(default_factory=list)
    legend: list[str] = field(default_factory=list)
    focus: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    has_floor: bool = False
    #: values shown under the legend of a recording, per frame: (label, unit, values)
    readouts: list = field(default_factory=list)

    def draw(self, vis) -> None:
        for layer in self.layers:
            layer.draw(vis)
        frame_camera(vis, self.focus, hide_grid=self.has_floor)

    def update(self, sink, i: int) -> None:
        for layer in self.layers:
            layer.update(sink, i)


# ---- building a view --------------------------------------------------------------------
def load_scene_model(kind) -> mujoco.MjModel:
    from ..paths import model_path
    return mujoco.MjModel.from_xml_path(str(model_path(*kind.scene)))


def build_view(result: Result, speed: float | None = None, fps: float = 30.0,
               max_frames: int = 1500, model: mujoco.MjModel | None = None,
               qpos_fn: Callable | None = None) -> View:
    """The view of ``result``: the plant's MJCF model (or, for HVAC, a room) and overlays.

    ``model`` / ``qpos_fn`` default to the plant kind's scene and ``qpos_from_result``;
    passing them replays any MJCF model (tests use a fixture with every geom type).
    """
    plant = result.spec.get("plant", "")
    if model is None:
        from ..registry import plant_kind
        kind = plant_kind(plant)
        if kind.scene is not None:
            model = load_scene_model(kind)
            qpos_fn = kind.qpos_from_result
    if plant == "amb" and model is not None:
        return _amb_view(result, model, qpos_fn, speed, fps, max_frames)
    rep = Replay.build(result, model, qpos_fn, speed, fps, max_frames)
    if model is None:
        return _hvac_view(rep) if plant == "hvac" else View(rep, legend=[_no_model(plant)])
    view = _model_view(rep)
    if plant == "ucat":
        _ucat_overlays(view)
    else:
        _generic_overlays(view)
    return view


def _no_model(plant: str) -> str:
    return f"plant {plant!r} has no MJCF scene and no 3D picture"


def _model_view(rep: Replay) -> View:
    layer = ModelLayer(rep)
    m = rep.model
    # frame what moves (the vehicle, the rotor), not the tank or the floor
    focus = world_points(m, rep.body_T, bodies=moving_bodies(m) or None)
    if focus.size == 0:
        focus = world_points(m, rep.body_T)
    view = View(rep, [layer], focus=focus,
                has_floor=bool(np.any(m.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)))
    view.legend.append(_time_line(rep))
    return view


def _time_line(rep: Replay) -> str:
    r = rep.result
    status = "" if r.status == "ok" else f" — run FAILED: {r.failure}"
    span = float(r.t[-1] - r.t[0]) if r.t.size else 0.0
    hours = f" ({span / 3600:.3g} h)" if span >= 7200 else ""
    return f"{r.name or 'run'}: {span:.4g} s{hours} recorded, {rep.rows.size} frames{status}"


def _body(model: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)


def _root_moving_body(model: mujoco.MjModel) -> int:
    movers = [b for b in moving_bodies(model) if model.body_parentid[b] == 0]
    return movers[0] if movers else -1


def _force_columns(result: Result) -> np.ndarray | None:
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


def _add_force_arrow(view: View, body: int, size: float, where: str = "",
                     lift: float = 0.0) -> None:
    rep = view.replay
    F = _force_columns(rep.result)
    if F is None or body < 0:
        return
    F = F[rep.rows]
    peak = float(np.max(np.linalg.norm(F, axis=1)))
    if not np.isfinite(peak) or peak <= 0:
        return
    k = nice_down(size / peak)  # m per N: the largest force is about `size` long
    origins = rep.body_T[:, body, :3, 3] + [0.0, 0.0, lift]
    view.layers.append(ov.ForceArrow("force", origins, F, k, radius=size * 0.025))
    view.legend.append(f"red arrow: injected disturbance force{where}, {k:.3g} m per N "
                       f"(largest {peak:.3g} N)")


def _add_events(view: View, body: int, radius: float, offset=(0.0, 0.0, 0.0),
                where: str = "") -> None:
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


def _generic_overlays(view: View) -> None:
    rep = view.replay
    b = _root_moving_body(rep.model)
    if b < 0:
        return
    pos = rep.body_T[:, b, :3, 3]
    size = float(np.ptp(view.focus, axis=0).max()) if view.focus.size else 1.0
    if np.ptp(pos, axis=0).max() > 0.05 * size:
        view.layers.append(ov.Trail(rep, pos))
        view.legend.append("orange line: travelled path")
    _add_force_arrow(view, b, 0.3 * size)
    _add_events(view, b, 0.01 * size)


def _ucat_overlays(view: View) -> None:
    rep, r = view.replay, view.replay.result
    b = _body(rep.model, HULL_BODY)
    if b < 0:
        return _generic_overlays(view)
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
    _add_force_arrow(view, b, 1.0, " (Fx, Fy on the hull, drawn 0.2 m above it)", lift=0.2)
    _add_events(view, b, 0.04, offset=(0, 0, 0.2), where=" (0.2 m above the hull's place)")
    g = mujoco.mj_name2id(rep.model, mujoco.mjtObj.mjOBJ_GEOM, HULL_BODY)
    if g >= 0:
        dims = " x ".join(f"{2 * s:.2g}" for s in rep.model.geom_size[g])
        view.legend.append(f"yellow: U-CAT hull ({dims} m)")
    if "X" in labels and "Y" in labels:
        err = np.hypot(r.column("z", "X") - ref[:, labels.index("X")],
                       r.column("z", "Y") - ref[:, labels.index("Y")])[rep.rows]
        view.readouts.append(("distance to reference", "m", err))
    view.readouts.append(("events so far", "", np.cumsum(r.event)[rep.rows]))


# ---- AMB: magnified rotor motion --------------------------------------------------------
def nice_down(x: float) -> float:
    """The largest of 1, 2, 5 x 10^k not above ``x``."""
    if x <= 0:
        return x
    e = math.floor(math.log10(x))
    for m in (5, 2, 1):
        if m * 10**e <= x:
            return m * 10**e
    return 10**e


def _amb_view(result: Result, model, qpos_fn, speed, fps, max_frames) -> View:
    """The bearing at true size, plus a gauge in front of it: the rotor displacement x1
    times a gain G (stated in the legend and in the scene) between red blocks at
    G x clearance (the touchdown bearings), with the force arrow riding on the cursor."""
    clearance = float(result.spec.get("params", {}).get("clearance", 2e-4))
    gain = nice_down(0.1 / clearance)  # clearance drawn 10 cm (at most)
    # the interesting motion lasts tens of milliseconds: slow motion unless asked
    rep = Replay.build(result, model, qpos_fn, speed or AMB_SPEED, fps, max_frames)
    view = _model_view(rep)
    x1 = result.column("x", "x1")[rep.rows]
    rotor = _body(model, "rotor")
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
    F = _force_columns(result)
    if F is not None:
        view.readouts.append(("force", "N", F[rep.rows, 0]))
    if F is not None and np.max(np.abs(F)) > 0:
        F = F[rep.rows]
        peak = float(np.max(np.linalg.norm(F, axis=1)))
        k = nice_down(0.08 / peak)
        origins = centre + np.stack([gain * x1, np.zeros_like(x1), np.full_like(x1, 0.025)], 1)
        view.layers.append(ov.ForceArrow("force", origins, F, k, radius=0.003))
        view.legend.append(f"red arrow on the cursor: injected radial force on the rotor, "
                           f"{k:.3g} m per N (largest {peak:.3g} N)")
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


# ---- HVAC: a room coloured by temperature -----------------------------------------------
def _hvac_view(rep: Replay) -> View:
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
        _time_line(rep),
        "HVAC has no MJCF model: a stand-in room (5 x 4 x 2.6 m, for the picture only)",
        f"walls: thermal-mass temperature x2; translucent volume: air temperature x1; "
        f"colour blue {lo} degC - pale yellow - red {hi} degC",
        "blue cone at the ceiling: supply-air flow u (length = u / u_max)",
    ]
    view.readouts = [("air x1", "degC", x1), ("walls x2", "degC", x2),
                     ("reference for x2", "degC", r.y_ref[rep.rows, 0]),
                     ("supply air u", "kg/h", u * 3600.0)]
    return view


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
        fps=rep.fps, readouts=view.readouts)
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


# the live viewer lives in .live; re-exported for callers of this module
from .live import LiveServer, play_live, serve  # noqa: E402,F401
