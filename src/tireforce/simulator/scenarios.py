"""Scenarios as data: the named ones in ``data/scenarios.toml`` and the train/test mixes.

A :class:`Scenario` is a small declarative description (duration, start speed, steering
mode with a course or open-loop inputs, speed phases, road segments, sensor set); the
builders of :mod:`tireforce.simulator.courses` turn it into arrays. Mix runs are drawn from
the distributions of a ``[mix.*]`` table with a seed stream of their own, so train and test
mixes never share a run.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

from tireforce.params.vehicle import GRAVITY, VehicleParams
from tireforce.simulator.courses import ROAD_TYPES, ScenarioError

MIX_KINDS = ("train-mix", "test-mix")

#: Seed-stream codes of the evaluation splits: runs of different splits never share a draw.
SPLITS = {"train": 1, "validation": 2, "test": 3}

#: Friction the mu-blind driver plans with (dry asphalt) [-]: it does not know the road.
DRIVER_MU = 0.85


@dataclass(frozen=True)
class Scenario:
    """A declarative simulation scenario.

    Attributes
    ----------
    name : str
        Identifier.
    description : str
        One line for ``tireforce simulate --list``.
    duration : float
        Length of the run [s].
    speed_kmh : float
        Start speed [km/h].
    steering : dict
        ``{"mode": "path", "course": [...]}`` or ``{"mode": "open_loop", "inputs": [...]}``.
    speed : list of dict
        Speed phases (``hold``, ``accel``, ``brake``).
    road : list of dict
        Road segments ``{start [m], left, right?}``.
    sensors : str
        Sensor preset name.
    sensor_overrides : dict
        Fields of the preset to change.
    output_rate : float
        Output (CAN) rate [Hz].
    step : float
        Integrator step [s].
    esc : bool
        The car's stability control (:func:`tireforce.simulator.driver.stability_control`).
    """

    name: str
    description: str = ""
    duration: float = 30.0
    speed_kmh: float = 90.0
    steering: dict = field(default_factory=lambda: {"mode": "open_loop", "inputs": []})
    speed: list = field(default_factory=lambda: [{"kind": "hold"}])
    road: list = field(default_factory=lambda: [{"start": 0.0, "left": "dry_asphalt"}])
    sensors: str = "default"
    sensor_overrides: dict = field(default_factory=dict)
    output_rate: float = 100.0
    step: float = 0.001
    esc: bool = False

    def __post_init__(self) -> None:
        if not (self.duration > 0 and math.isfinite(self.duration)):
            raise ScenarioError(f"scenario {self.name!r}: duration must be positive")
        if not 0 < self.speed_kmh <= 250:
            raise ScenarioError(f"scenario {self.name!r}: speed_kmh must be in (0, 250]")
        if self.steering.get("mode") not in ("path", "open_loop"):
            raise ScenarioError(
                f"scenario {self.name!r}: steering mode must be 'path' or 'open_loop'"
            )
        ratio = 1.0 / (self.output_rate * self.step)
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ScenarioError(
                f"scenario {self.name!r}: the output period must be a multiple of the step"
            )

    def to_dict(self) -> dict[str, Any]:
        """The scenario as plain data (JSON-serialisable)."""
        return json.loads(json.dumps(asdict(self)))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        """Build a scenario from plain data (e.g. a TOML table or a JSON sidecar)."""
        known = set(cls.__dataclass_fields__)
        unknown = set(data) - known
        if unknown:
            raise ScenarioError(f"unknown scenario key(s) {sorted(unknown)}")
        return cls(**copy.deepcopy(data))


@lru_cache(maxsize=1)
def _catalogue() -> dict[str, Any]:
    text = resources.files("tireforce.simulator").joinpath("data/scenarios.toml").read_text()
    return tomllib.loads(text)


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios and mixes."""
    cat = _catalogue()
    return list(cat["scenario"]) + list(cat["mix"])


def describe_scenario(name: str) -> str:
    """One-paragraph description of a scenario or mix."""
    cat = _catalogue()
    if name in cat["mix"]:
        m = cat["mix"][name]
        if "utilisation" not in m:
            m = {**m, "utilisation": [m["gentle"][0], m["limit"][1]]}
        return (
            f"{name}: {m['description']}. Manoeuvres {', '.join(m['manoeuvres'])}; roads "
            f"{', '.join(m['roads'])}; {m['speed_kmh'][0]:g}-{m['speed_kmh'][1]:g} km/h; "
            f"{m['duration'][0]:g}-{m['duration'][1]:g} s per run."
        )
    sc = get_scenario(name)
    return f"{name}: {sc.description} ({sc.duration:g} s, sensors {sc.sensors!r})."


def get_scenario(name: str) -> Scenario:
    """A shipped scenario by name.

    Raises
    ------
    ScenarioError
        For an unknown name (mixes are made by :func:`draw_mix`).
    """
    cat = _catalogue()
    if name in cat["mix"]:
        raise ScenarioError(
            f"{name!r} is a mix of many runs: use generate_mix() / `tireforce simulate "
            f"--scenario {name} --runs N --out DIR`"
        )
    if name not in cat["scenario"]:
        raise ScenarioError(f"unknown scenario {name!r} (known: {', '.join(list_scenarios())})")
    return Scenario.from_dict({"name": name, **cat["scenario"][name]})


def mix_spec(kind: str) -> dict[str, Any]:
    """The distribution table of a mix."""
    cat = _catalogue()
    if kind not in cat["mix"]:
        raise ScenarioError(f"unknown mix {kind!r} (known: {', '.join(cat['mix'])})")
    return dict(cat["mix"][kind])


def _steer_for_ay(ay: float, speed: float, vehicle: VehicleParams) -> float:
    """Steady-state road-wheel angle for lateral acceleration ``ay`` [rad] (single track)."""
    l = vehicle.wheelbase
    k_us = (
        vehicle.mass
        / l
        * (
            vehicle.b / (2 * vehicle.cornering_stiffness_front)
            - vehicle.a / (2 * vehicle.cornering_stiffness_rear)
        )
    )
    return ay * (l + k_us * speed**2) / speed**2


def draw_mix(
    kind: str, index: int, *, seed: int = 0, vehicle: VehicleParams, split: str | None = None
) -> Scenario:
    """Draw run ``index`` of a mix as a :class:`Scenario`.

    The draw uses ``numpy.random.SeedSequence([stream, seed, index])``; ``stream`` differs
    between train-mix and test-mix, and so does the manoeuvre rotation, so the two mixes never
    share a run. Road types and manoeuvres cycle with the index (all road types appear in any
    four consecutive runs); speeds, amplitudes, durations, friction changes and split-mu are
    random. With ``excitation = "mu-scaled"`` (the legacy train/test mixes) amplitudes aim at a
    drawn fraction (``utilisation``) of the grip of the most slippery surface of the run, so
    |a|/g betrays mu. With ``excitation = "mu-blind"`` the driver does not know mu: every
    demand is sized for dry asphalt (:data:`DRIVER_MU`), gentle (``gentle`` utilisation range)
    or at the limit (``limit``, with probability ``p_limit``), the same distribution on every
    road, so on ice a limit run slides and the car's ABS/TC/ESC catches it (``esc = true``).

    Parameters
    ----------
    kind : {"train-mix", "test-mix"}
    index : int
        Run number.
    seed : int
        User seed.
    vehicle : VehicleParams
        Sizes steer amplitudes and radii for a target lateral acceleration.
    split : {"train", "validation", "test"}, optional
        Evaluation split: mixed into the seed stream (:data:`SPLITS`), so the splits of one
        mix never share a run.
    """
    spec = mix_spec(kind)
    entropy = [int(spec["stream"]), seed, index]
    if split is not None:
        if split not in SPLITS:
            raise ScenarioError(f"unknown split {split!r} (use one of {', '.join(SPLITS)})")
        entropy = [int(spec["stream"]), SPLITS[split], seed, index]
    rng = np.random.default_rng(np.random.SeedSequence(entropy))
    blind = spec.get("excitation", "mu-scaled") == "mu-blind"
    mans = spec["manoeuvres"]
    roads = spec["roads"]
    road = roads[index % len(roads)]
    man = mans[(index + int(spec["rotation"])) % len(mans)]
    duration = float(rng.uniform(*spec["duration"]))
    # road first: the manoeuvre is sized for the lowest friction it will meet
    segments: list[dict[str, Any]] = [{"start": 0.0, "left": road}]
    if rng.random() < spec["p_split_mu"]:
        other = str(rng.choice([r for r in roads if r != road]))
        segments = [{"start": 0.0, "left": road, "right": other}]
    change_to = None
    if rng.random() < spec["p_mu_change"]:
        change_to = str(rng.choice([r for r in roads if r != road]))
    used = [road] + [sg.get("right", road) for sg in segments] + ([change_to] if change_to else [])
    mu = DRIVER_MU if blind else min(ROAD_TYPES[r] for r in used)
    v_lo, v_hi = spec["speed_kmh"]
    if man in ("dlc",):
        v_hi = min(v_hi, 45.0 + 45.0 * mu / 0.85)
    if man in ("circle", "brake_turn"):
        v_hi = min(v_hi, 100.0)
    speed_kmh = float(rng.uniform(v_lo, v_hi))
    u = speed_kmh / 3.6
    if blind:
        level = "limit" if rng.random() < spec["p_limit"] else "gentle"
        util = float(rng.uniform(*spec[level]))
    else:
        util = float(rng.uniform(*spec["utilisation"]))
    ay = util * mu * GRAVITY
    sign = float(rng.choice([-1.0, 1.0]))
    steering: dict[str, Any]
    speed: list[dict[str, Any]] = [{"kind": "hold"}]
    if man == "dlc":
        dlc = str(rng.choice(["dlc_iso3888_1", "dlc_iso3888_2"]))
        spacing = float(rng.uniform(25.0, 50.0))
        amp = float(np.clip(ay / ((math.pi / spacing) ** 2 * u**2), 0.3, 3.5))
        course = [
            {"kind": "straight", "length": 30.0},
            {"kind": dlc, "direction": "left" if sign > 0 else "right"},
            {"kind": "straight", "length": 60.0},
            {"kind": "serpentine", "cone_spacing": spacing, "amplitude": amp, "cones": 60},
        ]
        steering = {"mode": "path", "course": course}
    elif man == "slalom":
        spacing = float(rng.uniform(25.0, 60.0))
        amp = float(np.clip(ay / ((math.pi / spacing) ** 2 * u**2), 0.3, 4.0))
        cones = int(u * duration / spacing) + 2
        course = [
            {"kind": "straight", "length": 20.0},
            {
                "kind": "serpentine",
                "cone_spacing": spacing,
                "amplitude": sign * amp,
                "cones": cones,
            },
        ]
        steering = {"mode": "path", "course": course}
    elif man == "step":
        delta = sign * _steer_for_ay(ay, u, vehicle)
        t0 = float(rng.uniform(1.0, 3.0))
        steering = {
            "mode": "open_loop",
            "inputs": [
                {"kind": "step", "t0": t0, "amplitude": delta, "rise_time": 0.15},
                {"kind": "step", "t0": t0 + duration / 2, "amplitude": -delta, "rise_time": 0.3},
            ],
        }
    elif man == "sine":
        f = float(rng.uniform(0.25, 1.0))
        delta = sign * 1.2 * _steer_for_ay(ay, u, vehicle)
        steering = {
            "mode": "open_loop",
            "inputs": [
                {
                    "kind": "sine",
                    "t0": 1.0,
                    "amplitude": delta,
                    "frequency": f,
                    "cycles": max(1, int((duration - 2.0) * f)),
                }
            ],
        }
    elif man == "sweep":
        delta = sign * _steer_for_ay(ay, u, vehicle)
        steering = {
            "mode": "open_loop",
            "inputs": [
                {
                    "kind": "sweep",
                    "t0": 1.0,
                    "amplitude": delta,
                    "f0": 0.2,
                    "f1": float(rng.uniform(1.2, 2.5)),
                    "duration": duration - 2.0,
                }
            ],
        }
    elif man in ("circle", "brake_turn"):
        radius = max(u**2 / max(ay, 0.5), 15.0)
        course = [
            {"kind": "straight", "length": 10.0},
            {"kind": "arc", "radius": sign * radius, "angle": 1.3 * u * duration / radius + 1.0},
        ]
        steering = {"mode": "path", "course": course}
        if man == "brake_turn":
            decel = float(rng.uniform(0.2, 0.6)) * mu * GRAVITY
            speed = [
                {"kind": "hold", "duration": float(rng.uniform(3.0, 6.0))},
                {"kind": "brake", "decel": decel, "duration": float(rng.uniform(2.0, 4.0))},
                {"kind": "hold"},
            ]
    else:  # pragma: no cover - the table lists only the kinds above
        raise ScenarioError(f"unknown mix manoeuvre {man!r}")
    if man != "brake_turn" and rng.random() < spec["p_speed_change"]:
        acc = float(rng.uniform(0.5, 2.0)) * mu
        speed = [
            {"kind": "hold", "duration": float(rng.uniform(2.0, 5.0))},
            {"kind": "accel", "accel": acc, "duration": float(rng.uniform(2.0, 4.0))},
            {"kind": "hold", "duration": float(rng.uniform(2.0, 5.0))},
            {"kind": "brake", "decel": acc * 1.5, "duration": float(rng.uniform(2.0, 4.0))},
            {"kind": "hold"},
        ]
    if change_to is not None:
        at = float(rng.uniform(0.3, 0.7)) * u * duration
        segments.append({"start": at, "left": change_to})
    return Scenario(
        name=f"{kind}-{index:03d}",
        description=f"{kind} run {index}: {man} at {speed_kmh:.0f} km/h on {road}",
        duration=duration,
        speed_kmh=speed_kmh,
        steering=steering,
        speed=speed,
        road=segments,
        sensors=spec.get("sensors", "default"),
        esc=bool(spec.get("esc", False)),
    )
