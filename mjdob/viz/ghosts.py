"""Monte Carlo "ghost" trajectories: every kept run of a sweep (``mjdob sweep
--keep-results``) drawn as a faint line over the nominal run's own 3D view, green where
the run meets the sweep's requirements (teal: the reference path is already green) and
red where it does not, the nominal run as a
solid black line (``mjdob view --sweep DIR``).

What a run's line is depends on the plant and is the plant view's own ``View.trace`` (a
U-CAT run's hull path, an AMB run's rotor orbit (x1, x1') on the gauge, an HVAC run's air
temperature across the room's back wall), so every line sits in the nominal view's scene.
"""
from __future__ import annotations

from pathlib import Path

import meshcat.geometry as mg
import numpy as np

from ..errors import ConfigError, ResultError
from ..results import Result
from .scene import ROOT, Layer, View

#: pass / fail / nominal colours (the nominal line is opaque, the ghosts see-through)
PASS_RGB, FAIL_RGB, NOMINAL_RGB = 0x17BECF, 0xD62728, 0x111111
GHOST_OPACITY = 0.7
#: points kept per line (a 60-s U-CAT run has 6000 rows; the page stays small)
MAX_POINTS = 400


class GhostLines(Layer):
    """Fixed polylines, one node each under ``mjdob/ghosts/``: ``lines`` of (N, 3) points,
    ``colours`` 0xRRGGBB, the ``opacity`` of each."""

    def __init__(self, lines: list[np.ndarray], colours: list[int], opacities: list[float],
                 names: list[str], board: tuple | None = None):
        self.lines, self.colours, self.opacity, self.names = lines, colours, opacities, names
        self.board = board

    def path(self, name: str) -> str:
        return f"{ROOT}/ghosts/{name}"

    def draw(self, vis) -> None:
        if self.board is not None:
            centre, size = self.board
            vis[f"{ROOT}/ghost_board"].set_object(
                mg.Box([float(s) for s in size]), mg.MeshLambertMaterial(color=0xFFFFFF))
            T = np.eye(4)
            T[:3, 3] = centre
            vis[f"{ROOT}/ghost_board"].set_transform(T)
        for pts, rgb, op, name in zip(self.lines, self.colours, self.opacity, self.names):
            if len(pts) < 2:
                continue
            mat = mg.LineBasicMaterial(color=rgb, opacity=op, transparent=op < 1)
            vis[self.path(name)].set_object(
                mg.Line(mg.PointsGeometry(np.asarray(pts, dtype=np.float32).T), mat))


def thin(points: np.ndarray, n: int = MAX_POINTS) -> np.ndarray:
    """At most ``n`` points of a polyline, the first and last kept."""
    points = np.asarray(points, dtype=float)
    if len(points) <= n:
        return points
    return points[np.unique(np.linspace(0, len(points) - 1, n).astype(int))]


def kept_runs(folder: Path) -> tuple[dict, list[dict], list[tuple[dict, Path]]]:
    """(sweep.json, runs.csv rows, [(row, result folder)]) of a sweep folder whose runs
    were kept (``--keep-results``)."""
    from ..sweep_files import read_sweep
    folder = Path(folder)
    meta, rows = read_sweep(folder)
    kept = [(row, folder / "results" / f"run_{int(row['run']):07d}") for row in rows]
    kept = [(row, p) for row, p in kept if (p / "summary.json").is_file()]
    if not kept:
        raise ConfigError(f"--sweep: {folder} holds no kept runs (results/run_NNNNNNN); "
                          "run the sweep with --keep-results")
    return meta, rows, kept


def nominal_scenario(meta: dict):
    """The sweep's base scenario with its [set] overrides: no grid or random factor."""
    from ..sweep import base_scenario, spec_from_dict
    return base_scenario(spec_from_dict(meta["spec"]))


def ghost_view(folder: str | Path, nominal: Result, view: View,
               limit: int | None = None) -> View:
    """``view`` (the nominal run's) with every kept run of the sweep in ``folder`` as a
    ghost line coloured by its verdict (see the module), and the nominal line solid."""
    from ..requirements import lost, parse
    if view.trace is None:
        raise ConfigError(f"--sweep: the {nominal.spec.get('plant')!r} view draws no ghost "
                          "trajectories")
    meta, _rows, kept = kept_runs(Path(folder))
    reqs = parse(meta.get("requirement", []))
    lines, colours, opacities, names, n_fail = [], [], [], [], 0
    for row, path in kept[:limit]:
        try:
            res = Result.load(path)
        except ResultError:
            continue
        if res.t.size < 2:
            continue
        failed = lost(reqs, row)
        n_fail += failed
        lines.append(thin(view.trace(res)))
        colours.append(FAIL_RGB if failed else PASS_RGB)
        opacities.append(GHOST_OPACITY)
        names.append(f"run_{int(row['run']):07d}")
    drawn = len(lines)
    lines.append(thin(view.trace(nominal)))
    colours.append(NOMINAL_RGB)
    opacities.append(1.0)
    names.append("nominal")
    layer = GhostLines(lines, colours, opacities, names, view.trace_board)
    view.layers.append(layer)
    view.ghosts = {n: (c, o) for n, c, o in zip(names, colours, opacities)}
    view.probes += [layer.path(n) for n in names]
    view.focus = np.concatenate([view.focus, *[pts for pts in lines if len(pts)]])
    view.has_floor = view.has_floor
    what = ", ".join(r.title for r in reqs) or "status ok"
    view.legend += [
        f"{drawn} ghost runs of the sweep {Path(folder).name} ({view.trace_words}): teal "
        f"{drawn - n_fail} meet the requirements ({what}), red {n_fail} do not",
        "black, solid: the nominal run (the sweep's base and [set], no factor), which "
        "plays; the ghosts are faint",
    ]
    return view
