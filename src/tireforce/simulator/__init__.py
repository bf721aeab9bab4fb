"""The open vehicle simulator: a truth generator beside the estimation pipeline.

A multi-body vehicle (planar body, sprung-mass roll/pitch/heave on four suspension corners,
four spinning wheels) with relaxed Pacejka Magic Formula tires, a road whose friction changes
along the way, hub motors and brakes, a path-following driver and a sensor/CAN model. It is
never imported by the estimation stages, and it does not use the estimator's own equations
(Dugoff tires, Eq. 16 load transfer), so data made with it is no inverse crime.

Foreign plants (:mod:`tireforce.simulator.plants`): named families of vehicles, tires (Magic
Formula sets of several sizes and a brush model), sensor grades and IMU mountings, drawn around
a data sheet, split by run and seed into train / validation / test.

Public API: :func:`simulate`, :class:`SimResult`, :func:`generate_mix`,
:func:`list_scenarios`, :func:`describe_scenario`, :class:`Scenario`, :func:`plant_mix`,
:func:`draw_plant`, :data:`FAMILIES`, :data:`CROSS_PLANT`.
"""

from tireforce.simulator.courses import ROAD_TYPES, ScenarioError
from tireforce.simulator.mounting import Mounting
from tireforce.simulator.plants import (
    CROSS_PLANT,
    FAMILIES,
    Plant,
    PlantFamily,
    PlantRun,
    draw_plant,
    plant_mix,
)
from tireforce.simulator.run import SimResult, SimulationError, generate_mix, simulate
from tireforce.simulator.scenarios import (
    Scenario,
    describe_scenario,
    draw_mix,
    get_scenario,
    list_scenarios,
)
from tireforce.simulator.sensors import PRESETS as SENSOR_PRESETS
from tireforce.simulator.sensors import SensorSpec, sensor_spec
from tireforce.simulator.tire import TireParams, load_tire, tune_to_vehicle

__all__ = [
    "CROSS_PLANT",
    "FAMILIES",
    "ROAD_TYPES",
    "Mounting",
    "Plant",
    "PlantFamily",
    "PlantRun",
    "draw_plant",
    "plant_mix",
    "SENSOR_PRESETS",
    "Scenario",
    "ScenarioError",
    "SensorSpec",
    "SimResult",
    "SimulationError",
    "TireParams",
    "describe_scenario",
    "draw_mix",
    "generate_mix",
    "get_scenario",
    "list_scenarios",
    "load_tire",
    "sensor_spec",
    "simulate",
    "tune_to_vehicle",
]
