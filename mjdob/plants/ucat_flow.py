"""A water current's force on U-CAT, written once: plain functions in the subset of Python
that numba compiles. :class:`mjdob.disturbances.Current` and ``UCATPlant.flow_wrench``
call them (the generic loop); the U-CAT kernel calls their jitted versions, so both loops
evaluate the state-dependent term with the same operations.

The field and the force are described in :class:`mjdob.disturbances.Current`."""
from __future__ import annotations

import math


def current_velocity(speed, direction, cx, cy, width, X, Y):
    """The current's world velocity (vx, vy), m/s, at (X, Y): a jet along ``direction``
    through (cx, cy) with a Gaussian profile of half width ``width`` (0: uniform)."""
    c, s = math.cos(direction), math.sin(direction)
    v = speed
    if width > 0:
        across = (-s * (X - cx) + c * (Y - cy)) / width
        v *= math.exp(-(across * across))
    return v * c, v * s


def flow_wrench(Xuu, Yvv, psi, Xd, Yd, vx, vy):
    """World wrench (Fx, Fy, Mz) that a current of world velocity (vx, vy) adds at heading
    ``psi`` and world velocity (Xd, Yd): eq. (28)'s quadratic damping on the velocity
    relative to the water, ``F_body = (Xuu (u|u| - u_r|u_r|), Yvv (v|v| - v_r|v_r|))``."""
    c, s = math.cos(psi), math.sin(psi)
    uu, vv = c * Xd + s * Yd, -s * Xd + c * Yd
    ur, vr = uu - (c * vx + s * vy), vv - (-s * vx + c * vy)
    f1 = Xuu * (uu * abs(uu) - ur * abs(ur))
    f2 = Yvv * (vv * abs(vv) - vr * abs(vr))
    return c * f1 - s * f2, s * f1 + c * f2, 0.0
