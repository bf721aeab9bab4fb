"""Stage 1 of the estimator: per-sample input validation (flag and bridge).

Every sample is checked against the data contract before it reaches the filters: a
missing, NaN, stale or implausible channel is flagged (:data:`tireforce.types.FLAG_BITS`)
and marked *not usable*, so the conditioning stage bridges it with its prediction and no
NaN is ever passed on.
"""

from tireforce.sensors.guard import (
    CHANNELS,
    GuardSettings,
    InputGuard,
    channel_index,
    sample_to_array,
)

__all__ = ["CHANNELS", "GuardSettings", "InputGuard", "channel_index", "sample_to_array"]
