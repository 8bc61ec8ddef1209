"""A recorded meshcat HTML file opened in a real (headless) Chromium: the U-CAT hull is
drawn, in its colour, where a pinhole camera model says the recorded pose puts it.

Skips when no Chromium is installed, except in CI (``CI=true`` or
``MJDOB_REQUIRE_BROWSER=1``, set by ``.ci/run``, which installs Debian's chromium), where
a missing browser fails the test. The screenshots are kept under ``test-artifacts/``.
"""
from __future__ import annotations

import colorsys
import os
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
