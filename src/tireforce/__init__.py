"""tireforce: an online virtual sensor for road friction and the longitudinal, lateral
and vertical force of each tire, from an IMU, wheel speed and wheel angle sensors.

Implements LM-MMSOFNN (Wang, Li & Feng, *Machines* 2023, 11, 344) and goes beyond it.
"""

__version__ = "0.1.0"

__all__ = ["EstimatorConfig", "OnlineEstimator", "__version__"]


def __getattr__(name: str):
    # the estimator is imported on first use, so `import tireforce` stays light
    if name in ("OnlineEstimator", "EstimatorConfig"):
        from tireforce import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'tireforce' has no attribute {name!r}")
