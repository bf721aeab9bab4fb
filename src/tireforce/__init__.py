"""tireforce: an online virtual sensor for road friction and the longitudinal, lateral
and vertical force of each tire, from an IMU, wheel speed and wheel angle sensors.

Implements LM-MMSOFNN (Wang, Li & Feng, *Machines* 2023, 11, 344) and goes beyond it.
"""

from pathlib import Path as _Path

from tireforce.numba_cache import invalidate_stale_cache as _invalidate_stale_cache

__version__ = "0.1.0"

# numba's cache checks only a kernel's own file: drop it all when any kernel source changed
_invalidate_stale_cache(_Path(__file__).parent)

__all__ = ["EstimatorConfig", "OnlineEstimator", "__version__"]


def __getattr__(name: str):
    # the estimator is imported on first use, so `import tireforce` stays light
    if name in ("OnlineEstimator", "EstimatorConfig"):
        from tireforce import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'tireforce' has no attribute {name!r}")
