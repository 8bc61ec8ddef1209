"""A recorded meshcat HTML file opened in a real (headless) Chromium: the U-CAT hull is
drawn, in its colour, where a pinhole camera model says the recorded pose puts it.

Skips when no Chromium is installed, except in CI (``CI=true`` or
``MJDOB_REQUIRE_BROWSER=1``, set by ``.ci/run``, which installs Debian's chromium), where
a missing browser fails the test. The screenshots are kept under ``test-artifacts/``.
"""
from __future__ import annotations

import colorsys
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

import mjdob
from mjdob.viz.recorder import CAMERA_FOV, camera_pose
from mjdob.viz.view import build_view, write_html

ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"
W, H = 1200, 800
HULL_Z = 1.0          # m, hull body height in xml_models/ucat/ucat.xml
HULL_RADIUS = 0.24    # m, largest semi-axis of the hull ellipsoid


def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    required = os.environ.get("CI", "").lower() == "true" or \
        os.environ.get("MJDOB_REQUIRE_BROWSER") == "1"
    msg = "no Chromium on PATH (Debian: apt-get install chromium)"
    if required:
        pytest.fail(msg + "; CI must have it (.ci/run installs it)")
    pytest.skip(msg)


def screenshot(browser: str, url: str, out: Path) -> np.ndarray:
    from PIL import Image
    with tempfile.TemporaryDirectory() as profile:
        cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
               "--enable-unsafe-swiftshader", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--no-first-run",
               "--disable-extensions", "--hide-scrollbars", "--disable-dev-shm-usage",
               f"--user-data-dir={profile}",
               f"--window-size={W},{H}", "--virtual-time-budget=5000",
               f"--screenshot={out}", url]
        proc = subprocess.run(cmd, capture_output=True, timeout=180)
    assert out.is_file(), f"chromium wrote no screenshot: {proc.stderr.decode()[-2000:]}"
    return np.asarray(Image.open(out).convert("RGB"))


def project(p: np.ndarray, centre: np.ndarray, offset: np.ndarray) -> tuple[float, float, float]:
    """Pixel (u, v) and depth of world point ``p`` for a camera at ``centre + offset``
    looking at ``centre`` with world z up, vertical field of view CAMERA_FOV."""
    eye = centre + offset
    f = (centre - eye) / np.linalg.norm(centre - eye)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    rel = p - eye
    x, y, z = rel @ r, rel @ u, rel @ f
    t = np.tan(np.radians(CAMERA_FOV) / 2)
    return (x / (z * t * W / H) + 1) / 2 * W, (1 - y / (z * t)) / 2 * H, z


def hull_coloured(img: np.ndarray) -> np.ndarray:
    """Pixels of the hull's yellow #FFC70D (hue 47 deg) under lighting: hue 40-56 deg,
    saturated, not dark. The orange trail (33 deg) and the grey/blue scene are not."""
    hsv = np.array([colorsys.rgb_to_hsv(*px) for px in img.reshape(-1, 3) / 255.0])
    h, s, v = hsv[:, 0] * 360, hsv[:, 1], hsv[:, 2]
    return ((h > 40) & (h < 56) & (s > 0.55) & (v > 0.35)).reshape(img.shape[:2])


@pytest.fixture(scope="module")
def recording():
    browser = chromium()   # skip (or fail in CI) before any work
    res = mjdob.run(mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), ["horizon=12"]))
    view = build_view(res, speed=1.0)
    ARTIFACTS.mkdir(exist_ok=True)
    path = write_html(view, ARTIFACTS / "ucat-paper.html")
    return browser, res, view, path


def hull_pixel(res, view, t: float) -> tuple[float, float, float]:
    k = int(np.argmin(np.abs(res.t - t)))
    hull = np.array([res.column("x", "X")[k], res.column("x", "Y")[k], HULL_Z])
    return project(hull, *camera_pose(view.focus))


def test_ucat_hull_drawn_where_the_recording_puts_it(recording, capsys):
    """At 0 s and at 10 s: the hull's colour fills the disc where the recorded pose
    projects, hardly appears anywhere else, and has left its 0-s place by 10 s."""
    browser, res, view, html = recording
    masks = {}
    for t_show in (0.0, 10.0):
        png = ARTIFACTS / f"ucat-paper-t{t_show:g}.png"
        png.unlink(missing_ok=True)
        img = screenshot(browser, f"{html.resolve().as_uri()}#t={t_show}&nolegend", png)
        with capsys.disabled():
            print(f"\n  screenshot: {png}  (HTML {html.stat().st_size / 1e6:.2f} MB: {html})")
        assert img.shape[:2] == (H, W)
        assert img.reshape(-1, 3).std(axis=0).max() > 10, "blank canvas"
        u, v, depth = hull_pixel(res, view, t_show)
        assert 0 < u < W and 0 < v < H and depth > 0
        # the hull's apparent radius in pixels, and a window of twice that around it
        rad = HULL_RADIUS / (depth * np.tan(np.radians(CAMERA_FOV) / 2)) * H / 2
        mask = masks[t_show] = hull_coloured(img)
        yy, xx = np.mgrid[0:H, 0:W]
        near = (xx - u) ** 2 + (yy - v) ** 2 <= (2 * rad + 3) ** 2
        inside, outside = int(mask[near].sum()), int(mask[~near].sum())
        with capsys.disabled():
            print(f"  t = {t_show:g} s: hull at pixel ({u:.0f}, {v:.0f}), radius {rad:.1f} px; "
                  f"hull-coloured: {inside} px = {100 * mask[near].mean():.1f} % of the window "
                  f"({100 * inside / (np.pi * rad ** 2):.0f} % of the disc), "
                  f"{outside} px elsewhere")
        # seen obliquely, partly behind fins, dome and the force arrow: a sixth of the disc
        assert inside >= np.pi * rad ** 2 / 6, "hull colour missing where the hull is"
        assert outside <= 0.1 * inside, "hull colour where the hull is not"
    # it moved: at the 10-s place there is hull colour at 10 s and none at 0 s
    u, v, _ = hull_pixel(res, view, 10.0)
    win = (slice(int(v) - 4, int(v) + 5), slice(int(u) - 4, int(u) + 5))
    assert masks[10.0][win].mean() > 0.5 and masks[0.0][win].mean() < 0.1


def test_every_geom_type_is_drawn_in_the_browser(capsys):
    """The all-geom fixture of test_viz.py in the browser: the yellow ellipsoid (material
    colour) and the blue box (own rgba over a grey material) are both on screen. The
    screenshot is kept for a person to check the cylinder's flat ends and the capsule's
    round ones."""
    browser = chromium()
    import mujoco
    from test_viz import FIXTURE_XML, fixture_result, identity_qpos
    model = mujoco.MjModel.from_xml_string(FIXTURE_XML)
    view = build_view(fixture_result(model), speed=1.0, model=model, qpos_fn=identity_qpos)
    ARTIFACTS.mkdir(exist_ok=True)
    html = write_html(view, ARTIFACTS / "all-geoms.html")
    png = ARTIFACTS / "all-geoms.png"
    png.unlink(missing_ok=True)
    img = screenshot(browser, f"{html.resolve().as_uri()}#t=0&nolegend", png)
    with capsys.disabled():
        print(f"\n  screenshot: {png}")
    yellow = hull_coloured(img).sum()
    px = img.reshape(-1, 3).astype(int)
    # rgba 0.1 0.2 0.9 lit: r/b ~ 0.11, g/b ~ 0.22 (the sky gradient has r/b >= 0.22)
    r, g, b = px.T
    blue = np.sum((b > 100) & (r < 0.16 * b) & (g > 0.12 * b) & (g < 0.32 * b))
    assert yellow > 500 and blue > 30, (yellow, blue)


# ---- what is drawn against what the readout says, while the recording plays -------------
def probe(browser: str, html: Path, budget_ms: int = 8000) -> list[dict]:
    """The page's ``#probe`` rows (after each drawn frame: animator time, readout text,
    probed nodes' colour and scale) from a headless Chromium playing ``html``."""
    import html as html_lib
    import json
    with tempfile.TemporaryDirectory() as profile:
        cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
               "--enable-unsafe-swiftshader", "--no-first-run", "--disable-extensions",
               "--disable-dev-shm-usage", f"--user-data-dir={profile}",
               "--window-size=800,600", f"--virtual-time-budget={budget_ms}", "--dump-dom",
               f"{html.resolve().as_uri()}#probe"]
        proc = subprocess.run(cmd, capture_output=True, timeout=180, text=True)
    found = list(re.finditer(r"<pre id=\"mjdob-probe\">(.*?)</pre>", proc.stdout, re.S))[-1:]
    found = found[0] if found else None
    assert found, f"no probe in the page: {proc.stderr[-2000:]}"
    return json.loads(html_lib.unescape(found.group(1)))


def readout(row: dict, label: str) -> str:
    for line in row["text"].splitlines():
        if line.startswith(label + " = "):
            return line[len(label) + 3:]
    raise AssertionError(f"no readout {label!r} in {row['text']!r}")


def frame_of(view, row) -> float:
    return row["time"] * view.replay.fps


def playing(rows: list[dict], view) -> list[dict]:
    """Rows drawn while the recording played (past frame 1, before the last)."""
    n = view.replay.rows.size
    out = [r for r in rows if 1 < frame_of(view, r) < n - 2]
    assert len({round(frame_of(view, r)) for r in out}) >= 3, \
        f"the recording did not play: frames {[frame_of(view, r) for r in rows][:20]}"
    return out


def test_hvac_colours_match_the_readout_while_playing(capsys):
    """The issue-22 bug: during playback the room was drawn at 18 degC under a readout of
    26.91 degC (the readout was set by a timer, the picture by the animation frame). Now:
    in every probed frame the readout text is the one of the frame drawn, and the air's
    and the walls' colours are temperature_rgb of the temperatures it prints (within the
    colour change of one frame, the animation interpolating between keyframes)."""
    from mjdob.viz.numbers import readout_texts
    from mjdob.viz.overlays import Room, temperature_rgb
    browser = chromium()
    view = build_view(mjdob.run(mjdob.get_scenario("hvac-paper")))
    ARTIFACTS.mkdir(exist_ok=True)
    html = write_html(view, ARTIFACTS / "hvac-paper-probe.html")
    room = next(layer for layer in view.layers if isinstance(layer, Room))
    # the colour scale the legend states
    scale = next(re.search(r"colour blue (\S+) degC .* red (\S+) degC", line)
                 for line in view.legend if "colour blue" in line)
    lo, hi = float(scale.group(1)), float(scale.group(2))
    rows = playing(probe(browser, html, 15000), view)
    texts = {lab: readout_texts(v, unit) for lab, unit, v in view.readouts}
    worst = 0.0
    for row in rows:
        f = frame_of(view, row)
        lab_air, lab_wall = "air x1", "walls x2"
        # the text shown is the text of the frame drawn (within the frame being crossed)
        near = {int(np.floor(f)), int(np.ceil(f))}
        assert readout(row, lab_air) in {texts[lab_air][k] for k in near}, (f, row["text"])
        for node, lab, rgb in (("mjdob/room/air", lab_air, room.air),
                               ("mjdob/room/wall_n", lab_wall, room.walls)):
            shown = float(readout(row, lab).split()[0])
            want = temperature_rgb(np.array([shown]), lo, hi)[0]
            err = float(np.max(np.abs(np.array(row["nodes"][node]["color"]) - want)))
            worst = max(worst, err)
            # the keyframes interpolate: allow the colour change across this frame
            step = float(np.max(np.abs(rgb[max(near)] - rgb[min(near)])))
            assert err <= step + 0.01, (f, lab, shown, row["nodes"][node]["color"], want)
    with capsys.disabled():
        print(f"\n  hvac: {len(rows)} frames probed while playing, colour vs readout within "
              f"{worst:.4f}")


@pytest.mark.parametrize("name, overrides", [("ucat-paper", ["horizon=12"]),
                                             ("amb-paper", ["horizon=0.3"])])
def test_force_and_estimate_arrows_match_their_readouts_while_playing(name, overrides, capsys):
    """U-CAT and AMB: the red arrow of the injected force and the blue one of the estimate
    are k x |F| long (k the stated m per N) where the readout prints |F|, in every probed
    frame of the playing recording."""
    from mjdob.viz.overlays import ForceArrow
    browser = chromium()
    res = mjdob.run(mjdob.apply_overrides(mjdob.get_scenario(name), overrides))
    view = build_view(res)
    ARTIFACTS.mkdir(exist_ok=True)
    html = write_html(view, ARTIFACTS / f"{name}-probe.html")
    arrows = {layer.root.rsplit("/", 1)[1]: layer for layer in view.layers
              if isinstance(layer, ForceArrow)}
    assert {"force", "estimate"} <= set(arrows), arrows
    labels = {"force": "|force|" if name == "ucat-paper" else "force",
              "estimate": "|estimate|" if name == "ucat-paper" else "estimate"}
    rows = playing(probe(browser, html), view)
    checked = 0
    for row in rows:
        for key, arrow in arrows.items():
            node = row["nodes"][f"mjdob/overlay/{key}/shaft"]
            value = abs(float(readout(row, labels[key]).split()[0]))
            unit = readout(row, labels[key]).split()[1]
            value *= {"N": 1.0, "mN": 1e-3, "uN": 1e-6, "kN": 1e3}[unit]
            if value * arrow.k <= 0.2 * arrow.r:      # drawn hidden below that length
                continue
            # lengths change between frames: allow the change over one frame
            L = np.linalg.norm(arrow.forces, axis=1) * arrow.k
            step = float(np.max(np.abs(np.diff(L)))) if L.size > 1 else 0.0
            assert abs(node["scale"][1] - value * arrow.k) <= step + 2e-3 * L.max(), \
                (name, key, frame_of(view, row), node["scale"], value * arrow.k)
            checked += 1
    assert checked >= 3
    with capsys.disabled():
        print(f"\n  {name}: {checked} arrow lengths checked against their readouts")


# ---- ghost runs of a sweep ---------------------------------------------------------------
GHOST_SWEEP = """base = "hvac-paper"
replicates = 26
[set]
horizon = 7200.0
[grid]
"controller.use_estimate" = ["none", "continuous"]
[random]
"mismatch.C1" = { dist = "uniform", low = -0.2, high = 0.2 }
[[requirement]]
name = "x2 within 0.5 K"
metric = "steady_max_tracking_error"
label = "x2"
bound = 0.5
window = "last third"
"""


def test_view_sweep_draws_52_ghost_runs_coloured_by_verdict_in_the_browser(tmp_path, capsys):
    """mjdob view --sweep over a 52-run sweep kept with --keep-results: the page shows 52
    ghost lines and the nominal one, each drawn (in Chromium's scene) in the colour of its
    run's verdict as recomputed here from runs.csv and the requirement, and the screenshot
    has both colours on screen."""
    from mjdob.cli import main
    from mjdob.requirements import lost, parse
    from mjdob.sweep_files import read_sweep
    from mjdob.viz.ghosts import FAIL_RGB, NOMINAL_RGB, PASS_RGB
    browser = chromium()
    spec = tmp_path / "ghosts.toml"
    spec.write_text(GHOST_SWEEP)
    out, html = tmp_path / "sweep", ARTIFACTS / "ghosts-hvac.html"
    ARTIFACTS.mkdir(exist_ok=True)
    assert main(["-q", "sweep", str(spec), "--out", str(out), "--keep-results"]) == 0
    assert main(["view", "--sweep", str(out), "--html", str(html)]) == 0
    meta, rows = read_sweep(out)
    reqs = parse(meta["requirement"])
    want = {f"mjdob/ghosts/run_{int(r['run']):07d}": FAIL_RGB if lost(reqs, r) else PASS_RGB
            for r in rows}
    want["mjdob/ghosts/nominal"] = NOMINAL_RGB
    assert len(want) == 53 and 0 < sum(v == FAIL_RGB for v in want.values()) < 52
    row = probe(browser, html, 3000)[-1]
    drawn = {p: n for p, n in row["nodes"].items() if p.startswith("mjdob/ghosts/")}
    assert set(drawn) == set(want)
    for path, node in drawn.items():
        rgb = np.round(np.array(node["color"]) * 255).astype(int)
        assert node["visible"] and tuple(rgb) == tuple((want[path] >> s) & 255
                                                       for s in (16, 8, 0)), path
    # on screen: the pixels that change when the ghosts are hidden are their colours
    shots = {}
    for tag, extra in (("shown", ""), ("hidden", "&hide=mjdob/ghosts")):
        png = ARTIFACTS / f"ghosts-hvac-{tag}.png"
        png.unlink(missing_ok=True)
        shots[tag] = screenshot(browser, f"{html.resolve().as_uri()}#t=3600&nolegend{extra}",
                                png).astype(int)
    changed = np.abs(shots["shown"] - shots["hidden"]).sum(axis=2) > 30
    r, g, b = (shots["shown"][..., k][changed] for k in range(3))
    teal, red = int(np.sum((g > r + 40) & (b > r + 40))), int(np.sum((r > g + 60) & (r > b + 60)))
    with capsys.disabled():
        print(f"\n  ghosts: {len(drawn) - 1} runs + nominal drawn in their colours; "
              f"{int(changed.sum())} px change when they are hidden: {teal} teal, {red} red")
    assert teal > 100 and red > 100
