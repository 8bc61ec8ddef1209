"""MuJoCo geoms as meshcat (three.js) objects, read from the compiled ``MjModel`` only.

The two libraries describe the same shapes differently; this module is the one place that
converts, and the tests check every conversion against MuJoCo's own ray caster:

=============  ==============================  =========================================
MuJoCo type    MuJoCo ``geom_size``            meshcat / three.js
=============  ==============================  =========================================
box            half-lengths (a, b, c)          ``BoxGeometry`` full lengths (2a, 2b, 2c)
sphere         radius r                        ``SphereGeometry`` radius r
ellipsoid      semi-axes (a, b, c)             unit sphere scaled by diag(a, b, c)
cylinder       radius r, half-length h, axis z ``CylinderGeometry`` height 2h, axis **y**:
                                               rotated +90 deg about x (y -> z)
capsule        radius r, half-length h, axis z no capsule in three.js r129: a triangle
                                               mesh built here, axis z
plane          half-extents (a, b), 0 = inf.   ``PlaneGeometry`` 2a x 2b in the xy plane
mesh           (compiled vertices and faces)   ``BufferGeometry`` from ``mesh_vert`` /
                                               ``mesh_face`` (already in the geom frame)
hfield, sdf    --                              not drawn (listed in ``skipped``)
=============  ==============================  =========================================

Colours follow MuJoCo's renderer: a geom with a material takes the material's rgba unless
its own rgba differs from the default (0.5, 0.5, 0.5, 1).
"""
from __future__ import annotations

from dataclasses import dataclass

import meshcat.geometry as mg
import mujoco
import numpy as np

#: extent drawn for an infinite plane (size 0), m
INFINITE_PLANE = 20.0
_DEFAULT_RGBA = np.array([0.5, 0.5, 0.5, 1.0], dtype=np.float32)


class PlaneGeometry(mg.Geometry):
    """three.js ``PlaneGeometry``: a width x height rectangle in the xy plane, normal +z."""

    def __init__(self, width: float, height: float):
        super().__init__()
        self.width, self.height = float(width), float(height)

    def lower(self, object_data):
        return {"uuid": self.uuid, "type": "PlaneGeometry", "width": self.width,
                "height": self.height, "widthSegments": 1, "heightSegments": 1}


@dataclass
class Shape:
    """One drawable geom: the meshcat geometry and the fixed transform from the three.js
    primitive's own frame to the MuJoCo geom frame (identity except for cylinders)."""

    geometry: mg.Geometry
    correction: np.ndarray


def pose(pos, quat) -> np.ndarray:
    """4x4 homogeneous transform from a position and a MuJoCo quaternion (w, x, y, z)."""
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=float))
    T = np.eye(4)
    T[:3, :3] = mat.reshape(3, 3)
    T[:3, 3] = pos
    return T


def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


#: three.js cylinders run along y; MuJoCo's along z. Rx(+90 deg) maps y to z.
Y_TO_Z = rot_x(np.pi / 2)


def capsule_mesh(radius: float, half_length: float, n_around: int = 32,
                 n_cap: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) and triangles (M, 3) of a capsule along z: a sphere of ``radius``
    cut at its equator, the halves moved to z = +-half_length (two equator rings)."""
    polar = np.concatenate([np.linspace(0, np.pi / 2, n_cap + 1),
                            np.linspace(np.pi / 2, np.pi, n_cap + 1)])
    shift = np.concatenate([np.full(n_cap + 1, half_length), np.full(n_cap + 1, -half_length)])
    az = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    P, A = np.meshgrid(polar, az, indexing="ij")
    verts = np.stack([radius * np.sin(P) * np.cos(A), radius * np.sin(P) * np.sin(A),
                      radius * np.cos(P) + shift[:, None]], axis=-1).reshape(-1, 3)
    faces = []
    rows = len(polar)
    for i in range(rows - 1):
        for j in range(n_around):
            a, b = i * n_around + j, i * n_around + (j + 1) % n_around
            c, d = a + n_around, b + n_around
            faces += [(a, c, b), (b, c, d)]
    return verts, np.array(faces, dtype=np.uint32)


def geom_shape(model: mujoco.MjModel, g: int) -> Shape | None:
    """The meshcat shape of geom ``g``; None for types that are not drawn."""
    t, size = int(model.geom_type[g]), model.geom_size[g]
    G = mujoco.mjtGeom
    eye = np.eye(4)
    if t == G.mjGEOM_BOX:
        return Shape(mg.Box(list(2.0 * size[:3])), eye)
    if t == G.mjGEOM_SPHERE:
        return Shape(mg.Sphere(float(size[0])), eye)
    if t == G.mjGEOM_ELLIPSOID:
        return Shape(mg.Ellipsoid(list(size[:3])), eye)
    if t == G.mjGEOM_CYLINDER:
        return Shape(mg.Cylinder(height=2.0 * float(size[1]), radius=float(size[0])), Y_TO_Z)
    if t == G.mjGEOM_CAPSULE:
        v, f = capsule_mesh(float(size[0]), float(size[1]))
        return Shape(mg.TriangularMeshGeometry(v, f), eye)
    if t == G.mjGEOM_PLANE:
        w, h = (2 * s if s > 0 else INFINITE_PLANE for s in size[:2])
        return Shape(PlaneGeometry(w, h), eye)
    if t == G.mjGEOM_MESH:
        v, f = mesh_arrays(model, int(model.geom_dataid[g]))
        return Shape(mg.TriangularMeshGeometry(v, f), eye)
    return None


def mesh_arrays(model: mujoco.MjModel, mesh_id: int) -> tuple[np.ndarray, np.ndarray]:
    """Compiled vertices and faces of one mesh (MuJoCo stores them in the geom frame)."""
    va, vn = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
    fa, fn = model.mesh_faceadr[mesh_id], model.mesh_facenum[mesh_id]
    return (np.array(model.mesh_vert[va:va + vn]),
            np.array(model.mesh_face[fa:fa + fn], dtype=np.uint32))


def geom_rgba(model: mujoco.MjModel, g: int) -> np.ndarray:
    """Colour as MuJoCo's renderer picks it (material unless the geom's own rgba is set).

    Textures are not drawn; a textured material gets its texture's mean colour instead
    (a checker floor becomes its average grey rather than white)."""
    rgba = np.array(model.geom_rgba[g], dtype=np.float32)
    mat = int(model.geom_matid[g])
    if mat >= 0 and np.array_equal(rgba, _DEFAULT_RGBA):
        rgba = np.array(model.mat_rgba[mat], dtype=np.float32)
        rgba[:3] *= texture_mean_rgb(model, mat)
    return rgba


def texture_mean_rgb(model: mujoco.MjModel, mat: int) -> np.ndarray:
    """Mean colour in [0, 1] of a material's RGB texture (ones when it has none)."""
    ids = np.atleast_1d(model.mat_texid[mat])   # one per texture role in MuJoCo >= 3.2
    tex = int(np.max(ids))
    if tex < 0:
        return np.ones(3, dtype=np.float32)
    n = int(model.tex_width[tex] * model.tex_height[tex])
    ch = int(model.tex_nchannel[tex])
    pix = np.asarray(model.tex_data[model.tex_adr[tex]:model.tex_adr[tex] + n * ch]).reshape(n, ch)
    mean = pix[:, :3].mean(axis=0) / 255.0 if ch >= 3 else np.repeat(pix.mean() / 255.0, 3)
    return mean.astype(np.float32)


def rgb_hex(rgba) -> int:
    """0xRRGGBB from an rgb(a) in [0, 1]."""
    r, g, b = (int(round(255 * float(np.clip(c, 0, 1)))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def material(rgba) -> mg.MeshPhongMaterial:
    alpha = float(rgba[3])
    return mg.MeshPhongMaterial(color=rgb_hex(rgba), opacity=alpha, transparent=alpha < 1.0)


def visible_geom(model: mujoco.MjModel, g: int, groups=(0, 1, 2)) -> bool:
    """Drawn like MuJoCo's viewer by default: groups 0-2 shown, invisible (alpha 0) not."""
    return int(model.geom_group[g]) in groups and geom_rgba(model, g)[3] > 0


def name_of(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int, prefix: str) -> str:
    """A meshcat path element: the MJCF name (no '/'), else ``prefix`` + index."""
    name = mujoco.mj_id2name(model, obj, i)
    return (name or f"{prefix}{i}").replace("/", "_")
