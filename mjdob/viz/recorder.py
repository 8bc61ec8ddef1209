"""Offline meshcat: a stand-in for meshcat's server window that keeps the scene, and one
self-contained HTML file made from it.

meshcat-python builds a static page only through its server (``Visualizer.static_html()``
asks the ZMQ server for the scene tree). :class:`RecordingWindow` keeps the same tree in
this process instead, so a headless recording needs no server, no port and no subprocess.
The page inlines the viewer's ``main.min.js`` and the msgpack commands (base64), and
replays them synchronously in order at load, so it opens offline from a ``file://`` URL.
"""
from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import meshcat
import meshcat.visualizer as mv
import numpy as np
import umsgpack

from ..results import atomic_write_bytes
from .numbers import plain_number, readout_texts

VIEWER_JS = Path(meshcat.__file__).resolve().parent / "viewer" / "dist" / "main.min.js"


class RecordingWindow:
    """What ``meshcat.Visualizer(window=...)`` sends to, kept like the server keeps it:
    per path the latest object, its properties since then and the latest transform; the
    latest animation last."""

    def __init__(self):
        self.nodes: dict[str, dict] = {}
        self.animation: bytes | None = None
        self.web_url = None

    def send(self, command) -> None:
        data = command.lower()
        packed = umsgpack.packb(data)
        kind, path = data["type"], data["path"]
        if kind == "set_animation":
            self.animation = packed
            return
        node = self.nodes.setdefault(path, {"object": None, "props": [], "transform": None})
        if kind == "set_object":
            node["object"], node["props"] = packed, []
        elif kind == "set_property":
            node["props"].append(packed)
        elif kind == "set_transform":
            node["transform"] = packed
        elif kind == "delete":
            for p in [p for p in self.nodes if p == path or p.startswith(path + "/")]:
                del self.nodes[p]
        else:
            raise ValueError(f"RecordingWindow: unsupported command {kind!r}")

    def commands(self) -> list[bytes]:
        out = []
        for node in self.nodes.values():
            if node["object"] is not None:
                out.append(node["object"])
            out += node["props"]
            if node["transform"] is not None:
                out.append(node["transform"])
        if self.animation is not None:
            out.append(self.animation)
        return out

    def close(self) -> None:
        """Nothing to stop (the point of this class)."""


def offline_visualizer() -> tuple[mv.Visualizer, RecordingWindow]:
    win = RecordingWindow()
    return mv.Visualizer(window=win), win


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
  body {{ margin: 0; }}
  #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
  #mjdob-legend {{ position: absolute; left: 8px; bottom: 8px; max-width: 40vw; padding: 5px 8px;
    font: 12px/1.3 sans-serif; color: #111; background: rgba(255,255,255,0.82);
    border-radius: 4px; pointer-events: none; }}
  #mjdob-legend b {{ font-size: 14px; }}
  #mjdob-time {{ white-space: pre; font-family: monospace; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<div id="mjdob-legend"><b>{title}</b><br>{legend}<br><span id="mjdob-time"></span></div>
<script>{viewer_js}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var mjdobCommands = {commands};
function mjdobBytes(s) {{
  var bin = atob(s), out = new Uint8Array(bin.length);
  for (var i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}}
// in order and synchronously (meshcat's own static page uses fetch(), whose order is not
// guaranteed)
for (var i = 0; i < mjdobCommands.length; i++)
  viewer.handle_command_bytearray(mjdobBytes(mjdobCommands[i]));
var mjdobTime = {time_js};
// "#t=SECONDS" in the URL: show that moment of the run, paused (for screenshots and
// links); "#...&nolegend": no legend box
if (/nolegend/.test(window.location.hash))
  document.getElementById("mjdob-legend").style.display = "none";
// "#...&hide=PATH": that node (under /meshcat) not drawn, e.g. hide=mjdob/ghosts
var mjdobHide = /[#&]hide=([^&]+)/.exec(window.location.hash);
if (mjdobHide)
  viewer.scene_tree.find(["meshcat"].concat(mjdobHide[1].split("/"))).object.visible = false;
var mjdobAt = /[#&]t=([0-9.eE+-]+)/.exec(window.location.hash);
if (mjdobAt && viewer.animator.actions.length) {{
  viewer.animator.pause();
  viewer.animator.seek((parseFloat(mjdobAt[1]) - mjdobTime.t0) / mjdobTime.speed);
  viewer.animator.display_progress(viewer.animator.actions[0].time);
}}
// the clock and readouts of the moment drawn: set in the same animation frame as the
// picture (after the animator moves, before the render). Set from a timer, they lagged
// the picture whenever frames and timer ticks interleaved (the HVAC room was drawn at
// 18 degC under a readout of 26.91 degC)
function mjdobFrame() {{ return Math.round(viewer.animator.time * mjdobTime.fps); }}
function mjdobShow() {{
  var t = mjdobTime.t0 + viewer.animator.time * mjdobTime.speed;
  var text = "t = " + t.toFixed(mjdobTime.digits) + " s" +
    (mjdobTime.hours ? " = " + (t / 3600).toFixed(2) + " h" : "") +
    "  (playing at " + mjdobTime.speed_text + ")";
  var i = mjdobFrame();
  mjdobTime.readouts.forEach(function (r) {{
    text += "\\n" + r.label + " = " + r.text[Math.max(0, Math.min(r.text.length - 1, i))];
  }});
  document.getElementById("mjdob-time").textContent = text;
}}
var mjdobAnimatorUpdate = viewer.animator.update.bind(viewer.animator);
viewer.animator.update = function () {{ mjdobAnimatorUpdate(); mjdobShow(); }};
mjdobShow();
// "#...&probe": after every drawn frame, what is on screen (each probed node's colour,
// scale and visibility, the readout text) into the pre element "mjdob-probe" (for
// tests/test_browser_view.py, which reads it with --dump-dom)
if (/probe/.test(window.location.hash)) {{
  var mjdobProbe = [], mjdobPre = document.createElement("pre");
  mjdobPre.id = "mjdob-probe";
  document.body.appendChild(mjdobPre);
  (function probe() {{
    var row = {{time: viewer.animator.time,
               text: document.getElementById("mjdob-time").textContent, nodes: {{}}}};
    mjdobTime.probes.forEach(function (path) {{
      var node = viewer.scene_tree.find(["meshcat"].concat(path.split("/")));
      var o = node.object, mesh = null;
      o.traverse(function (c) {{ if (!mesh && c.material) mesh = c; }});
      row.nodes[path] = {{color: mesh ? mesh.material.color.toArray() : null,
                          scale: o.scale.toArray(), visible: o.visible}};
    }});
    if (mjdobProbe.length < 600) mjdobProbe.push(row);
    mjdobPre.textContent = JSON.stringify(mjdobProbe);
    requestAnimationFrame(probe);
  }})();
}}
window.mjdobReady = true;
</script>
</body>
</html>
"""


def html_page(window: RecordingWindow, title: str, legend: list[str], t0: float = 0.0,
              speed: float = 1.0, fps: float = 30.0, readouts=(), probes=()) -> str:
    """The self-contained page: viewer script, scene commands, a legend, a clock and
    ``readouts`` ((label, unit, one value per frame) shown under the clock); ``probes``:
    node paths under /meshcat whose drawn colour and scale ``#probe`` reports."""
    cmds = [base64.b64encode(c).decode("ascii") for c in window.commands()]
    digits = 3 if speed < 0.5 else 2 if speed < 10 else 0
    speed_text = "real time" if speed == 1.0 else f"{plain_number(speed)}x real time"
    reads = [{"label": lab, "unit": unit, "text": readout_texts(vals, unit)}
             for lab, unit, vals in readouts]
    time_js = json.dumps({"t0": float(t0), "speed": float(speed), "digits": digits,
                          "speed_text": speed_text, "fps": float(fps), "readouts": reads,
                          "hours": speed >= 100, "probes": list(probes)})
    return _PAGE.format(title=html.escape(title),
                        legend="<br>".join(html.escape(line) for line in legend),
                        viewer_js=VIEWER_JS.read_text(), commands=json.dumps(cmds),
                        time_js=time_js)


def write_page(path: str | Path, page: str) -> Path:
    path = Path(path)
    atomic_write_bytes(path, page.encode("utf-8"))
    return path


# ---- camera ---------------------------------------------------------------------------
CAMERA_DIRECTION = (1.0, -1.6, 1.0)
CAMERA_MARGIN = 1.4
#: meshcat's default camera: vertical field of view, degrees
CAMERA_FOV = 75.0


def camera_pose(points: np.ndarray, direction=CAMERA_DIRECTION,
                margin: float = CAMERA_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """Orbit target (the centre of the box around ``points``) and the camera's world
    offset from it (along ``direction``, ``margin`` times the box's largest side)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, size = (lo + hi) / 2, max(float(np.max(hi - lo)), 1e-3)
    d = np.asarray(direction, dtype=float)
    return centre, d / np.linalg.norm(d) * size * margin


def frame_camera(vis, points: np.ndarray, hide_grid: bool = False) -> None:
    """Aim meshcat's default camera at the box around ``points`` (N, 3) (:func:`camera_pose`).

    meshcat's orbit controls always look at the origin of the three.js world (their
    ``lookAt`` target is a world point), so instead of moving the camera the whole drawing
    (``/meshcat``) is shifted by -centre and the camera sits at the offset from the origin,
    in the frame ``/Cameras/default/rotated`` (y up): world (dx, dy, dz) is local
    (dx, dz, -dy). Orbiting then turns about the centre of interest.
    """
    if points.size == 0:
        return
    centre, d = camera_pose(points)
    T = np.eye(4)
    T[:3, 3] = -centre
    vis["/meshcat"].set_transform(T)
    vis["/Cameras/default/rotated/<object>"].set_property("position", [d[0], d[2], -d[1]])
    if hide_grid:
        vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
