"""The planar pose references' rows r, r', r'' of (X, Y, psi) for compiled loops, written
once: :class:`mjdob.references.Circle` and
:class:`mjdob.references.Transfer` (issue 20: turn on the spot, quintic onto the circle,
then the circle).

Plain functions over one :class:`PoseReference` record (members stacked on the leading
axis), in the subset of Python that numba compiles; the U-CAT kernel jits them. The numpy
classes stay the independent reference they are tested against (tests/test_reference_tick.py):
the numbers here are packed from them (:func:`pack`) with the same operations, so the rows
agree bit for bit.

The circle: ``th = th0 + omega (t - t0)``, row k of (X, Y) ``amp_k cos / sin(th + k pi/2)``
(``amp_k = radius omega^k``, :func:`mjdob.references.circle_rows`), the centre added to
row 0. A Circle's psi is its one quintic piece, held at ``held`` after it; a Transfer's,
after the join ``t0``, ``(th + heading) + wrap`` at rate omega. Before the join a Transfer
holds ``start`` and runs each piece (output ``out``) on [t_begin, t_end); a psi piece that
is over holds ``held``.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

#: kinds of pose reference
CIRCLE, TRANSFER = 0, 1
#: the most quintic pieces of one reference (Transfer: the turn, the heading onto the
#: join, X and Y)
MAX_PIECES = 4


class PoseReference(NamedTuple):
    """A group's pose references, stacked over members b (leading axis B).

    kind (B,) CIRCLE or TRANSFER; th0, omega, t0 (B,) the circle's angle th0 at time t0
    (rad, rad/s, s); center (B, 2) m; amp (B, 3) radius omega^k; heading, wrap (B,) the
    heading's offset on the circle and its branch (Transfer; rad); start (B, 3) the pose
    held before a piece starts (Transfer); n_pieces (B,); t_begin, t_end, held (B, P) each
    piece's interval (s) and its held value after it; out (B, P) the output it drives
    (0 X, 1 Y, 2 psi); dc (B, P, 6, 6) each piece's derivative coefficients, row k the
    k-th derivative's (lowest power first, zero-padded)."""

    kind: np.ndarray
    th0: np.ndarray
    omega: np.ndarray
    t0: np.ndarray
    center: np.ndarray
    amp: np.ndarray
    heading: np.ndarray
    wrap: np.ndarray
    start: np.ndarray
    n_pieces: np.ndarray
    t_begin: np.ndarray
    t_end: np.ndarray
    held: np.ndarray
    out: np.ndarray
    dc: np.ndarray


def horner(c, s):
    """sum c_j s^j, highest power first (references._horner; zero padding changes
    nothing)."""
    acc = 0.0
    for j in range(c.shape[0] - 1, -1, -1):
        acc = acc * s + c[j]
    return acc


def _circle_xy(P, b, t, R):
    """Rows 0..2 of the circle's (X, Y) at t into R[:, :2]; returns the angle th."""
    th = P.th0[b] + P.omega[b] * (t - P.t0[b])
    for k in range(3):
        a = P.amp[b, k]
        R[k, 0] = a * math.cos(th + k * math.pi / 2)
        R[k, 1] = a * math.sin(th + k * math.pi / 2)
    R[0, 0] += P.center[b, 0]
    R[0, 1] += P.center[b, 1]
    return th


def pose_rows(P, b, t, R):
    """Rows r, r', r'' (R (3, 3): row k, column X, Y, psi) of member b's reference at t."""
    if P.kind[b] == CIRCLE:
        _circle_xy(P, b, t, R)
        if t >= P.t_end[b, 0]:          # references.Quintic: held after its duration
            R[0, 2], R[1, 2], R[2, 2] = P.held[b, 0], 0.0, 0.0
        else:
            s = max(t, 0.0)
            for k in range(3):
                R[k, 2] = horner(P.dc[b, 0, k], s)
        return
    if t >= P.t0[b]:                    # on the circle, nose along it
        th = _circle_xy(P, b, t, R)
        R[0, 2] = (th + P.heading[b]) + P.wrap[b]
        R[1, 2], R[2, 2] = P.omega[b], 0.0
        return
    for i in range(3):
        R[0, i] = P.start[b, i]
        R[1, i], R[2, i] = 0.0, 0.0
    for p in range(P.n_pieces[b]):
        i = P.out[b, p]
        if P.t_begin[b, p] <= t < P.t_end[b, p]:
            for k in range(3):
                R[k, i] = horner(P.dc[b, p, k], t - P.t_begin[b, p])
        elif t >= P.t_end[b, p] and i == 2:
            R[0, i] = P.held[b, p]


# ---- packing (Python side) ---------------------------------------------------------------
def supported(ref) -> bool:
    """Whether :func:`pack` knows this reference: exactly a Transfer, or exactly a Circle
    whose heading is a Quintic (a subclass may change what the rows are)."""
    from .references import Circle, Quintic, Transfer
    if type(ref) is Transfer:
        return True
    return type(ref) is Circle and type(getattr(ref, "psi", None)) is Quintic


def kind_of(ref) -> int:
    """TRANSFER or CIRCLE: the record's kind of a :func:`supported` reference."""
    from .references import Transfer
    return TRANSFER if type(ref) is Transfer else CIRCLE


def _dc_table(dcs) -> np.ndarray:
    dc = np.zeros((6, 6))
    for i, c in enumerate(dcs[:6]):
        dc[i, :len(c)] = c
    return dc


def pack(refs) -> PoseReference:
    """The members' references (each :func:`supported`) as one record, numbers computed
    as the numpy classes compute them."""
    from .references import _horner, derivative_coefficients, quintic_coefficients
    B = len(refs)
    f = lambda *shape: np.zeros((B,) + shape)  # noqa: E731
    P = PoseReference(np.zeros(B, np.int64), f(), f(), f(), f(2), f(3), f(), f(), f(3),
                      np.zeros(B, np.int64), f(MAX_PIECES), f(MAX_PIECES), f(MAX_PIECES),
                      np.zeros((B, MAX_PIECES), np.int64), f(MAX_PIECES, 6, 6))
    for b, ref in enumerate(refs):
        if kind_of(ref) == TRANSFER:
            p = ref.p
            P.kind[b] = TRANSFER
            P.th0[b], P.omega[b], P.t0[b] = p.join_angle, p.omega, p.duration
            radius, P.heading[b], P.wrap[b] = p.radius, p.heading_offset, ref.wrap
            P.center[b], P.start[b] = p.center, p.start
            P.n_pieces[b] = len(ref.pieces)
            for j, (t0, t1, i, dc) in enumerate(ref.pieces):
                P.t_begin[b, j], P.t_end[b, j], P.out[b, j] = t0, t1, i
                P.held[b, j] = _horner(dc[0], t1 - t0)
                P.dc[b, j] = _dc_table(dc)
        else:
            p, psi = ref.p, ref.psi
            P.kind[b] = CIRCLE
            P.th0[b], P.omega[b], P.t0[b] = p.phase, p.omega, 0.0
            radius = p.radius
            P.center[b] = p.center
            P.n_pieces[b] = 1
            P.t_begin[b, 0], P.t_end[b, 0], P.held[b, 0], P.out[b, 0] = \
                0.0, psi.duration, psi.end, 2
            dcs = derivative_coefficients(   # as Quintic computes its own
                quintic_coefficients(psi.start, psi.end, psi.duration), 5)
            P.dc[b, 0] = _dc_table(dcs)
        for k in range(3):   # as circle_rows computes them
            P.amp[b, k] = radius * p.omega**k
    return P
