"""The shared H P H^T kernel of the scalar Kalman updates against numpy's matrix product."""

from __future__ import annotations

import numpy as np

from tireforce.observers._linalg import hph


def test_hph_equals_the_matrix_product_with_zero_entries_skipped():
    rng = np.random.default_rng(3)
    for n in (1, 4, 9):
        a = rng.normal(size=(n, n))
        P = a @ a.T + n * np.eye(n)
        H = rng.normal(size=n)
        H[rng.random(n) < 0.4] = 0.0
        assert abs(hph(P, H) - H @ P @ H) <= 1e-12 * max(1.0, abs(H @ P @ H))
    # a zero entry of H skips its row and column: a non-finite variance there is not read
    P = np.array([[2.0, 0.5, np.inf], [0.5, 1.0, np.nan], [np.inf, np.nan, np.nan]])
    assert hph(P, np.array([1.0, -2.0, 0.0])) == 2.0 - 2.0 + 4.0
