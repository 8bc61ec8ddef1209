"""Overlays that make a replay readable: trails, reference paths, force arrows, event
marks, magnified micrometre motion, a temperature-coloured room. Each is a
:class:`~mjdob.viz.scene.Layer` fed from recorded arrays only.
"""
from __future__ import annotations

from typing import Sequence

import meshcat.geometry as mg
import numpy as np

from . import geometry as geo
from .scene import ROOT, Layer, Replay


def translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def line(points: np.ndarray, rgb_hex: int) -> mg.Line:
    return mg.Line(mg.PointsGeometry(np.asarray(points, dtype=np.float32).T),
                   mg.LineBasicMaterial(color=rgb_hex))


def text_label(text: str, width: float) -> mg.Mesh:
    """A square plane (xy plane; see :class:`Label` for standing it up) showing ``text``.

    Uses meshcat's ``_text`` canvas texture (the viewer shrinks the font to fit)."""
    tex = mg.GenericTexture({"type": "_text", "text": text, "font_size": 36,
                             "font_face": "sans-serif"})
    mat = mg.MeshBasicMaterial(map=tex, transparent=True, color=0xFFFFFF)
    return mg.Mesh(geo.PlaneGeometry(width, width), mat)


class StaticPath(Layer):
    """A fixed polyline, e.g. the reference path."""

    def __init__(self, name: str, points: np.ndarray, rgb_hex: int):
        self.path, self.points, self.rgb = f"{ROOT}/overlay/{name}", points, rgb_hex

    def draw(self, vis) -> None:
        if len(self.points) >= 2:
            vis[self.path].set_object(line(self.points, self.rgb))


class Trail(Layer):
    """The travelled path, drawn in ``chunks`` pieces that appear as the run gets there."""

    def __init__(self, replay: Replay, positions: np.ndarray, rgb_hex: int = 0xFF8C00,
                 chunks: int = 60):
        self.pos, self.rgb = np.asarray(positions), rgb_hex
        n = len(self.pos)
        edges = np.unique(np.linspace(0, n - 1, min(chunks, max(n - 1, 1)) + 1).astype(int))
        self.spans = list(zip(edges[:-1], edges[1:]))

    def _p(self, j: int) -> str:
        return f"{ROOT}/overlay/trail/{j:03d}"

    def draw(self, vis) -> None:
        for j, (a, b) in enumerate(self.spans):
            vis[self._p(j)].set_object(line(self.pos[a:b + 1], self.rgb))

    def update(self, sink, i: int) -> None:
        for j, (a, b) in enumerate(self.spans):
            shown = i >= b
            # a visibility key only where it changes (and at the first frame)
            if i == 0 or i == b:
                sink.visible(self._p(j), shown)


class ForceArrow(Layer):
    """The injected force at a point, an arrow whose length is proportional to its size:
    ``length_per_newton`` m per N (stated in the legend)."""

    def __init__(self, name: str, origins: np.ndarray, forces: np.ndarray,
                 length_per_newton: float, radius: float, rgb_hex: int = 0xD62728):
        self.root = f"{ROOT}/overlay/{name}"
        self.origins, self.forces = np.asarray(origins), np.asarray(forces)
        self.k, self.r, self.rgb = length_per_newton, radius, rgb_hex

    def draw(self, vis) -> None:
        mat = mg.MeshPhongMaterial(color=self.rgb)
        vis[f"{self.root}/shaft"].set_object(mg.Cylinder(1.0, self.r), mat)
        vis[f"{self.root}/head"].set_object(
            mg.Cylinder(4 * self.r, radiusTop=0.0, radiusBottom=2.2 * self.r), mat)

    def update(self, sink, i: int) -> None:
        f = self.forces[i]
        L = float(np.linalg.norm(f)) * self.k
        shown = L > 0.2 * self.r
        sink.visible(self.root, shown)
        if not shown:
            return
        T = translation(self.origins[i])
        T[:3, :3] = rotation_y_to(f / np.linalg.norm(f))
        sink.transform(self.root, T)
        sink.transform(f"{self.root}/shaft", translation([0.0, L / 2, 0.0]))
        sink.scale(f"{self.root}/shaft", [1.0, L, 1.0])
        sink.transform(f"{self.root}/head", translation([0.0, L + 2 * self.r, 0.0]))


def rotation_y_to(v: np.ndarray) -> np.ndarray:
    """A rotation taking +y to the unit vector ``v`` (arrows are drawn along y)."""
    y = np.array([0.0, 1.0, 0.0])
    c = float(np.dot(y, v))
    if c < -1 + 1e-9:
        return np.diag([1.0, -1.0, -1.0])
    k = np.cross(y, v)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)


class EventMarks(Layer):
    """A mark where each event (replanning) happened, shown from that frame on."""

    def __init__(self, replay: Replay, positions: np.ndarray, frames: np.ndarray,
                 radius: float, rgb_hex: int = 0x9400D3, limit: int = 200):
        keep = np.unique(np.linspace(0, len(frames) - 1, min(limit, len(frames))).astype(int)) \
            if len(frames) else np.zeros(0, dtype=int)
        self.pos, self.frames = np.asarray(positions)[keep], np.asarray(frames)[keep]
        self.r, self.rgb = radius, rgb_hex
        self.dropped = len(frames) - len(keep)

    def _p(self, j: int) -> str:
        return f"{ROOT}/overlay/events/{j:03d}"

    def draw(self, vis) -> None:
        mat = mg.MeshPhongMaterial(color=self.rgb)
        for j, p in enumerate(self.pos):
            vis[self._p(j)].set_object(mg.Sphere(self.r), mat)
            vis[self._p(j)].set_transform(translation(p))

    def update(self, sink, i: int) -> None:
        for j, f in enumerate(self.frames):
            if i == 0 or i == f:
                sink.visible(self._p(j), i >= f)


def magnify(T: np.ndarray, T0: np.ndarray, gain: float) -> np.ndarray:
    """``T`` with its displacement from the rest pose ``T0`` magnified ``gain`` times
    (translation scaled; rotation angle scaled about the same axis)."""
    out = np.array(T0, dtype=float)
    out[:3, 3] = T0[:3, 3] + gain * (T[:3, 3] - T0[:3, 3])
    R = T0[:3, :3].T @ T[:3, :3]
    angle = np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))
    if angle > 1e-12:
        axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
        axis /= 2 * np.sin(angle)
        a = gain * angle
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        out[:3, :3] = T0[:3, :3] @ (np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K)
    return out


class Label(Layer):
    """A fixed text label in the scene (the recording also has an HTML legend)."""

    def __init__(self, name: str, text: str, position: Sequence[float], width: float):
        self.path, self.text, self.p, self.w = f"{ROOT}/labels/{name}", text, position, width

    def draw(self, vis) -> None:
        vis[self.path].set_object(text_label(self.text, self.w))
        # upright in the xz plane, readable from -y (where the camera starts)
        vis[self.path].set_transform(translation(self.p) @ geo.rot_x(np.pi / 2))


class Clearance(Layer):
    """Two translucent slabs marking touchdown of the magnified motion: their inner faces
    sit at ``centre -+ half_gap`` along ``axis`` (half_gap = gain x clearance)."""

    def __init__(self, name: str, centre: np.ndarray, axis: int, half_gap: float,
                 thickness: float, span: float, rgb_hex: int = 0xD62728):
        self.path = f"{ROOT}/overlay/{name}"
        self.c, self.axis, self.h, self.t, self.rgb = centre, axis, half_gap, thickness, rgb_hex
        self.span = span

    def draw(self, vis) -> None:
        for sign, tag in ((1, "plus"), (-1, "minus")):
            size = np.full(3, self.span)
            size[self.axis] = self.t
            p = np.array(self.c, dtype=float)
            p[self.axis] += sign * (self.h + self.t / 2)
            vis[f"{self.path}/{tag}"].set_object(
                mg.Box(list(size)), mg.MeshPhongMaterial(color=self.rgb, opacity=0.45,
                                                         transparent=True))
            vis[f"{self.path}/{tag}"].set_transform(translation(p))


# ---- HVAC room --------------------------------------------------------------------------
def temperature_rgb(T: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Blue (lo) - pale yellow (middle) - red (hi), linear in between; clipped outside."""
    s = np.clip((np.asarray(T, dtype=float) - lo) / max(hi - lo, 1e-9), 0, 1)[..., None]
    blue, mid, red = (np.array(c) for c in ((0.15, 0.35, 1.0), (1.0, 0.95, 0.6),
                                            (0.9, 0.1, 0.1)))
    return np.where(s < 0.5, blue + (mid - blue) * (2 * s), mid + (red - mid) * (2 * s - 1))


class Room(Layer):
    """A room (no ceiling, so the camera sees in) whose walls take the colour of the
    thermal-mass temperature ``x2`` and whose air volume that of the air ``x1``, plus a
    supply-air jet whose length follows the input ``u`` relative to ``u_max``."""

    size = np.array([5.0, 4.0, 2.6])    # m, a small office (only for the picture)

    def __init__(self, air: np.ndarray, walls: np.ndarray, lo: float, hi: float,
                 flow: np.ndarray, flow_max: float):
        self.air = temperature_rgb(air, lo, hi)
        self.walls = temperature_rgb(walls, lo, hi)
        self.flow = np.clip(np.asarray(flow) / flow_max, 0, 1) if flow_max > 0 else flow * 0
        sx, sy, sz = self.size
        t = 0.12
        self.panels = {  # name: (full lengths, centre)
            "floor": ((sx, sy, t), (0, 0, -t / 2)),
            "wall_n": ((sx, t, sz), (0, sy / 2, sz / 2)),
            "wall_w": ((t, sy, sz), (-sx / 2, 0, sz / 2)),
            "wall_e": ((t, sy, sz), (sx / 2, 0, sz / 2)),
            "wall_s_low": ((sx, t, 0.5), (0, -sy / 2, 0.25)),
        }
        self.air_box = mg.Box([sx - 2 * t, sy - 2 * t, sz * 0.96])
        self.geoms = {k: mg.Box(list(s)) for k, (s, _) in self.panels.items()}

    def draw(self, vis) -> None:
        for k, (_, c) in self.panels.items():
            vis[f"{ROOT}/room/{k}"].set_object(self.geoms[k], geo.material([*self.walls[0], 1]))
            vis[f"{ROOT}/room/{k}"].set_transform(translation(c))
        vis[f"{ROOT}/room/air"].set_object(self.air_box, geo.material([*self.air[0], 0.45]))
        vis[f"{ROOT}/room/air"].set_transform(translation([0, 0, self.size[2] * 0.48]))
        mat = mg.MeshPhongMaterial(color=0x1F77B4)
        vis[f"{ROOT}/room/vent/jet"].set_object(
            mg.Cylinder(1.0, radiusTop=0.25, radiusBottom=0.05), mat)  # widens downwards
        T = translation([0, 0, self.size[2] - 0.05])
        T[:3, :3] = geo.rot_x(-np.pi / 2)[:3, :3]  # the jet points down (+y -> -z)
        vis[f"{ROOT}/room/vent"].set_transform(T)

    def update(self, sink, i: int) -> None:
        for k in self.panels:
            sink.color(f"{ROOT}/room/{k}", self.walls[i], self.geoms[k], 1.0)
        sink.color(f"{ROOT}/room/air", self.air[i], self.air_box, 0.45)
        L = 1e-3 + 1.6 * float(self.flow[i])
        sink.transform(f"{ROOT}/room/vent/jet", translation([0, L / 2, 0]))
        sink.scale(f"{ROOT}/room/vent/jet", [1.0, L, 1.0])


class Gauge(Layer):
    """A magnified 1-D position read-out: a bar along x centred at ``centre``, red
    blocks at +-``limit`` (the touchdown clearance times the gain), a thin green tick at
    zero and an orange cursor at ``values[i]`` (the displacement times the gain), m."""

    def __init__(self, name: str, centre: np.ndarray, values: np.ndarray, limit: float):
        self.root = f"{ROOT}/overlay/{name}"
        self.c, self.v, self.L = np.asarray(centre, float), np.asarray(values), limit

    def _box(self, vis, name, size, x, rgb, opacity=1.0):
        vis[f"{self.root}/{name}"].set_object(mg.Box(list(size)),
                                              mg.MeshPhongMaterial(color=rgb, opacity=opacity,
                                                                   transparent=opacity < 1))
        vis[f"{self.root}/{name}"].set_transform(translation(self.c + [x, 0.0, 0.0]))

    def draw(self, vis) -> None:
        L, t = self.L, 0.08 * self.L
        self._box(vis, "bar", (2.6 * L, 0.3 * t, 0.3 * t), 0.0, 0x777777)
        for sign, tag in ((1, "plus"), (-1, "minus")):
            self._box(vis, f"stop_{tag}", (t, 3 * t, 3 * t), sign * (L + t / 2), 0xD62728)
        self._box(vis, "zero", (0.1 * t, 2 * t, 2 * t), 0.0, 0x2CA02C)
        vis[f"{self.root}/cursor"].set_object(mg.Box([0.5 * t, 2.4 * t, 2.4 * t]),
                                              mg.MeshPhongMaterial(color=0xFF8C00))

    def update(self, sink, i: int) -> None:
        sink.transform(f"{self.root}/cursor", translation(self.c + [float(self.v[i]), 0, 0]))
