"""Stage 4b of the estimator: the road-type classifier and the physics cross-check.

* :func:`road_kernel`: reading I1 of the design note (nearest prototype on the friction
  estimate, S26) with hysteresis, dwell, hold while mu is unobservable and a cross-fade
  weight for the force outputs after a switch.
* :func:`planar_cost_kernel`: reading I3, the road whose force modules best satisfy the
  planar equations S17-S19 against the measured accelerations.
"""

from tireforce.road.classifier import (
    DEFAULT_ROAD_TYPES,
    RoadSettings,
    nearest_road,
    road_kernel,
)
from tireforce.road.crosscheck import planar_cost_kernel

__all__ = [
    "DEFAULT_ROAD_TYPES",
    "RoadSettings",
    "nearest_road",
    "planar_cost_kernel",
    "road_kernel",
]
