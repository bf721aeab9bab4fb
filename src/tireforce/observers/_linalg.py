"""Small dense linear algebra of the scalar Kalman updates (compiled, allocation-free).

Shared by the sideslip filter (:mod:`tireforce.observers.sideslip`) and the friction
fusion (:mod:`tireforce.friction.fusion`): both update their state with one scalar
measurement row ``H`` at a time, whose innovation variance needs H P H^T.
"""

from __future__ import annotations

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


__all__ = ["hph"]
