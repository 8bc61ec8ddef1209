"""Gain design: characteristic polynomials from poles, observability, pole placement.

Used by the ESO (eq. (23): ``A - L C`` Hurwitz) and the generalized BDO (eq. (6)).
"""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError


def check_poles(field: str, poles, n: int | None = None) -> np.ndarray:
    """Poles as a complex array: finite, in the open left half-plane, conjugates paired."""
    try:
        p = np.asarray(poles, dtype=complex).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"{field}: expected a list of poles (1/s), got {poles!r}") from None
    if n is not None and p.size != n:
        raise ConfigError(f"{field}: expected {n} poles, got {p.size} ({list(poles)})")
    if not np.all(np.isfinite(p)):
        raise ConfigError(f"{field}: poles must be finite, got {list(poles)}")
    if np.any(p.real >= 0):
        raise ConfigError(f"{field}: every pole must have a negative real part "
                          f"(a stable error system), got {list(poles)}")
    coeffs = np.poly(p)
    if np.max(np.abs(coeffs.imag)) > 1e-9 * np.max(np.abs(coeffs)):
        raise ConfigError(f"{field}: complex poles must come in conjugate pairs, got {list(poles)}")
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


def place_observer(A: np.ndarray, C: np.ndarray, poles) -> np.ndarray:
    """L such that eig(A - L C) are ``poles`` (Ackermann for one output, else scipy)."""
    A = np.asarray(A, float)
    C = np.atleast_2d(np.asarray(C, float))
    n = A.shape[0]
    p = check_poles("observer.poles", poles, n)
    check_observable(A, C)
    if C.shape[0] == 1:
        coeffs = char_poly(p)
        phi = sum(c * np.linalg.matrix_power(A, n - i) for i, c in enumerate(coeffs))
        e_n = np.zeros((n, 1))
        e_n[-1, 0] = 1.0
        L = phi @ np.linalg.solve(observability_matrix(A, C), e_n)
    else:
        # imported here, not at the top: scipy.signal costs ~0.6 s, and only designs with
        # several outputs need it
        import scipy.signal
        L = scipy.signal.place_poles(A.T, C.T, p).gain_matrix.T
    # Compare characteristic polynomials, not eigenvalues: repeated poles are legitimate
    # but their computed eigenvalues scatter by eps^(1/multiplicity).
    got = np.real(np.poly(A - L @ C))
    want = char_poly(p)
    scale = np.abs(want) + np.abs(got) + 1e-300
    if np.max(np.abs(got - want) / scale) > 1e-6:
        raise ConfigError(f"observer.poles: placement is ill-conditioned (asked {list(p)}, "
                          f"got {list(np.linalg.eigvals(A - L @ C))}); "
                          "choose poles further apart or better scaled")
    return L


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
