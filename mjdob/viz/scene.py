"""Replaying a recorded run in meshcat: poses from (MjModel, MjData, Result) only.

:class:`Replay` picks the frames to show, poses the MJCF model from each recorded row
(``PlantKind.qpos_from_result`` -> ``qpos`` -> ``mj_kinematics``) and keeps the body
transforms. Layers draw into a meshcat ``Visualizer`` once (:meth:`Layer.draw`) and then
move per frame through a *sink* (:class:`LiveSink` sends to a running viewer,
:class:`AnimationSink` writes keyframes of a ``meshcat.animation.Animation``), so the live
view and the offline HTML recording share every line of drawing code.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import meshcat.geometry as mg
import mujoco
import numpy as np
from meshcat.animation import Animation, AnimationFrameVisualizer
from meshcat.path import Path as MPath

from ..results import Result
from . import geometry as geo
from .recorder import frame_camera

ROOT = "mjdob"


# ---- frames -----------------------------------------------------------------------------
def pick_frames(t: np.ndarray, speed: float, fps: float, max_frames: int) -> np.ndarray:
    """Row indices of ``t`` to show at ``fps`` frames per second of playback at ``speed``
    (simulated seconds per wall-clock second), at most ``max_frames`` (then fps drops)."""
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=int)
    span = t[-1] - t[0]
    n = int(np.floor(span / speed * fps)) + 1
    n = max(1, min(n, max_frames, t.size))
    wanted = t[0] + np.linspace(0.0, span, n)
    return np.clip(np.searchsorted(t, wanted - 1e-12), 0, t.size - 1)


def default_speed(duration: float, longest: float = 60.0) -> float:
    """Real time, unless the run would take more than ``longest`` seconds to watch."""
    return 1.0 if duration <= longest else duration / longest


# ---- sinks ------------------------------------------------------------------------------
class LiveSink:
    """Per-frame updates sent straight to a running viewer."""

    def __init__(self, vis):
        self.vis = vis

    def transform(self, path: str, T: np.ndarray) -> None:
        self.vis[path].set_transform(T)

    def visible(self, path: str, flag: bool) -> None:
        self.vis[path].set_property("visible", bool(flag))

    def scale(self, path: str, s: Sequence[float]) -> None:
        self.vis[path].set_property("scale", [float(v) for v in s])

    def color(self, path: str, rgb, geometry: mg.Geometry, opacity: float = 1.0) -> None:
        # a live viewer cannot retint a material; sending the object again is cheap
        self.vis[path].set_object(geometry, geo.material([*rgb[:3], opacity]))


class AnimationSink:
    """Per-frame updates written as keyframes (frame number ``frame`` at ``anim``'s rate)."""

    def __init__(self, fps: float):
        self.anim = Animation(default_framerate=fps)
        self.frame = 0

    def _at(self, path: str) -> AnimationFrameVisualizer:
        return AnimationFrameVisualizer(self.anim, MPath(("meshcat",)), self.frame)[path]

    def transform(self, path: str, T: np.ndarray) -> None:
        self._at(path).set_transform(T)

    def visible(self, path: str, flag: bool) -> None:
        self._at(path).set_property("visible", "boolean", bool(flag))

    def scale(self, path: str, s: Sequence[float]) -> None:
        self._at(path).set_property("scale", "vector3", [float(v) for v in s])

    def color(self, path: str, rgb, geometry: mg.Geometry, opacity: float = 1.0) -> None:
        # the track targets the mesh itself (node "<object>"), whose material has a colour
        self._at(path + "/<object>").set_property("material.color", "color",
                                                  [float(c) for c in rgb[:3]])


# ---- replay -----------------------------------------------------------------------------
QposFn = Callable[[mujoco.MjModel, np.ndarray, np.ndarray], np.ndarray]


@dataclass
class Replay:
    """Which rows of ``result`` are shown, and (for an MJCF plant) the body poses there.

    ``model`` and ``qpos_from_result`` come from the plant kind (see :func:`replay_for`);
    nothing else is read: no plant, no scenario objects, no observer.
    """

    result: Result
    rows: np.ndarray                   # row index of each frame
    fps: float                         # frames per second of playback
    speed: float                       # simulated seconds per second of playback
    model: mujoco.MjModel | None = None
    body_T: np.ndarray | None = None   # (frames, nbody, 4, 4) world transforms

    @property
    def times(self) -> np.ndarray:
        return self.result.t[self.rows]

    @classmethod
    def build(cls, result: Result, model: mujoco.MjModel | None, qpos_fn: QposFn | None,
              speed: float | None = None, fps: float = 30.0, max_frames: int = 1500):
        t = result.t
        span = float(t[-1] - t[0]) if t.size else 0.0
        speed = float(speed) if speed else default_speed(span)
        rows = pick_frames(t, speed, fps, max_frames)
        if rows.size > 1:  # the frame rate that keeps the chosen speed exactly
            fps = (rows.size - 1) / max(span / speed, 1e-12)
        rep = cls(result, rows, fps, speed, model)
        if model is not None:
            rep.body_T = body_transforms(model, result, rows, qpos_fn)
        return rep


def body_transforms(model: mujoco.MjModel, result: Result, rows: np.ndarray,
                    qpos_fn: QposFn | None) -> np.ndarray:
    """World transform of every body at each chosen row (forward kinematics only)."""
    data = mujoco.MjData(model)
    x, extra = result.x, result.extra
    out = np.empty((rows.size, model.nbody, 4, 4))
    for i, k in enumerate(rows):
        if qpos_fn is not None:
            data.qpos[:] = qpos_fn(model, x[k], extra[k] if extra.size else extra)
        mujoco.mj_kinematics(model, data)
        for b in range(model.nbody):
            out[i, b] = geo.pose(data.xpos[b], data.xquat[b])
    return out


# ---- layers -----------------------------------------------------------------------------
class Layer:
    """Something drawn once and moved per frame."""

    def draw(self, vis) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def update(self, sink: Any, i: int) -> None:
        """Move to frame ``i`` of the replay."""


def moving_bodies(model: mujoco.MjModel) -> list[int]:
    """Bodies that can move: not welded to the world, or mocap."""
    return [b for b in range(1, model.nbody)
            if model.body_weldid[b] != 0 or model.body_mocapid[b] >= 0]


class ModelLayer(Layer):
    """Every visible geom of the MJCF model, one meshcat node per body.

    ``exaggerate`` (optional) maps a body's world transform before it is drawn, e.g. to
    magnify micrometre motion (see :mod:`mjdob.viz.overlays`).
    """

    def __init__(self, replay: Replay, exaggerate: Callable[[int, np.ndarray], np.ndarray]
                 | None = None):
        self.rep, self.model = replay, replay.model
        self.exaggerate = exaggerate
        self.moving = moving_bodies(self.model)
        self.skipped: list[str] = []
        self.geoms: dict[int, list[int]] = {}

    def body_path(self, b: int) -> str:
        return f"{ROOT}/model/{geo.name_of(self.model, mujoco.mjtObj.mjOBJ_BODY, b, 'body')}"

    def draw(self, vis) -> None:
        m = self.model
        for g in range(m.ngeom):
            if not geo.visible_geom(m, g):
                continue
            shape = geo.geom_shape(m, g)
            if shape is None:
                self.skipped.append(geo.name_of(m, mujoco.mjtObj.mjOBJ_GEOM, g, "geom"))
                continue
            b = int(m.geom_bodyid[g])
            path = f"{self.body_path(b)}/{geo.name_of(m, mujoco.mjtObj.mjOBJ_GEOM, g, 'geom')}"
            vis[path].set_object(shape.geometry, geo.material(geo.geom_rgba(m, g)))
            vis[path].set_transform(geo.pose(m.geom_pos[g], m.geom_quat[g]) @ shape.correction)
            self.geoms.setdefault(b, []).append(g)
        for b in self.geoms:  # static bodies once, at their first-frame pose
            vis[self.body_path(b)].set_transform(self._T(0, b))

    def _T(self, i: int, b: int) -> np.ndarray:
        T = self.rep.body_T[i, b]
        return self.exaggerate(b, T) if self.exaggerate is not None else T

    def update(self, sink, i: int) -> None:
        for b in self.moving:
            if b in self.geoms:
                sink.transform(self.body_path(b), self._T(i, b))


def world_points(model: mujoco.MjModel, body_T: np.ndarray, groups=(0, 1, 2),
                 bodies: Sequence[int] | None = None) -> np.ndarray:
    """Corners of the bounding cubes of the visible non-plane geoms (of ``bodies`` if
    given) over all frames, for framing the camera."""
    pts = []
    for g in range(model.ngeom):
        if (not geo.visible_geom(model, g, groups)
                or model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE):
            continue
        if bodies is not None and model.geom_bodyid[g] not in bodies:
            continue
        local = np.append(model.geom_pos[g], 1.0)
        r = float(model.geom_rbound[g])
        c = body_T[:, model.geom_bodyid[g]] @ local
        pts += [c[:, :3] + r, c[:, :3] - r]
    return np.concatenate(pts) if pts else np.zeros((0, 3))


# ---- a view: the layers of one replay ---------------------------------------------------
@dataclass
class View:
    """The layers of one replay, the legend lines and the points the camera frames.

    Built by :func:`mjdob.viz.view.build_view` (or a plant's ``PlantKind.view`` hook),
    played by :mod:`mjdob.viz.live` or recorded by :func:`mjdob.viz.view.record`.
    """

    replay: Replay
    layers: list = field(default_factory=list)
    legend: list[str] = field(default_factory=list)
    focus: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    has_floor: bool = False
    #: values shown under the legend of a recording, per frame: (label, unit, values)
    readouts: list = field(default_factory=list)
    #: node paths (under /meshcat) whose drawn colour and scale a page's #probe reports
    probes: list = field(default_factory=list)
    #: a run of this plant as a polyline (N, 3) in this scene, for ghost runs of a sweep
    #: (mjdob.viz.ghosts), and what that line is, in words; None: no ghosts
    trace: Callable[[Result], np.ndarray] | None = None
    trace_words: str = ""
    #: (centre, size) of a white board behind the ghost lines, or None
    trace_board: tuple | None = None
    #: drawn ghost lines: name -> (0xRRGGBB, opacity)
    ghosts: dict = field(default_factory=dict)

    def draw(self, vis) -> None:
        for layer in self.layers:
            layer.draw(vis)
        frame_camera(vis, self.focus, hide_grid=self.has_floor)

    def update(self, sink, i: int) -> None:
        for layer in self.layers:
            layer.update(sink, i)
