"""Foreign plants: vehicles, tires, sensor grades and IMU mountings drawn from named families.

A *plant* is what the data comes from: the true vehicle, its tires, its sensors and where its
IMU sits. A *vehicle file* is what the user knows of it (the data sheet, the contract's keys):
the family's nominal car. A plant draw perturbs the nominal car within the family's spread
(the loaded mass and its inertias, CG height, a/b split, tracks, roll-stiffness split,
roll-centre heights, effective rolling radius against the nominal, wheel inertia, tire
stiffness against the data sheet), picks one of the family's tire sets (Magic Formula sets of
several sizes, or the brush model of :mod:`tireforce.simulator.brush`) and sensor grades, and
an IMU offset and misalignment. The estimator is always given the nominal vehicle file: on a
real car nobody knows the loaded mass, the CG or the rolling radius to the percent.

Named families (:data:`FAMILIES`) and cross-plant mixes (:data:`CROSS_PLANT`): train on one
family, validate on it, test on families whose tires, vehicles and sensors lie outside it.
Runs come from :func:`plant_mix`, split by run and seed into ``train`` / ``validation`` /
``test`` (each split has its own seed stream; scenarios from the mu-blind mix of
``data/scenarios.toml``).
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tireforce.errors import TireforceError
from tireforce.params import VehicleParams, load_vehicle
from tireforce.simulator.mounting import Mounting
from tireforce.simulator.scenarios import SPLITS, Scenario, draw_mix
from tireforce.simulator.sensors import SensorSpec, sensor_spec
from tireforce.simulator.tire import TireParams, load_tire, tune_to_vehicle

#: Relative spreads (uniform factor ranges) of a vehicle draw; additive for the roll centres.
#: ``mass`` is the payload (0 to +x); the inertias follow the mass and vary on top.
NARROW_SPREAD: dict[str, tuple[float, float]] = {
    "mass": (1.00, 1.06),
    "inertia": (0.95, 1.05),
    "cg_height": (0.97, 1.04),
    "front_share": (0.98, 1.02),
    "track": (0.995, 1.005),
    "roll_stiffness": (0.92, 1.08),
    "roll_split": (-0.04, 0.04),
    "roll_centre": (-0.015, 0.015),
    "wheel_radius": (0.99, 1.01),
    "wheel_inertia": (0.9, 1.1),
    "cornering_stiffness": (0.92, 1.08),
    "longitudinal_stiffness": (0.9, 1.1),
    "suspension": (0.95, 1.05),
}

#: The wide spread of foreign plants and of domain randomisation (issue 11's list).
WIDE_SPREAD: dict[str, tuple[float, float]] = {
    "mass": (1.00, 1.20),
    "inertia": (0.90, 1.10),
    "cg_height": (0.93, 1.12),
    "front_share": (0.95, 1.05),
    "track": (0.98, 1.02),
    "roll_stiffness": (0.80, 1.20),
    "roll_split": (-0.10, 0.10),
    "roll_centre": (-0.03, 0.03),
    "wheel_radius": (0.98, 1.02),
    "wheel_inertia": (0.80, 1.25),
    "cornering_stiffness": (0.80, 1.25),
    "longitudinal_stiffness": (0.75, 1.30),
    "suspension": (0.85, 1.15),
}

#: IMU mounting ranges: offset x, y, z [m] (uniform) and misalignment std [rad].
NEAR_MOUNTING = {"offset": ((-0.05, 0.05), (-0.03, 0.03), (-0.05, 0.05)), "tilt": np.deg2rad(0.1)}
FAR_MOUNTING = {"offset": ((-0.40, 0.40), (-0.15, 0.15), (-0.25, 0.10)), "tilt": np.deg2rad(0.4)}


@dataclass(frozen=True)
class PlantFamily:
    """A distribution of plants around one nominal car.

    Attributes
    ----------
    name : str
    description : str
    tires : tuple of str
        Tire coefficient sets (``simulator/data/<name>.toml``), drawn uniformly.
    sensors : tuple of str
        Sensor grades (:data:`tireforce.simulator.sensors.PRESETS`), drawn uniformly.
    spread : dict
        Vehicle spread (:data:`NARROW_SPREAD` or :data:`WIDE_SPREAD` layout).
    mounting : dict
        IMU mounting ranges (:data:`NEAR_MOUNTING` layout).
    vehicle : str
        Named nominal vehicle (:func:`tireforce.params.load_vehicle`).
    """

    name: str
    description: str
    tires: tuple[str, ...]
    sensors: tuple[str, ...]
    spread: Mapping[str, tuple[float, float]] = field(default_factory=lambda: NARROW_SPREAD)
    mounting: Mapping[str, Any] = field(default_factory=lambda: NEAR_MOUNTING)
    vehicle: str = "paper-table4"

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON-serialisable)."""
        return json.loads(
            json.dumps(
                {
                    "name": self.name,
                    "description": self.description,
                    "tires": list(self.tires),
                    "sensors": list(self.sensors),
                    "spread": {k: list(v) for k, v in self.spread.items()},
                    "mounting": {
                        "offset": [list(r) for r in self.mounting["offset"]],
                        "tilt": float(self.mounting["tilt"]),
                    },
                    "vehicle": self.vehicle,
                }
            )
        )


#: The named plant families.
FAMILIES: dict[str, PlantFamily] = {
    f.name: f
    for f in (
        PlantFamily(
            "sedan-mf",
            "the nominal car, close to its data sheet: MF 235/55R20 and 205/60R15 tires, "
            "default and MTi-G-710 sensors, IMU near the CG",
            tires=("tire_235_55r20", "tire_205_60r15"),
            sensors=("default", "mtig710"),
        ),
        PlantFamily(
            "sedan-foreign-mf",
            "the nominal car loaded and set up otherwise (wide spread): MF 225/45R17 UHP and "
            "265/65R17 SUV tires (other load sensitivity and peak slip), production sensors, "
            "IMU off the CG and misaligned",
            tires=("tire_225_45r17", "tire_265_65r17"),
            sensors=("automotive",),
            spread=WIDE_SPREAD,
            mounting=FAR_MOUNTING,
        ),
        PlantFamily(
            "sedan-brush",
            "the nominal car (wide spread) on brush-model (Fiala-type, combined slip) tires, "
            "production or default sensors, IMU off the CG and misaligned",
            tires=("brush_215_60r16",),
            sensors=("automotive", "default"),
            spread=WIDE_SPREAD,
            mounting=FAR_MOUNTING,
        ),
        PlantFamily(
            "randomised",
            "domain randomisation for training from a data sheet: the wide spread, both "
            "training MF tires, all sensor grades but the production one, IMU near or far",
            tires=("tire_235_55r20", "tire_205_60r15"),
            sensors=("default", "mtig710", "real-test"),
            spread=WIDE_SPREAD,
            mounting=FAR_MOUNTING,
        ),
    )
}

#: Cross-plant mixes: train (and validate) on one family, test on the others.
CROSS_PLANT: dict[str, dict[str, Any]] = {
    "cross-tire": {"train": "sedan-mf", "test": ("sedan-foreign-mf", "sedan-brush")},
}


@dataclass(frozen=True)
class Plant:
    """One drawn plant.

    Attributes
    ----------
    family : str
    vehicle : VehicleParams
        The true vehicle the simulator integrates.
    vehicle_file : VehicleParams
        The nominal data sheet (what the estimator is given).
    tire : TireParams
        The tire as simulated (tuned to the true vehicle's stiffness).
    sensors : SensorSpec
    sensor_grade : str
    mounting : Mounting
    """

    family: str
    vehicle: VehicleParams
    vehicle_file: VehicleParams
    tire: TireParams
    sensors: SensorSpec
    sensor_grade: str
    mounting: Mounting

    def to_dict(self) -> dict[str, Any]:
        """Plain data for the run's sidecar."""
        return json.loads(
            json.dumps(
                {
                    "family": self.family,
                    "vehicle": self.vehicle.to_dict(),
                    "vehicle_file": self.vehicle_file.name,
                    "tire": self.tire.to_dict(),
                    "sensor_grade": self.sensor_grade,
                    "mounting": self.mounting.to_dict(),
                }
            )
        )


def get_family(name: str | PlantFamily) -> PlantFamily:
    """A named family (or the family itself)."""
    if isinstance(name, PlantFamily):
        return name
    if name not in FAMILIES:
        raise TireforceError(f"unknown plant family {name!r} (known: {', '.join(FAMILIES)})")
    return FAMILIES[name]


def draw_vehicle(
    nominal: VehicleParams, spread: Mapping[str, tuple[float, float]], rng: np.random.Generator
) -> VehicleParams:
    """A true vehicle around a data sheet.

    Parameters
    ----------
    nominal : VehicleParams
        The data sheet.
    spread : mapping
        Factor ranges (see :data:`WIDE_SPREAD`); ``roll_split`` and ``roll_centre`` are
        additive (front share of the anti-roll stiffness [-], heights [m]).
    rng : numpy.random.Generator

    Returns
    -------
    VehicleParams
        Mass, inertias, CG, a/b (wheelbase kept), tracks, anti-roll bars, roll centres,
        rolling radius, wheel inertia, springs/dampers and tire stiffnesses drawn.
    """

    def u(key: str) -> float:
        lo, hi = spread[key]
        return float(rng.uniform(lo, hi))

    mass_f = u("mass")
    l = nominal.wheelbase
    share = nominal.b / l * u("front_share")  # static front load share b / l
    b = l * min(max(share, 0.3), 0.75)
    arb = (nominal.anti_roll_front + nominal.anti_roll_rear) * u("roll_stiffness")
    front = nominal.anti_roll_front / (nominal.anti_roll_front + nominal.anti_roll_rear)
    front = min(max(front + u("roll_split"), 0.2), 0.9)
    susp = u("suspension")
    return nominal.replace(
        name=f"{nominal.name} (drawn)",
        mass=nominal.mass * mass_f,
        yaw_inertia=nominal.yaw_inertia * mass_f * u("inertia"),
        roll_inertia=nominal.roll_inertia * mass_f * u("inertia"),
        pitch_inertia=nominal.pitch_inertia * mass_f * u("inertia"),
        cg_height=nominal.cg_height * u("cg_height"),
        a=l - b,
        b=b,
        track_front=nominal.track_front * u("track"),
        track_rear=nominal.track_rear * u("track"),
        anti_roll_front=arb * front,
        anti_roll_rear=arb * (1.0 - front),
        roll_centre_height_front=max(nominal.roll_centre_height_front + u("roll_centre"), 0.0),
        roll_centre_height_rear=max(nominal.roll_centre_height_rear + u("roll_centre"), 0.0),
        wheel_radius=nominal.wheel_radius * u("wheel_radius"),
        wheel_inertia=nominal.wheel_inertia * u("wheel_inertia"),
        spring_rate_front=nominal.spring_rate_front * mass_f * susp,
        spring_rate_rear=nominal.spring_rate_rear * mass_f * susp,
        damper_rate_front=nominal.damper_rate_front * susp,
        damper_rate_rear=nominal.damper_rate_rear * susp,
        cornering_stiffness_front=nominal.cornering_stiffness_front * u("cornering_stiffness"),
        cornering_stiffness_rear=nominal.cornering_stiffness_rear * u("cornering_stiffness"),
        longitudinal_stiffness=nominal.longitudinal_stiffness * u("longitudinal_stiffness"),
    )


def draw_mounting(ranges: Mapping[str, Any], rng: np.random.Generator) -> Mounting:
    """An IMU offset (uniform per axis) and misalignment (normal, clipped at 3 sigma)."""
    offset = tuple(float(rng.uniform(lo, hi)) for lo, hi in ranges["offset"])
    tilt = float(ranges["tilt"])
    mis = tuple(float(v) for v in np.clip(rng.normal(0.0, tilt, 3), -3 * tilt, 3 * tilt))
    return Mounting(offset=offset, misalignment=mis)


def draw_plant(
    family: str | PlantFamily,
    rng: np.random.Generator,
    *,
    vehicle_file: VehicleParams | None = None,
) -> Plant:
    """Draw one plant of a family.

    Parameters
    ----------
    family : str or PlantFamily
    rng : numpy.random.Generator
    vehicle_file : VehicleParams, optional
        Centre the draw on this data sheet instead of the family's nominal car.

    Returns
    -------
    Plant
    """
    fam = get_family(family)
    nominal = vehicle_file if vehicle_file is not None else load_vehicle(fam.vehicle)
    veh = draw_vehicle(nominal, fam.spread, rng)
    tire_name = str(fam.tires[int(rng.integers(len(fam.tires)))])
    grade = str(fam.sensors[int(rng.integers(len(fam.sensors)))])
    tire = tune_to_vehicle(load_tire(tire_name), veh)
    tire = replace(tire, name=f"{tire.name} [{tire_name}]")
    mounting = draw_mounting(fam.mounting, rng)
    return Plant(
        family=fam.name,
        vehicle=veh,
        vehicle_file=nominal,
        tire=tire,
        sensors=sensor_spec(grade),
        sensor_grade=grade,
        mounting=mounting,
    )


@dataclass(frozen=True)
class PlantRun:
    """One run of a plant mix: what to simulate and with which seed."""

    name: str
    scenario: Scenario
    plant: Plant
    seed: int
    family: str
    split: str
    index: int

    def simulate(self):
        """Simulate this run (:func:`tireforce.simulator.simulate`); mix metadata attached."""
        from tireforce.simulator.run import simulate

        res = simulate(self.scenario, plant=self.plant, seed=self.seed)
        res.metadata["mix"] = {
            "family": self.family,
            "split": self.split,
            "index": self.index,
            "seed": self.seed,
        }
        return res


def plant_mix(
    family: str | PlantFamily,
    split: str,
    runs: int,
    *,
    seed: int = 0,
    vehicle_file: VehicleParams | None = None,
    mix: str = "mu-blind",
) -> list[PlantRun]:
    """The runs of one family and split: scenario, plant and seed of each.

    Parameters
    ----------
    family : str or PlantFamily
    split : {"train", "validation", "test"}
    runs : int
    seed : int
        User seed; ``(family, split, seed, index)`` determine a run.
    vehicle_file : VehicleParams, optional
        Centre the plants on this data sheet.
    mix : str
        Scenario mix of ``data/scenarios.toml`` (the mu-blind one by default).

    Returns
    -------
    list of PlantRun
    """
    fam = get_family(family)
    if split not in SPLITS:
        raise TireforceError(f"unknown split {split!r} (use one of {', '.join(SPLITS)})")
    if runs < 1:
        raise TireforceError("runs must be at least 1")
    code = zlib.crc32(fam.name.encode())
    out = []
    for i in range(runs):
        ss = np.random.SeedSequence([code, SPLITS[split], int(seed), i])
        plant_ss, sim_ss = ss.spawn(2)
        plant = draw_plant(fam, np.random.default_rng(plant_ss), vehicle_file=vehicle_file)
        sc = draw_mix(mix, i, seed=int(seed) * 1000 + code % 1000, vehicle=plant.vehicle_file,
                      split=split)  # fmt: skip
        name = f"{fam.name}-{split}-s{seed}-{i:03d}"
        sc = replace(sc, name=name)
        run_seed = int(sim_ss.generate_state(1)[0])
        out.append(PlantRun(name, sc, plant, run_seed, fam.name, split, i))
    return out


def randomised_training_mix(
    vehicle: VehicleParams,
    *,
    family: str = "randomised",
    runs: int = 16,
    seed: int = 0,
    progress=None,
):
    """A domain-randomised training mix around a data sheet, and what it was made of.

    Parameters
    ----------
    vehicle : VehicleParams
        The user's car (the centre of the vehicle spread).
    family : str
        Plant family (:data:`tireforce.simulator.plants.FAMILIES`) giving the vehicle, tire,
        sensor-grade and IMU-mounting spread.
    runs : int
        Simulated runs (mu-blind scenarios on every road type).
    seed : int
        Seed of every draw.
    progress : callable, optional
        ``progress(done, total)`` after each run.

    Returns
    -------
    datasets : list of DataFrame
    origin : dict
        JSON-safe record for the model metadata: family and spread, seed, scenarios and plants.
    """
    from tireforce import __version__

    mix = plant_mix(family, "train", runs, seed=seed, vehicle_file=vehicle)
    datasets = []
    for i, r in enumerate(mix):
        datasets.append(r.simulate().data)
        if progress is not None:
            progress(i + 1, runs)
    origin = {
        "generator": "tireforce.simulator",
        "tireforce_version": __version__,
        "vehicle_file": vehicle.to_dict(),
        "family": get_family(family).to_dict(),
        "split": "train",
        "seed": int(seed),
        "scenario_mix": "mu-blind",
        "runs": [
            {
                "name": r.name,
                "seed": r.seed,
                "description": r.scenario.description,
                "duration_s": r.scenario.duration,
                "tire": r.plant.tire.name,
                "sensor_grade": r.plant.sensor_grade,
                "mass": r.plant.vehicle.mass,
                "cg_height": r.plant.vehicle.cg_height,
                "wheel_radius": r.plant.vehicle.wheel_radius,
            }
            for r in mix
        ],
    }
    return datasets, origin


def write_plant_mix(
    family: str,
    split: str,
    runs: int,
    out_dir,
    *,
    seed: int = 0,
    vehicle_file: VehicleParams | None = None,
    force: bool = False,
    progress=None,
) -> list:
    """Simulate :func:`plant_mix` runs and write ``<name>.parquet`` (+ ``.json`` sidecar) each.

    Returns
    -------
    list of Path
        The datasets written, in run order.
    """
    from pathlib import Path

    from tireforce.errors import OutputExistsError

    mix = plant_mix(family, split, runs, seed=seed, vehicle_file=vehicle_file)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{r.name}.parquet" for r in mix]
    if not force:
        existing = [p for p in paths if p.exists()]
        if existing:
            raise OutputExistsError(f"{existing[0]} exists; use --force (force=True) to overwrite")
    for i, (r, path) in enumerate(zip(mix, paths, strict=True)):
        r.simulate().write(path, force=force)
        if progress is not None:
            progress(i + 1, runs)
    return paths


__all__ = [
    "randomised_training_mix",
    "write_plant_mix",
    "CROSS_PLANT",
    "FAMILIES",
    "NARROW_SPREAD",
    "WIDE_SPREAD",
    "Plant",
    "PlantFamily",
    "PlantRun",
    "draw_mounting",
    "draw_plant",
    "draw_vehicle",
    "get_family",
    "plant_mix",
]
