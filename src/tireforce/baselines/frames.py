"""The estimate table of a baseline that knows no friction: one builder for all of them."""

from __future__ import annotations

import numpy as np
import pandas as pd

from tireforce.contract import FORCE_COLUMNS
from tireforce.types import FLAG_BITS

#: Flag bits that make a row invalid (an input was bridged), as :attr:`Estimate.valid`.
_BAD = FLAG_BITS["missing_input"] | FLAG_BITS["stale_input"] | FLAG_BITS["implausible_input"]


def constant_mu_frame(t, fx, fy, fz, ltr, flags, *, mu, mu_sigma, road, index=None):
    """The contract's estimate columns for forces with a constant, unobserved mu.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Time stamps [s].
    fx, fy, fz : ndarray, shape (n, 4)
        Forces per wheel [N].
    ltr : ndarray, shape (n,)
        Load-transfer ratio [-].
    flags : ndarray of int, shape (n,)
        Bits of :data:`tireforce.types.FLAG_BITS`.
    mu, mu_sigma : float
        The constant friction coefficient and its one-sigma [-].
    road : str
        The constant road type.
    index : pandas Index, optional
        Index of the returned frame.

    Returns
    -------
    DataFrame
        ``t``, ``mu``, ``road_type``, the 12 forces, ``ltr``, ``mu_sigma``,
        ``mu_observable`` (false), ``rollover``, ``valid`` and ``flags``.
    """
    n = len(t)
    out = {"t": t, "mu": np.full(n, mu), "road_type": [road] * n}
    for d, vals in (("fx", fx), ("fy", fy), ("fz", fz)):
        for i, col in enumerate(FORCE_COLUMNS[d]):
            out[col] = vals[:, i]
    out.update(
        ltr=ltr,
        mu_sigma=np.full(n, mu_sigma),
        mu_observable=np.zeros(n, dtype=bool),
        rollover=(flags & FLAG_BITS["rollover_risk"]) != 0,
        valid=(flags & _BAD) == 0,
        flags=flags,
    )
    return pd.DataFrame(out, index=index)
