"""Kinematics stage: wheel slips (S21-S23) and module features from the conditioned state."""

from tireforce.kinematics.slips import slips_kernel, wheel_geometry
from tireforce.kinematics.stage import KinematicsStage

__all__ = ["KinematicsStage", "slips_kernel", "wheel_geometry"]
