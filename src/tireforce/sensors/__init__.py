"""Stage 1 of the estimator: per-sample input validation (flag and bridge).

Every sample is checked against the data contract before it reaches the filters: a
missing, NaN, stale or implausible channel is flagged (:data:`tireforce.types.FLAG_BITS`)
and marked *not usable*, so the conditioning stage bridges it with its prediction and no
NaN is ever passed on.
"""

from pathlib import Path

from tireforce.numba_cache import invalidate_stale_cache

# stage.py's cached kernels call detectors.py's and guard.py's (and the steady-state yaw
# rate, the wheel-centre velocity): numba checks only the caller's own file, so drop them all when any changed
invalidate_stale_cache(
    Path(__file__).parent,
    (
        "guard.py",
        "detectors.py",
        "stage.py",
        "../physics/steady_state.py",
        "../physics/kinematics.py",
    ),
)

from tireforce.sensors.guard import (  # noqa: E402
    CHANNELS,
    GuardSettings,
    InputGuard,
    channel_index,
    sample_to_array,
)

__all__ = ["CHANNELS", "GuardSettings", "InputGuard", "channel_index", "sample_to_array"]
