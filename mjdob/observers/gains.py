"""Gain design: characteristic polynomials from poles, observability, pole placement.

Used by the ESO (eq. (23): ``A - L C`` Hurwitz) and the generalized BDO (eq. (6)).
"""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError


def pole_list(poles) -> str:
    """Poles for a message, as a list of plain numbers: ``[-1.0, (-2+3j)]``, whether they
    came from the spec (floats) or from numpy (whose scalars print as ``np.float64(..)``);
    a complex value with a zero imaginary part prints as its real part."""
    def one(v):
        v = complex(v)
        return repr(v.real) if v.imag == 0 else repr(v)
    return "[" + ", ".join(one(v) for v in np.ravel(np.asarray(poles, dtype=complex))) + "]"


def check_poles(field: str, poles, n: int | None = None) -> np.ndarray:
    """Poles as a complex array: finite, in the open left half-plane, conjugates paired."""
    try:
        p = np.asarray(poles, dtype=complex).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"{field}: expected a list of poles (1/s), got {poles!r}") from None
    if n is not None and p.size != n:
        raise ConfigError(f"{field}: expected {n} poles, got {p.size} ({pole_list(poles)})")
    if not np.all(np.isfinite(p)):
        raise ConfigError(f"{field}: poles must be finite, got {pole_list(poles)}")
    if np.any(p.real >= 0):
        raise ConfigError(f"{field}: every pole must have a negative real part "
                          f"(a stable error system), got {pole_list(poles)}")
    coeffs = np.poly(p)
    if np.max(np.abs(coeffs.imag)) > 1e-9 * np.max(np.abs(coeffs)):
        raise ConfigError(f"{field}: complex poles must come in conjugate pairs, "
                          f"got {pole_list(poles)}")
    return p


def char_poly(poles) -> np.ndarray:
    """Real coefficients [1, c1, ..., cn] of prod (s - p_i)."""
    return np.real(np.poly(np.asarray(poles, dtype=complex)))


def observability_matrix(A: np.ndarray, C: np.ndarray) -> np.ndarray:
    """[C; CA; ...; CA^(n-1)]."""
    n = A.shape[0]
    rows = [C]
    for _ in range(n - 1):
        rows.append(rows[-1] @ A)
    return np.vstack(rows)


def check_observable(A: np.ndarray, C: np.ndarray, what: str = "extended system") -> None:
    """Refuse an unobservable pair (A, C) with an error naming the rank."""
    n = A.shape[0]
    rank = int(np.linalg.matrix_rank(observability_matrix(A, C)))
    if rank < n:
        raise ConfigError(f"observer: the {what} is not observable: observability matrix has "
                          f"rank {rank}, but there are {n} (extended) states; an observer "
                          "cannot estimate them all from this output")


def _gain(A: np.ndarray, C: np.ndarray, p: np.ndarray) -> np.ndarray:
    """L with eig(A - L C) = p: Ackermann for one output, scipy's place_poles for several
    (the callers check observability and the placed polynomial)."""
    n = A.shape[0]
    if C.shape[0] == 1:
        coeffs = char_poly(p)
        phi = sum(c * np.linalg.matrix_power(A, n - i) for i, c in enumerate(coeffs))
        e_n = np.zeros((n, 1))
        e_n[-1, 0] = 1.0
        O = observability_matrix(A, C)
        L = phi @ np.linalg.solve(O, e_n)
        # One step of iterative refinement. The placed coefficients are linear in L,
        # det(sI - A + L C) = a(s) + C adj(sI - A) L, i.e. c = a + T_a O L (T_a the lower
        # triangular Toeplitz matrix of A's own coefficients), so the residual gives the
        # correction; Ackermann alone loses cond(O) u of L, which for a badly scaled
        # plant (HVAC: cond(O) ~ 1e13) is more than the placement check allows.
        a = np.real(np.poly(A))
        T = np.array([[a[i - j] if i >= j else 0.0 for j in range(n)] for i in range(n)])
        M = T @ O
        return L - np.linalg.solve(M, a[1:] + M @ L[:, 0] - coeffs[1:])[:, None]
    # imported here, not at the top: scipy.signal costs ~0.6 s, and only designs with
    # several outputs need it
    import scipy.signal
    return scipy.signal.place_poles(A.T, C.T, p).gain_matrix.T


def place_observer(A: np.ndarray, C: np.ndarray, poles) -> np.ndarray:
    """L such that eig(A - L C) are ``poles`` (Ackermann for one output, else scipy)."""
    A = np.asarray(A, float)
    C = np.atleast_2d(np.asarray(C, float))
    n = A.shape[0]
    p = check_poles("observer.poles", poles, n)
    check_observable(A, C)
    L = _gain(A, C, p)
    want = char_poly(p)
    # relative per coefficient: a Hurwitz polynomial's coefficients are all positive
    check_placement("observer.poles: placement", A - L @ C, want, np.abs(want), p,
                    "choose poles further apart or better scaled")
    return L


# ---- is a placement numerically sound? ----------------------------------------------------
#: unit roundoff of a double
UNIT_ROUNDOFF = np.finfo(float).eps / 2
#: a design is refused when rounding each entry of A - L C once may move its characteristic
#: polynomial by more than this, relative to the polynomial's scale
PLACEMENT_TOL = 1e-6
#: the placed polynomial must match the asked one to PLACEMENT_TOL plus this many times the
#: error that rounding can explain (kappa u), so rounding never decides a refusal
RESIDUAL_MARGIN = 100.0


def coefficient_condition(F: np.ndarray, scale: np.ndarray, c: np.ndarray) -> float:
    """Condition number of the characteristic polynomial ``det(sI - F) = s^n + c_1 s^(n-1)
    + ... + c_n`` under relative perturbations of F's entries:
    ``max_k sum_ij |dc_k/dF_ij| |F_ij| / scale_k`` (``c`` the coefficients [1, c_1, ...]).

    ``dc_k/dF_ij = -(B_{k-1})_ji`` with the Faddeev-LeVerrier matrices ``B_0 = I``,
    ``B_k = F B_{k-1} + c_k I`` (the coefficients of adj(sI - F)). The measure is
    invariant under diagonal scaling of F; F is balanced first (exact powers of two) so
    that the recursion itself does not cancel. It depends on the design, not on how a
    BLAS rounds: the computed value is good to a few digits on any build, and a design is
    refused when ``kappa u > PLACEMENT_TOL`` (``u`` the unit roundoff)."""
    import scipy.linalg
    F = scipy.linalg.matrix_balance(np.asarray(F, float), permute=False)[0]
    n = F.shape[0]
    B, worst = np.eye(n), 0.0
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(1, n + 1):
            worst = max(worst, float(np.sum(np.abs(B.T) * np.abs(F)) / scale[k]))
            B = F @ B + c[k] * np.eye(n)
    return worst if np.isfinite(worst) else np.inf


def check_placement(what: str, F: np.ndarray, want: np.ndarray, scale: np.ndarray, asked,
                    advice: str) -> None:
    """Refuse a placed ``F = A - L C`` that is ill-conditioned (rounding alone could move
    its polynomial by more than PLACEMENT_TOL of ``scale``) or misplaced (its polynomial
    is not ``want``). Characteristic polynomials, not eigenvalues, are compared: repeated
    poles are legitimate but their computed eigenvalues scatter by eps^(1/multiplicity)."""
    kappa = coefficient_condition(F, scale, want)
    if kappa * UNIT_ROUNDOFF > PLACEMENT_TOL:
        raise ConfigError(f"{what} is ill-conditioned (asked {pole_list(asked)}: its "
                          f"polynomial has condition number {kappa:.2g}, above "
                          f"{PLACEMENT_TOL / UNIT_ROUNDOFF:.2g}, so rounding alone moves it "
                          f"by more than {PLACEMENT_TOL:g}); {advice}")
    got = np.real(np.poly(F))
    if np.max(np.abs(got - want) / scale) > residual_bound(kappa):
        raise ConfigError(f"{what} failed (asked {pole_list(asked)}, got "
                          f"{pole_list(np.linalg.eigvals(F))}); {advice}")


def residual_bound(kappa: float) -> float:
    """How far (relative to the scale) a placed polynomial may be from the asked one."""
    return PLACEMENT_TOL + RESIDUAL_MARGIN * kappa * UNIT_ROUNDOFF


def bdo_gains(g2: np.ndarray, poles) -> list[np.ndarray]:
    """Constant gains L_0..L_{k-1} (rho x n) of the generalized BDO (4) for constant ``g2``.

    With ``L_i = c_{i+1} g2^+`` (``g2^+`` the pseudo-inverse), ``L_i g2 = c_{i+1} I`` and each
    disturbance channel's error system (6) has the characteristic polynomial
    ``s^k + c_1 s^(k-1) + ... + c_k = prod (s - p_j)``.
    """
    g2 = np.atleast_2d(np.asarray(g2, float))
    n, rho = g2.shape
    if np.linalg.matrix_rank(g2) < rho:
        raise ConfigError(f"observer: g2 ({n}x{rho}) must have full column rank {rho} for the "
                          "BDO: some disturbances do not act on the state independently")
    p = check_poles("observer.poles", poles)
    coeffs = char_poly(p)[1:]
    pinv = np.linalg.pinv(g2)
    return [c * pinv for c in coeffs]


def bdo_channel_gains(g2: np.ndarray, channel_poles) -> list[np.ndarray]:
    """:func:`bdo_gains` with poles of its own per disturbance channel: ``channel_poles``
    (rho lists of k poles). ``L_i = diag(c_{i+1}^(j)) g2^+``, so ``L_i g2`` is diagonal
    and channel j's error system (6) has ``prod (s - p_j)`` (the same design channel by
    channel)."""
    per = [bdo_gains(g2, p) for p in channel_poles]        # each: k gains (rho, n)
    if len({len(g) for g in per}) != 1:
        raise ConfigError("observer: every channel needs the same number of poles (the "
                          f"order k), got {[len(g) for g in per]}")
    return [np.stack([per[j][i][j] for j in range(len(per))]) for i in range(len(per[0]))]


def bdo_error_matrix(gains: list[np.ndarray], g2: np.ndarray) -> np.ndarray:
    """State matrix of the error system (6) for constant gains (rho*k x rho*k)."""
    k = len(gains)
    rho = g2.shape[1]
    M = np.zeros((k * rho, k * rho))
    for i, L in enumerate(gains):
        M[i * rho:(i + 1) * rho, :rho] = -L @ g2
        if i + 1 < k:
            M[i * rho:(i + 1) * rho, (i + 1) * rho:(i + 2) * rho] = np.eye(rho)
    return M


# ---- discrete-time design (observer.form = "current") ---------------------------------
def check_poles_z(field: str, poles, n: int | None = None) -> np.ndarray:
    """Discrete poles (z-plane) as a complex array: finite, inside the unit circle,
    conjugates paired."""
    try:
        p = np.asarray(poles, dtype=complex).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"{field}: expected a list of z-plane poles, got {poles!r}") from None
    if n is not None and p.size != n:
        raise ConfigError(f"{field}: expected {n} poles, got {p.size} ({pole_list(poles)})")
    if not np.all(np.isfinite(p)):
        raise ConfigError(f"{field}: poles must be finite, got {pole_list(poles)}")
    if np.any(np.abs(p) >= 1.0):
        raise ConfigError(f"{field}: every z-plane pole must lie inside the unit circle "
                          f"(|z| < 1, a stable discrete error system), got {pole_list(poles)}")
    coeffs = np.poly(p)
    if np.max(np.abs(coeffs.imag)) > 1e-9 * np.max(np.abs(coeffs)):
        raise ConfigError(f"{field}: complex poles must come in conjugate pairs, "
                          f"got {pole_list(poles)}")
    return p


def discrete_poles(poles, poles_z, T: float, n: int) -> np.ndarray:
    """The z-plane poles of a discrete design: ``poles_z`` as given, else ``exp(s T)`` of
    the continuous ``poles`` (the pole map of the exact discretization)."""
    if poles_z is not None and len(poles_z):
        return check_poles_z("observer.poles_z", poles_z, n)
    s = check_poles("observer.poles", poles, n)
    return check_poles_z("observer.poles (mapped z = exp(s T))", np.exp(s * T), n)


def check_observable_discrete(Ad: np.ndarray, C: np.ndarray, T: float,
                              what: str = "extended system") -> None:
    """Refuse an unobservable sampled pair (Ad, C) (e.g. a pathological sample period:
    two eigenvalues of A that differ by a multiple of 2 pi j / T)."""
    n = Ad.shape[0]
    rank = int(np.linalg.matrix_rank(observability_matrix(Ad, C)))
    if rank < n:
        raise ConfigError(f"observer: the {what} sampled at T = {T:g} s is not observable: "
                          f"the discrete observability matrix [C; C Ad; ...] has rank {rank}, "
                          f"but there are {n} (extended) states; choose another dt_control "
                          "or another observer")


def place_observer_z(Ad: np.ndarray, C: np.ndarray, poles_z, T: float,
                     what: str = "extended system") -> np.ndarray:
    """Current-estimator gain ``Lc`` with ``eig((I - Lc C) Ad) = poles_z``.

    ``(I - Lc C) Ad = Ad - Lc (C Ad)``: the predictive placement on the pair (Ad, C Ad),
    observable iff (Ad, C) is (Ad = e^{AT} is invertible).
    """
    Ad = np.asarray(Ad, float)
    C = np.atleast_2d(np.asarray(C, float))
    n = Ad.shape[0]
    p = check_poles_z("observer.poles_z", poles_z, n)
    check_observable_discrete(Ad, C, T, what)
    CA = C @ Ad
    L = _gain(Ad, CA, p)
    want = char_poly(p)
    # absolute, in units of the polynomial's size: a Schur-stable polynomial's coefficients
    # may be zero
    check_placement(f"observer.poles_z: placement at T = {T:g} s", Ad - L @ CA, want,
                    np.full(want.shape, 1.0 + np.max(np.abs(want))), p,
                    "choose other z-plane poles or another dt_control")
    return L


def hold_matrices(A: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretization of ``x' = A x + v(t)`` over one period T:

    ``x(T) = Ad x(0) + B0 v(0) + B1 (v(T) - v(0))`` for v linear in t (first-order hold),
    ``B0 = int_0^T e^{A(T-s)} ds``, ``B1 = int_0^T e^{A(T-s)} s/T ds``; a zero-order hold
    uses ``Ad, B0`` only. One matrix exponential of the 3n block matrix (Van Loan).
    """
    import scipy.linalg
    A = np.asarray(A, float)
    n = A.shape[0]
    M = np.zeros((3 * n, 3 * n))
    M[:n, :n] = A * T
    M[:n, n:2 * n] = np.eye(n) * T
    M[n:2 * n, 2 * n:] = np.eye(n)
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n:2 * n], E[:n, 2 * n:]
