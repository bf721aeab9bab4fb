"""Small dense linear algebra of the scalar Kalman updates (compiled, allocation-free).

Shared by the sideslip filter (:mod:`tireforce.observers.sideslip`) and the friction
fusion (:mod:`tireforce.friction.fusion`): both update their state with one scalar
measurement row ``H`` at a time (:func:`joseph_update`), whose innovation variance needs
H P H^T.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def hph(P, H):
    """H P H^T of a measurement row.

    Parameters
    ----------
    P : ndarray, shape (n, n)
        Covariance (units of the state squared).
    H : ndarray, shape (n,)
        Measurement row (units of the measurement per unit of the state); its zero
        entries are skipped.

    Returns
    -------
    float
        The measurement's variance due to the state uncertainty (units of the
        measurement squared).
    """
    n = H.shape[0]
    acc = 0.0
    for i in range(n):
        if H[i] != 0.0:
            for j in range(n):
                if H[j] != 0.0:
                    acc += H[i] * P[i, j] * H[j]
    return acc


@njit(cache=True)
def joseph_update(x, P, H, y, R, PH, K, D, hold=0):
    """Scalar Kalman update in Joseph form; returns the NIS y^2/S (NaN if skipped).

    :func:`joseph_update_n` of the state's length (a filter of a fixed size calls that
    with its size as a constant: the loops unroll).
    """
    return joseph_update_n(x, P, H, y, R, PH, K, D, hold, x.shape[0])


@njit(cache=True, inline="always")
def joseph_update_n(x, P, H, y, R, PH, K, D, hold, n):
    """Scalar Kalman update in Joseph form of an ``n``-state filter; returns the NIS y^2/S
    (NaN if skipped).

    The one implementation of the sideslip filter's update (E10) and the friction
    fusion's (F3, which clips the state after it).

    S = H P H^T + R,  K = P H^T / S,  x <- x + K y,
    P <- (I - K H) P (I - K H)^T + K R K^T.

    The Joseph product is evaluated with the rank-1 structure of I - K H (P symmetric, so
    H P = (P H^T)^T): (I - K H) P = P - K (P H^T)^T, whose product with H^T is
    c = P H^T - K (H P H^T), so that P <- P - K (P H^T)^T + (R K - c) K^T; then
    symmetrised. O(n^2) instead of the O(n^3) of the two matrix products.
    ``PH``, ``K`` and ``D`` (n) are work arrays. ``hold``: a bit mask of states that are
    *considered* (Schmidt 1966; Simon 2006, sec. 7.5), not estimated, by this update: their
    gain is set to 0 (bit i: state i), the Joseph form keeping P consistent with that
    gain (it holds for any K); 0 (default): the optimal gain for every state.
    """
    for i in range(n):
        PH[i] = 0.0
    for j in range(n):  # P H^T by the columns of H's non-zero entries (each sum in j order)
        hj = H[j]
        if hj != 0.0:
            for i in range(n):
                PH[i] += P[i, j] * hj
    S = R
    hp = 0.0
    for i in range(n):
        if H[i] != 0.0:
            S += H[i] * PH[i]
            hp += H[i] * PH[i]
    if not (S > 0.0) or not math.isfinite(y) or not math.isfinite(S):
        return math.nan
    for i in range(n):
        K[i] = 0.0 if (hold >> i) & 1 else PH[i] / S
    for i in range(n):
        x[i] += K[i] * y
    for i in range(n):  # D = R K - c,  c = (I - K H) P H^T = P H^T - K (H P H^T)
        D[i] = R * K[i] - (PH[i] - hp * K[i])
    for i in range(n):  # P <- P - K PH^T + D K^T, symmetrised
        P[i, i] = P[i, i] - K[i] * PH[i] + D[i] * K[i]
        for j in range(i + 1, n):
            a = P[i, j] - K[i] * PH[j] + D[i] * K[j]
            b = P[j, i] - K[j] * PH[i] + D[j] * K[i]
            m = 0.5 * (a + b)
            P[i, j] = m
            P[j, i] = m
    return y * y / S


__all__ = ["hph", "joseph_update", "joseph_update_n"]
