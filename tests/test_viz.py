"""meshcat 3D views: geometry conversion checked against MuJoCo's own ray caster, the replay
against the recorded states, the recording's animation tracks, and the live server's
hygiene (loopback only, always stopped)."""
from __future__ import annotations

import base64
import json
import os
import re
import sys
from pathlib import Path

import meshcat.geometry as mg
import mujoco
import numpy as np
import pytest
import umsgpack

import mjdob
from mjdob.plants.base import Signals
from mjdob.results import Result
from mjdob.viz import geometry as geo
from mjdob.viz.recorder import offline_visualizer
from mjdob.viz.scene import ModelLayer, Replay
from mjdob.viz.view import build_view, record, write_html

#: every drawable geom type, non-trivial poses (a free body and a hinged child), a material
#: colour, a geom whose own rgba overrides its material, a collision geom (group 3) and an
#: invisible one (alpha 0), neither of which may be drawn
FIXTURE_XML = """
<mujoco model="viz fixture">
  <asset>
    <material name="yellow" rgba="1.0 0.78 0.05 1"/>
    <material name="grey" rgba="0.3 0.3 0.3 1"/>
    <mesh name="prism" vertex="0 0 0  0.2 0 0  0 0.1 0  0 0 0.15  0.2 0 0.15  0 0.1 0.15"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="1.5 1 0.1" rgba="0.4 0.5 0.4 1"/>
    <geom name="collision_only" type="box" size="0.1 0.1 0.1" group="3"/>
    <geom name="invisible" type="sphere" size="0.1" rgba="1 0 0 0"/>
    <body name="hull" pos="0.1 -0.2 0.5">
      <freejoint/>
      <geom name="hull" type="ellipsoid" size="0.24 0.17 0.12" material="yellow"/>
      <geom name="box" type="box" size="0.1 0.05 0.02" pos="0 0.3 0" euler="0.3 0.2 0.4"
            material="grey" rgba="0.1 0.2 0.9 1"/>
      <geom name="sphere" type="sphere" size="0.06" pos="0.3 0 0.05"/>
      <geom name="prism" type="mesh" mesh="prism" pos="-0.35 0 0" euler="0 0.5 0"/>
      <body name="arm" pos="0 -0.3 0" euler="0.2 0 0.5">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <geom name="cylinder" type="cylinder" size="0.05 0.2" pos="0.1 0 0" euler="0 0.4 0"/>
        <geom name="capsule" type="capsule" size="0.04 0.15" pos="0 0 0.25" euler="0.7 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
DRAWN = {"floor", "hull", "box", "sphere", "prism", "cylinder", "capsule"}


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_string(FIXTURE_XML)


def fixture_qpos(model, k: int) -> np.ndarray:
    q = np.array(model.qpos0)
    q[0:3] += [0.3 * k, 0.1 * k, 0.05 * k]
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]),
                              0.4 + 0.3 * k)
    q[3:7] = quat
    q[7] = 0.7 - 0.2 * k
    return q


def fixture_result(model, n: int = 4) -> Result:
    """A hand-made recording of the fixture: row k holds qpos_k (x) and nothing else."""
    t = np.arange(n) * 0.5
    x = np.stack([fixture_qpos(model, k) for k in range(n)])
    arrays = {"t": t, "x": x, "extra": np.zeros((n, 0)), "event": np.zeros(n),
              "d": np.zeros((n, 0))}
    sig = {"x": Signals(tuple(f"q{i}" for i in range(model.nq)), ("1",) * model.nq),
           "d": Signals((), ()), "extra": Signals((), ())}
    return Result(arrays=arrays, signals=sig, spec={"name": "fixture", "plant": "fixture"})


def identity_qpos(model, x_row, extra_row):
    return x_row


# ---- three.js semantics, written here independently of the code under test -------------
def _lowered(shape: geo.Shape) -> tuple[dict, np.ndarray]:
    """The geometry JSON the viewer gets, and the object's own matrix (three.js reads the
    16 numbers column-major)."""
    data = mg.Mesh(shape.geometry, mg.MeshPhongMaterial()).lower()
    return data["geometries"][0], np.array(data["object"]["matrix"]).reshape(4, 4).T


def _buffer(geom: dict, key: str, dtype) -> np.ndarray:
    arr = geom["data"]["attributes"][key] if key == "position" else geom["data"]["index"]
    return np.frombuffer(arr["array"].data, dtype=dtype).reshape(-1, 3)


def surface_samples(geom: dict, rng, n: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """Points on the surface of a three.js primitive (its own frame) and outward normals."""
    t = geom["type"]
    if t == "BoxGeometry":
        half = np.array([geom["width"], geom["height"], geom["depth"]]) / 2
        pts, nrm = [], []
        for axis in range(3):
            for sign in (-1, 1):
                p = rng.uniform(-0.8, 0.8, (n, 3)) * half
                p[:, axis] = sign * half[axis]
                nn = np.zeros((n, 3))
                nn[:, axis] = sign
                pts.append(p)
                nrm.append(nn)
        return np.concatenate(pts), np.concatenate(nrm)
    if t == "SphereGeometry":
        d = rng.normal(size=(n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return geom["radius"] * d, d
    if t == "CylinderGeometry":   # axis y (three.js convention)
        r, h = geom["radiusTop"], geom["height"]
        th = rng.uniform(0, 2 * np.pi, n)
        side = np.stack([r * np.cos(th), rng.uniform(-0.4, 0.4, n) * h, r * np.sin(th)], 1)
        side_n = np.stack([np.cos(th), np.zeros(n), np.sin(th)], 1)
        rr = 0.7 * r * np.sqrt(rng.uniform(0, 1, n))
        cap = np.stack([rr * np.cos(th), np.full(n, h / 2), rr * np.sin(th)], 1)
        cap_n = np.tile([0.0, 1.0, 0.0], (n, 1))
        low = cap * [1, -1, 1]
        return np.concatenate([side, cap, low]), np.concatenate([side_n, cap_n, -cap_n])
    if t == "PlaneGeometry":      # xy plane, normal +z
        p = np.zeros((n, 3))
        p[:, 0] = rng.uniform(-0.45, 0.45, n) * geom["width"]
        p[:, 1] = rng.uniform(-0.45, 0.45, n) * geom["height"]
        return p, np.tile([0.0, 0.0, 1.0], (n, 1))
    raise AssertionError(f"no sampler for {t}")


def world_pose(model, data, g: int, correction: np.ndarray) -> np.ndarray:
    """What the renderer draws: body transform x geom-in-body x conversion."""
    b = model.geom_bodyid[g]
    body = geo.pose(data.xpos[b], data.xquat[b])
    return body @ geo.pose(model.geom_pos[g], model.geom_quat[g]) @ correction


def ray_distance(model, data, g: int, pnt, vec) -> float:
    if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
        return mujoco.mj_rayMesh(model, data, g, pnt, vec)
    return mujoco.mju_rayGeom(data.geom_xpos[g], data.geom_xmat[g], model.geom_size[g], pnt,
                              vec, int(model.geom_type[g]))


def surface_error(model, data, g: int, shape: geo.Shape, rng, delta: float = 0.03) -> float:
    """Largest |ray distance - delta| over points of the drawn surface, each approached
    from ``delta`` outside along its normal (MuJoCo's ray caster is the judge)."""
    geom, own = _lowered(shape)
    T = world_pose(model, data, g, shape.correction) @ own
    if geom["type"] == "BufferGeometry":
        v = _buffer(geom, "position", np.float32).astype(float)
        f = _buffer(geom, "index", np.uint32)
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            # vertices lie exactly on the capsule; normal: away from the axis segment
            r, h = model.geom_size[g][:2]
            axis_pt = np.stack([np.zeros(len(v)), np.zeros(len(v)), np.clip(v[:, 2], -h, h)], 1)
            pts, nrm = v, (v - axis_pt) / r
        else:  # triangle centroids lie exactly on a mesh; its normal, either winding
            a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
            pts, nrm = (a + b + c) / 3, np.cross(b - a, c - a)
            nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    else:
        pts, nrm = surface_samples(geom, rng)
    R = T[:3, :3]
    worst = 0.0
    for p, nn in zip(pts, nrm):
        pw = T[:3, :3] @ p + T[:3, 3]
        nw = R @ nn
        nw /= np.linalg.norm(nw)
        d = [ray_distance(model, data, g, pw + s * delta * nw, -s * nw) for s in (1, -1)]
        d = [x for x in d if x >= 0]
        err = min((abs(x - delta) for x in d), default=np.inf)
        worst = max(worst, err)
    return worst


def posed(model):
    data = mujoco.MjData(model)
    data.qpos[:] = fixture_qpos(model, 2)
    mujoco.mj_forward(model, data)
    return data


# ---- geometry conversion ------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(DRAWN))
def test_drawn_surface_is_mujocos_surface(model, name):
    """Every point of the drawn shape lies on the geom as MuJoCo's ray caster sees it."""
    data = posed(model)
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    shape = geo.geom_shape(model, g)
    tol = 2e-3 * model.geom_rbound[g] if name == "capsule" else 1e-5
    assert surface_error(model, data, g, shape, np.random.default_rng(g)) < tol


def test_naive_conventions_are_caught(model):
    """The check above can fail: half-sizes as box lengths, or a cylinder left along y."""
    data = posed(model)
    rng = np.random.default_rng(0)
    box = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "box")
    naive_box = geo.Shape(mg.Box(list(model.geom_size[box])), np.eye(4))
    assert surface_error(model, data, box, naive_box, rng) > 1e-3
    cyl = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "cylinder")
    r, h = model.geom_size[cyl][:2]
    assert surface_error(model, data, cyl, geo.Shape(mg.Cylinder(2 * h, r), np.eye(4)), rng) > 1e-3
    assert surface_error(model, data, cyl, geo.Shape(mg.Cylinder(h, r), geo.Y_TO_Z), rng) > 1e-3


def test_finite_plane_extent_is_full_size(model):
    """PlaneGeometry gets 2 x MuJoCo's half-extents: its edge is MuJoCo's edge."""
    data = posed(model)
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    geom, _ = _lowered(geo.geom_shape(model, g))
    assert (geom["width"], geom["height"]) == (3.0, 2.0)
    down = np.array([0.0, 0.0, -1.0])
    assert ray_distance(model, data, g, np.array([1.45, 0.95, 1.0]), down) == pytest.approx(1.0)
    assert ray_distance(model, data, g, np.array([1.55, 0.0, 1.0]), down) < 0


def test_capsule_mesh_closed_and_on_surface():
    v, f = geo.capsule_mesh(0.04, 0.15)
    seg = np.clip(v[:, 2], -0.15, 0.15)
    dist = np.linalg.norm(v - np.stack([0 * seg, 0 * seg, seg], 1), axis=1)
    assert np.allclose(dist, 0.04)
    assert v[:, 2].max() == pytest.approx(0.19) and v[:, 2].min() == pytest.approx(-0.19)
    # closed surface: with coincident vertices welded (the poles) and the degenerate
    # triangles there dropped, every edge is shared by exactly two triangles
    _, weld = np.unique(np.round(v, 9), axis=0, return_inverse=True)
    f = weld.reshape(-1)[f]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert set(counts.tolist()) <= {2}


def test_colours_follow_mujocos_renderer(model):
    gid = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in
           ("hull", "box", "sphere", "collision_only", "invisible")}
    assert np.allclose(geo.geom_rgba(model, gid["hull"]), [1.0, 0.78, 0.05, 1])   # material
    assert np.allclose(geo.geom_rgba(model, gid["box"]), [0.1, 0.2, 0.9, 1])      # own rgba wins
    assert np.allclose(geo.geom_rgba(model, gid["sphere"]), [0.5, 0.5, 0.5, 1])   # default
    assert geo.rgb_hex([1.0, 0.78, 0.05]) == 0xFFC70D
    assert not geo.visible_geom(model, gid["collision_only"])
    assert not geo.visible_geom(model, gid["invisible"])


def test_textured_floor_gets_its_mean_colour():
    m = mujoco.MjModel.from_xml_string("""<mujoco><asset>
      <texture name="t" type="2d" builtin="checker" rgb1="1 0 0" rgb2="0 0 1" width="8" height="8"/>
      <material name="m" texture="t"/></asset>
      <worldbody><geom type="plane" size="1 1 .1" material="m"/></worldbody></mujoco>""")
    assert np.allclose(geo.geom_rgba(m, 0)[:3], [0.5, 0.0, 0.5], atol=0.01)


def test_model_layer_draws_exactly_the_visible_geoms(model):
    rep = Replay.build(fixture_result(model), model, identity_qpos, speed=1.0)
    vis, win = offline_visualizer()
    layer = ModelLayer(rep)
    layer.draw(vis)
    drawn = {p.rsplit("/", 1)[1] for p, n in win.nodes.items() if n["object"] is not None}
    assert drawn == DRAWN and not layer.skipped


# ---- replay and recording ---------------------------------------------------------------
def _animation(win) -> dict:
    anim = umsgpack.unpackb(win.animation)
    return {a["path"]: {t["name"]: t for t in a["clip"]["tracks"]} for a in anim["animations"]}


def test_recorded_body_track_is_the_recorded_pose(model):
    """The hull's keyframes are the free joint's position and orientation of each row."""
    res = fixture_result(model)
    view = build_view(res, speed=0.5, fps=2.0, model=model, qpos_fn=identity_qpos)
    _, win = record(view)
    tracks = _animation(win)["/meshcat/mjdob/model/hull"]
    pos = np.array([k["value"] for k in tracks[".position"]["keys"]])
    quat = np.array([k["value"] for k in tracks[".quaternion"]["keys"]])   # x, y, z, w
    rows = view.replay.rows
    assert np.allclose(pos, res.x[rows, 0:3])
    q = res.x[rows, 3:7]
    assert np.allclose(np.abs(np.sum(quat[:, [3, 0, 1, 2]] * q, axis=1)), 1.0)
    times = np.array([k["time"] for k in tracks[".position"]["keys"]]) / view.replay.fps
    assert np.allclose(times, (res.t[rows] - res.t[0]) / view.replay.speed)


def test_pick_frames_keeps_the_speed():
    from mjdob.viz.scene import pick_frames
    t = np.arange(0, 10.0001, 0.01)
    rows = pick_frames(t, speed=2.0, fps=30.0, max_frames=10_000)
    assert rows.size == 151 and rows[0] == 0 and rows[-1] == t.size - 1
    wanted = np.linspace(0, 10, 151)          # a frame every 2/30 s of simulated time
    assert np.max(np.abs(t[rows] - wanted)) <= 0.01 + 1e-12   # the nearest recorded tick
    assert pick_frames(t, 1.0, 30.0, 100).size == 100


def test_html_is_self_contained_and_decodes(model, tmp_path):
    view = build_view(fixture_result(model), speed=1.0, model=model, qpos_fn=identity_qpos)
    path = write_html(view, tmp_path / "fixture.html")
    text = path.read_text()
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|<img[^>]+src=", text)
    cmds = json.loads(re.search(r"var mjdobCommands = (\[.*?\]);", text).group(1))
    kinds = [umsgpack.unpackb(base64.b64decode(c))["type"] for c in cmds]
    assert kinds.count("set_object") >= len(DRAWN) and kinds[-1] == "set_animation"


# ---- the renderer reads only the model, the data and the recorded result ----------------
def _forbid(monkeypatch):
    """Anything that would build or run a plant, observer or controller now raises."""
    import mjdob.sim
    from mjdob.plants import ucat
    from mjdob.registry import OBSERVERS

    def boom(*a, **k):
        raise AssertionError("the renderer touched the simulation side")
    monkeypatch.setattr(mjdob.sim, "run", boom)
    monkeypatch.setattr(mjdob.sim, "build", boom)
    monkeypatch.setattr(ucat.UCATPlant, "__init__", boom)
    monkeypatch.setattr(ucat.UCATPlant, "state", boom)
    for name, comp in list(OBSERVERS.items()):
        monkeypatch.setitem(OBSERVERS, name, type(comp)(comp.params, boom, comp.doc))
    kind = mjdob.scenario.plant_kind("ucat")
    monkeypatch.setattr(kind, "plant", boom)
    monkeypatch.setattr(kind, "nominal", boom)
    for comp in list(kind.controllers):
        c = kind.controllers[comp]
        monkeypatch.setitem(kind.controllers, comp, type(c)(c.params, boom, c.doc))


def test_replay_from_loaded_npz_reads_nothing_else(short, tmp_path, monkeypatch):
    res = mjdob.run(short("ucat-paper", 3.0))
    res.save(tmp_path / "run")
    _forbid(monkeypatch)
    loaded = Result.load(tmp_path / "run")
    opened: list[str] = []
    active = [True]

    def audit(event, args):
        if active[0] and event == "open" and isinstance(args[0], (str, bytes, os.PathLike)):
            opened.append(os.fsdecode(args[0]))
    sys.addaudithook(audit)  # hooks cannot be removed: it collects only while active
    try:
        view = build_view(loaded, speed=1.0)
        out = write_html(view, tmp_path / "view.html")
    finally:
        active[0] = False
    files = {Path(p).resolve() for p in opened if not p.endswith((".py", ".pyc", ".so"))}
    from mjdob.paths import xml_models_dir
    from mjdob.viz.recorder import VIEWER_JS
    allowed = (xml_models_dir().resolve(), (tmp_path / "run").resolve(), VIEWER_JS.resolve())
    stray = [f for f in files if f != out.resolve() and f.parent != out.parent.resolve()
             and not any(f == a or a in f.parents for a in allowed)]
    assert not stray, f"renderer read files besides model, result and viewer: {stray}"
    # and what it shows is the recorded motion: the hull at (X, Y, 1 m) of each frame
    hull = mujoco.mj_name2id(view.replay.model, mujoco.mjtObj.mjOBJ_BODY, "hull")
    rows = view.replay.rows
    expect = np.stack([loaded.column("x", "X")[rows], loaded.column("x", "Y")[rows],
                       np.full(rows.size, 1.0)], 1)
    assert np.allclose(view.replay.body_T[:, hull, :3, 3], expect)


# ---- plant views -------------------------------------------------------------------------
def test_amb_gauge_magnifies_x1_to_the_clearance(short):
    res = mjdob.run(short("amb-paper", 0.05))
    view = build_view(res)
    _, win = record(view)
    gauge = next(L for L in view.layers if type(L).__name__ == "Gauge")
    clearance = res.spec["params"]["clearance"]
    gain = gauge.L / clearance
    assert gain >= 100  # micrometres become visible
    assert any(f"MAGNIFIED {gain:g} times" in line for line in view.legend)
    cursor = _animation(win)["/meshcat/mjdob/overlay/gauge/cursor"][".position"]["keys"]
    xs = np.array([k["value"][0] for k in cursor]) - gauge.c[0]
    assert np.allclose(xs, gain * res.column("x", "x1")[view.replay.rows])
    stops = [n for p, n in win.nodes.items() if p.endswith("gauge/stop_plus")]
    T = np.array(umsgpack.unpackb(stops[0]["transform"])["matrix"]).reshape(4, 4).T
    box = umsgpack.unpackb(stops[0]["object"])["object"]["geometries"][0]
    assert T[0, 3] - box["width"] / 2 - gauge.c[0] == pytest.approx(gain * clearance)
    # touchdowns (the plant's 'contact' flag rising) are marked on the gauge, once each
    contact = res.column("extra", "contact")
    assert contact.max() == 0
    i = res.signals["extra"].labels.index("contact")
    res.arrays["extra"] = res.extra.copy()
    rows = view.replay.rows
    for a, b in ((rows[3], rows[5]), (rows[9], rows[10])):
        res.arrays["extra"][a:b, i] = 1.0
    marks = next(L for L in build_view(res).layers if type(L).__name__ == "EventMarks")
    assert list(marks.frames) == [3, 9]


def test_hvac_room_colours_follow_the_temperatures(short):
    from mjdob.viz.overlays import temperature_rgb
    res = mjdob.run(short("hvac-paper", 600.0))
    view = build_view(res)
    _, win = record(view)
    room = view.layers[0]
    tracks = _animation(win)
    walls = np.array([k["value"] for k in
                      tracks["/meshcat/mjdob/room/wall_n/<object>"][".material.color"]["keys"]])
    air = np.array([k["value"] for k in
                    tracks["/meshcat/mjdob/room/air/<object>"][".material.color"]["keys"]])
    rows = view.replay.rows
    lo, hi = 20.0, 28.0   # the planned 27 -> 20 degC move and the run, whole degrees
    assert any(f"blue {lo:g} degC" in line and f"red {hi:g} degC" in line for line in view.legend)
    assert np.allclose(walls, temperature_rgb(res.column("x", "x2")[rows], lo, hi), atol=1e-6)
    assert np.allclose(air, temperature_rgb(res.column("x", "x1")[rows], lo, hi), atol=1e-6)
    assert np.allclose(temperature_rgb(np.array([lo, hi]), lo, hi),
                       [[0.15, 0.35, 1.0], [0.9, 0.1, 0.1]])
    assert room.flow.min() >= 0 and room.flow.max() <= 1


def test_ucat_overlays_and_cli_html(tmp_path, short):
    from mjdob.cli import main
    out = tmp_path / "ucat.html"
    assert main(["view", "ucat-paper", "--set", "horizon=2", "--html", str(out)]) == 0
    text = out.read_text()
    assert out.stat().st_size > 500_000 and "reference path" in text and "travelled path" in text
    assert main(["view"]) == 2 and main(["view", "ucat-paper", "--speed", "0"]) == 2
    assert main(["view", "--result", str(tmp_path / "none"), "--html", str(out)]) == 2


def test_reproduce_hook_writes_one_page_per_scenario(short, tmp_path):
    from mjdob.cli import _REPRODUCE_HOOKS
    from mjdob.viz.view import reproduce_views
    assert any("view" in getattr(h, "__name__", "") for h in _REPRODUCE_HOOKS)
    res = mjdob.run(short("ucat-paper", 1.0))
    paths = reproduce_views({"ucat-paper": res}, tmp_path)
    assert paths == [tmp_path / "ucat-paper" / "view.html"] and paths[0].is_file()


# ---- live viewer -------------------------------------------------------------------------
def _listening(pid: int) -> list[str]:
    """Local addresses of the TCP sockets process ``pid`` listens on (from /proc)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except FileNotFoundError:  # closed meanwhile
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            cols = line.split()
            if cols[3] == "0A" and cols[9] in inodes:   # 0A = LISTEN
                out.append(cols[1].split(":")[0])
    return out


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc")
def test_live_server_is_loopback_only_and_always_stopped(model):
    import io

    import meshcat.visualizer as mv

    from mjdob.viz.view import LiveServer, serve
    # the pitfall this works around: meshcat's own close() raises
    with pytest.raises(AttributeError):
        mv.Visualizer(window=mv.ViewerWindow.__new__(mv.ViewerWindow)).close()
    srv = LiveServer()
    try:
        addrs = _listening(srv.proc.pid)
        assert len(addrs) == 2   # zmq and http
        # IPv4 127.0.0.1 is 0100007F in /proc; IPv6 loopback ends in 01000000
        assert all(a in ("0100007F", "00000000000000000000000001000000") for a in addrs), addrs
        assert srv.web_url.startswith("http://127.0.0.1:")
    finally:
        srv.close()
    assert srv.proc.poll() is not None
    # serve(): prints the URL, plays, stops the server even when playing raises
    view = build_view(fixture_result(model), speed=20.0, model=model, qpos_fn=identity_qpos)
    seen = {}

    def on_url(url):
        seen["url"] = url
    text = io.StringIO()
    sent = serve(view, out=text, loops=1, on_url=on_url, wait_for_browser=False)
    assert sent == view.replay.rows.size >= 2
    assert seen["url"] in text.getvalue()

    class Boom(Exception):
        pass

    def broken():
        raise Boom
    procs = []
    real = LiveServer.__init__

    def spy(self):
        real(self)
        procs.append(self.proc)
    LiveServer.__init__ = spy
    try:
        with pytest.raises(Boom):
            serve(broken, out=io.StringIO(), loops=1, wait_for_browser=False)
    finally:
        LiveServer.__init__ = real
    assert procs and procs[0].poll() is not None


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


#: bounds a hang of the live viewer's test (it waits for events, however long they take)
HANG = 300


def _until(condition, what: str, timeout: float = HANG) -> None:
    import time
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, f"waited {timeout} s for {what}"
        time.sleep(0.05)


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc")
def test_cli_view_plays_to_a_browser_stays_up_and_cleans_up(tmp_path):
    """``mjdob view``: prints the URL, streams the run to a connected page (here a bare
    websocket client), plays it again and again and keeps serving, and on Ctrl-C exits
    with its server process gone. It waits for what the viewer says and sends (lines,
    messages), never for a time: mjdob must say twice that it played the run and the page
    must have got two loops' worth of the hull's frames, however long that takes on a
    loaded machine."""
    import asyncio
    import signal
    import subprocess
    import threading

    from tornado.websocket import websocket_connect
    proc = subprocess.Popen([sys.executable, "-m", "mjdob.cli", "view", "ucat-paper",
                             "--set", "horizon=1", "--speed", "4"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=tmp_path)
    lines: list[str] = []

    def read() -> None:
        for line in proc.stdout:
            lines.append(line)
    reader = threading.Thread(target=read, daemon=True)
    reader.start()

    def said(pattern: str) -> list:
        return [m for m in (re.search(pattern, x) for x in list(lines)) if m]

    def up(what: str) -> bool:
        assert proc.poll() is None, f"mjdob view exited before {what}: {lines}"
        return True
    try:
        _until(lambda: up("its URL") and said(r"http://127\.0\.0\.1:(\d+)/static/"),
               "the URL")
        port = said(r"http://127\.0\.0\.1:(\d+)/static/")[0].group(1)
        server = _children(proc.pid)
        assert len(server) == 1

        async def listen() -> list[dict]:
            """Every message to the page until two loops have been played and sent."""
            ws = await websocket_connect(f"ws://127.0.0.1:{port}/")
            got, end = [], asyncio.get_running_loop().time() + HANG
            while True:
                frames = said(r"playing .*: (\d+) frames")
                n = int(frames[0].group(1)) if frames else None
                hull = sum(m["type"] == "set_transform" and
                           m["path"] == "/meshcat/mjdob/model/hull" for m in got)
                if n and len(said(r"played the run")) >= 2 and hull >= 2 * n:
                    break
                assert up("two loops") and asyncio.get_running_loop().time() < end, \
                    f"waited {HANG} s for two loops: {hull} frames, {lines}"
                try:
                    msg = await asyncio.wait_for(ws.read_message(), 0.5)
                except asyncio.TimeoutError:
                    continue
                assert msg is not None, "the viewer closed the page's websocket"
                got.append(umsgpack.unpackb(msg))
            ws.close()
            return got
        got = asyncio.run(listen())
        drawn = {m["path"] for m in got if m["type"] == "set_object"}
        assert "/meshcat/mjdob/model/hull/hull" in drawn
        assert proc.poll() is None  # still up after playing it twice
        proc.send_signal(signal.SIGINT)
        proc.wait(HANG)
        reader.join(HANG)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130 and said("interrupted"), lines
    # the server was stopped (and reaped) by mjdob before it exited
    _until(lambda: all(not Path(f"/proc/{p}").exists() or "zombie" in
                       Path(f"/proc/{p}/status").read_text().lower() for p in server),
           "the server process to be gone")


def test_sweep_figures_are_conditional_categorical_as_points_and_cells_show_n(tmp_path):
    """Issue 18: the factor figure draws one line per combination of the other factors
    (a failure only at Yvv = 0.4 is not averaged away), categories as points, and the
    map's cells show P(fail), failures / n and the interval."""
    from mjdob import requirements as rq
    from mjdob.viz import plots_sweep as P
    reqs = rq.parse({"metric": "steady_max_tracking_error", "label": "X", "bound": 0.1})
    rows = [{"design": d, "Yvv": y, "status": "ok", "m [m]": 1.0,
             "steady_max_tracking_error.X [m]": 0.2 if y == 0.4 else 0.05}
            for d in ("none", "continuous") for y in (0.0, 0.2, 0.4) for _ in range(2)]
    calls = []
    import matplotlib.axes
    orig = matplotlib.axes.Axes.errorbar

    def spy(self, *a, **k):
        calls.append(k.get("fmt"))
        return orig(self, *a, **k)
    matplotlib.axes.Axes.errorbar = spy
    try:
        P.factor_figure(rows, ["design", "Yvv"], "m [m]", tmp_path / "f.png", reqs, "exact")
    finally:
        matplotlib.axes.Axes.errorbar = orig
    assert (tmp_path / "f.png").is_file() and "o" in calls   # the categorical panel: points
    texts = []
    orig_text = matplotlib.axes.Axes.text
    matplotlib.axes.Axes.text = lambda self, x, y, s, **k: (texts.append(s),
                                                            orig_text(self, x, y, s, **k))[1]
    try:
        P.map_figure(rows, "Yvv", "design", tmp_path / "m.png", reqs)
    finally:
        matplotlib.axes.Axes.text = orig_text
    lo, hi = rq.interval(2, 2)
    assert f"1.00\n2/2\n[{lo:.2f}, {hi:.2f}]" in texts and "0.00\n0/2\n[0.00, " + \
        f"{rq.interval(0, 2)[1]:.2f}]" in texts


# ---- numbers in the views -------------------------------------------------------------
def test_readouts_in_one_prefix_per_signal_with_a_numerical_zero_as_zero():
    from mjdob.viz.numbers import plain_number, readout_texts
    # AMB printed "force = -9.797e-17 N": the force of that run peaks at 0.2 N
    assert readout_texts([-9.797e-17, 0.1234, -0.2], "N") == ["0.0 mN", "123.4 mN",
                                                               "-200.0 mN"]
    assert readout_texts([18.2, 26.91], "degC") == ["18.20 degC", "26.91 degC"]  # no prefix
    assert readout_texts([0.0, 0.0], "N") == ["0 N", "0 N"]
    assert readout_texts([3.5, 12], "") == ["3.50", "12.00"]       # one number of decimals
    assert readout_texts([3.0, 12], "") == ["3", "12"]             # counts stay whole
    # HVAC printed "8.64e+04 s" and "1.44e+03x"
    assert [plain_number(v) for v in (86400, 1440, 0.1, 12.345)] == ["86400", "1440", "0.1",
                                                                      "12.3"]
    assert plain_number(86400.0, 4) == "86400" and plain_number(2.5e-5) == "2.5e-05"


def test_hvac_legend_and_speed_read_plainly(tmp_path):
    from mjdob.cli import main
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), [])
    view = build_view(mjdob.run(sc))
    assert view.legend[0].startswith("hvac-paper: 86400 s (24 h) recorded")
    out = tmp_path / "h.html"
    assert main(["view", "hvac-paper", "--html", str(out)]) == 0
    text = out.read_text()
    assert "1440x real time" in text and "e+0" not in "".join(view.legend)


def test_view_sweep_needs_kept_runs_and_no_scenario(tmp_path, capsys):
    from mjdob.cli import main
    spec = tmp_path / "s.toml"
    spec.write_text('base = "hvac-paper"\nreplicates = 2\n[set]\nhorizon = 600.0\n')
    assert main(["-q", "sweep", str(spec), "--out", str(tmp_path / "sw")]) == 0
    capsys.readouterr()
    assert main(["view", "--sweep", str(tmp_path / "sw"), "--html", str(tmp_path / "g.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mjdob: error: --sweep:") and "--keep-results" in err
    assert "\n" not in err and not (tmp_path / "g.html").exists()
    assert main(["view", "hvac-paper", "--sweep", str(tmp_path / "sw")]) == 2
    assert "not with a scenario or --result" in capsys.readouterr().err
    assert main(["view", "--sweep", str(tmp_path / "none")]) == 2


def test_ghost_traces_put_each_plant_run_in_its_nominal_scene(short):
    """U-CAT: the hull path at the hull's height; AMB: (x1, x1') scaled onto the gauge;
    HVAC: x1 against time on the board (every point on it)."""
    for name, horizon in (("ucat-paper", 2.0), ("amb-paper", 0.05), ("hvac-paper", 3600.0)):
        res = mjdob.run(short(name, horizon))
        view = build_view(res)
        pts = view.trace(res)
        assert pts.shape == (res.t.size, 3) and np.all(np.isfinite(pts)), name
        if name == "ucat-paper":
            assert np.allclose(pts[:, 0], res.column("x", "X"))
            assert np.allclose(pts[:, 1], res.column("x", "Y"))
        elif name == "amb-paper":
            x1 = res.column("x", "x1")
            gain = (pts[:, 0] - pts[0, 0])[np.argmax(np.abs(x1 - x1[0]))] / \
                (x1 - x1[0])[np.argmax(np.abs(x1 - x1[0]))]
            assert gain > 100 and np.allclose(pts[:, 0] - pts[0, 0], gain * (x1 - x1[0]))
        else:
            centre, size = view.trace_board
            assert np.all(np.abs(pts[:, [0, 2]] - centre[[0, 2]]) <= size[[0, 2]] / 2 + 1e-9)


# ---- report and reproduce figures ------------------------------------------------------
def test_paired_differences_pair_by_replicate_and_skip_failed_runs():
    from mjdob.viz.plots_paired import paired_differences, paired_factor, t_interval
    rows = [{"a": a, "controller.use_estimate": u, "replicate": r, "status": st, "m": m}
            for a, u, r, st, m in [
                (1, "none", 0, "ok", 5.0), (1, "continuous", 0, "ok", 3.0),
                (1, "none", 1, "ok", 6.0), (1, "continuous", 1, "ok", 3.5),
                (1, "none", 2, "ok", 6.0), (1, "continuous", 2, "failed", 1.0),
                (2, "none", 0, "ok", 1.0), (2, "continuous", 0, "ok", 1.5)]]
    design = ["a", "controller.use_estimate"]
    assert paired_factor(design, rows) == ("controller.use_estimate", "none")
    diffs, dropped = paired_differences(rows, design, "controller.use_estimate", "none", "m")
    assert diffs == {(1,): {"continuous": [-2.0, -2.5]}, (2,): {"continuous": [0.5]}}
    assert dropped == 1
    m, lo, hi = t_interval(np.array([-2.0, -2.5]))
    # t(0.975, 1) = 12.706; sd = 0.3536; half = 12.706 * 0.3536 / sqrt(2) = 3.177
    assert m == -2.25 and np.isclose(hi - m, 12.7062 * np.std([-2, -2.5], ddof=1) / np.sqrt(2),
                                     rtol=1e-4)


def test_ucat_tracking_error_panel_is_a_reproduce_report(short, tmp_path):
    from mjdob.scenarios import reports
    rep = next(r for r in reports() if r.name == "errors-ucat")
    assert set(rep.scenarios) == {"ucat-paper", "ucat-paper-events", "ucat-paper-nodob"}
    results = {n: mjdob.run(short(n, 2.0)) for n in rep.scenarios}
    (path,) = rep.make(results, tmp_path)
    assert path == tmp_path / "errors_ucat.png" and path.stat().st_size > 20_000
