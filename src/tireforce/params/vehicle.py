"""Vehicle parameters: a frozen dataclass loaded from the ``[vehicle]`` table of a TOML file.

The keys of the data contract (``shared/docs/data-contract.md``) are the ones the
estimator needs. Keys that only the simulator needs (suspension, inertia of the
sprung mass and the wheels, aerodynamics, powertrain limits) take documented
defaults, so a file with only the contract's keys loads. Other tables in the file
(``[tire]``, ``[sensors]``, ...) are left alone for their own readers.

The default is the paper's Table 4 vehicle (Wang, Li & Feng, *Machines* 2023, 11, 344),
shipped as ``params/data/paper_table4.toml`` and loaded by ``load_vehicle()``.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

from tireforce.errors import TireforceError

GRAVITY = 9.80665
"""Standard gravity [m/s^2]."""

#: Named vehicles shipped with the package.
NAMED_VEHICLES = {"paper-table4": "paper_table4.toml", "default": "paper_table4.toml"}

#: Keys of the data contract; all must be present in a vehicle file.
CONTRACT_KEYS = (
    "mass",
    "yaw_inertia",
    "a",
    "b",
    "cg_height",
    "track_front",
    "track_rear",
    "wheel_radius",
    "cornering_stiffness_front",
    "cornering_stiffness_rear",
    "longitudinal_stiffness",
)


#: A vehicle parameter more than this many times its Table 4 / documented default is refused
#: (a unit mistake or a corrupted file; a 40 t truck is 28 times the default mass).
PLAUSIBLE_RATIO = 1000.0
#: An IMU position ``imu_x``, ``imu_y``, ``imu_z`` farther than this from the CG is refused [m]
#: (as the simulator's mounting, :class:`tireforce.simulator.mounting.Mounting`).
IMU_OFFSET_MAX = 2.0


class VehicleParameterError(TireforceError, ValueError):
    """A vehicle file or mapping is missing a key, has an unknown key or an invalid value."""


def _p(default: Any, unit: str, doc: str, *, positive: bool = True, contract: bool = False):
    return field(
        default=default,
        metadata={"unit": unit, "doc": doc, "positive": positive, "contract": contract},
    )


def _c(unit: str, doc: str):
    # contract keys have no default: they must be given (kw_only makes the order free)
    return field(metadata={"unit": unit, "doc": doc, "positive": True, "contract": True})


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleParams:
    """Parameters of a four-wheel vehicle [SI units].

    The first eleven fields are the data contract's keys (the paper's Table 4 plus the
    longitudinal stiffness). The remaining fields are needed only by the simulator and
    take documented defaults for a 1.4 t C-segment 4WID car with hub motors.

    Attributes
    ----------
    mass : float
        Total vehicle mass [kg]. Table 4: 1412.
    yaw_inertia : float
        Moment of inertia about the vertical axis through the CG [kg m^2]. Table 4: 1536.7.
    a, b : float
        Longitudinal distance from the CG to the front / rear axle [m]. Table 4: 1.015 / 1.895.
    cg_height : float
        Height of the CG above ground [m]. Table 4: 0.540.
    track_front, track_rear : float
        Full track widths [m]. Table 4: 1.675 (the paper's "Wheelbase W").
    wheel_radius : float
        Effective rolling radius [m]. Table 4: 0.353.
    cornering_stiffness_front, cornering_stiffness_rear : float
        Cornering stiffness per tire at nominal load [N/rad]. Table 4: 34 400 / 30 200.
    longitudinal_stiffness : float
        Longitudinal slip stiffness per tire [N per unit slip]. Not in the paper. Default
        80 000 N for a 235/55R20 tire at about 4.5 kN: Pacejka, *Tire and Vehicle Dynamics*,
        3rd ed. (2012), App. 3, MF 205/60R15 reference set, gives C_Fk = p_Kx1 Fz0 =
        21.7 x 4000 N = 87 kN; the rule of thumb C_x = 15-20 Fz (Gillespie, *Fundamentals of
        Vehicle Dynamics*, 1992, ch. 10; Wong, *Theory of Ground Vehicles*, 4th ed., 2008,
        sec. 1.4) gives 68-90 kN at the 4.5 kN front load of Table 4.
    """

    # --- data-contract keys (Table 4) -------------------------------------------------
    mass: float = _c("kg", "total vehicle mass")
    yaw_inertia: float = _c("kg m^2", "yaw moment of inertia about the CG")
    a: float = _c("m", "CG to front axle")
    b: float = _c("m", "CG to rear axle")
    cg_height: float = _c("m", "CG height above ground")
    track_front: float = _c("m", "front track, full width")
    track_rear: float = _c("m", "rear track, full width")
    wheel_radius: float = _c("m", "effective rolling radius")
    cornering_stiffness_front: float = _c("N/rad", "front cornering stiffness per tire")
    cornering_stiffness_rear: float = _c("N/rad", "rear cornering stiffness per tire")
    longitudinal_stiffness: float = _c("N", "longitudinal slip stiffness per tire")

    # --- simulator-only keys, documented defaults --------------------------------------
    name: str = field(default="custom", metadata={"unit": "", "doc": "label", "positive": False})
    roll_inertia: float = _p(
        450.0,
        "kg m^2",
        "sprung-mass roll inertia about the CG; C-segment cars 400-600 "
        "(Heydinger et al., SAE 1999-01-1336, measured inertias)",
    )
    pitch_inertia: float = _p(
        1500.0,
        "kg m^2",
        "sprung-mass pitch inertia; about the yaw inertia for sedans "
        "(Heydinger et al., SAE 1999-01-1336)",
    )
    unsprung_mass: float = _p(
        45.0,
        "kg",
        "unsprung mass per corner incl. hub motor (wheel+tire ~20 kg, in-wheel motor ~25 kg)",
    )
    wheel_inertia: float = _p(1.2, "kg m^2", "spin inertia of wheel, tire and motor rotor")
    spring_rate_front: float = _p(
        27000.0,
        "N/m",
        "front spring rate at the wheel; ~1.3 Hz ride frequency "
        "(Gillespie 1992, ch. 6: 1.0-1.5 Hz for passenger cars)",
    )
    spring_rate_rear: float = _p(19000.0, "N/m", "rear spring rate at the wheel; ~1.5 Hz")
    damper_rate_front: float = _p(2000.0, "N s/m", "front damper at the wheel; damping ratio ~0.3")
    damper_rate_rear: float = _p(1250.0, "N s/m", "rear damper at the wheel; damping ratio ~0.3")
    anti_roll_front: float = _p(
        25000.0, "N m/rad", "front anti-roll bar stiffness (roll moment per roll angle)"
    )
    anti_roll_rear: float = _p(8000.0, "N m/rad", "rear anti-roll bar stiffness")
    roll_centre_height_front: float = _p(
        0.05,
        "m",
        "front roll-centre height (MacPherson, Milliken & Milliken 1995 ch. 17)",
        positive=False,
    )
    roll_centre_height_rear: float = _p(
        0.10, "m", "rear roll-centre height (twist beam / multilink)", positive=False
    )
    tire_vertical_stiffness: float = _p(
        250000.0, "N/m", "radial tire stiffness (Pacejka 2012 App. 3: 2.0-2.5e5 N/m)"
    )
    drag_coefficient: float = _p(0.30, "-", "aerodynamic drag coefficient")
    frontal_area: float = _p(2.3, "m^2", "frontal area")
    air_density: float = _p(1.206, "kg/m^3", "air density at 20 degC, sea level")
    rolling_resistance: float = _p(0.012, "-", "rolling resistance coefficient (Wong 2008)")
    motor_torque_max: float = _p(600.0, "N m", "peak hub-motor torque per wheel")
    motor_power_max: float = _p(30000.0, "W", "peak hub-motor power per wheel")
    brake_torque_max: float = _p(2500.0, "N m", "maximum brake torque per wheel")
    steer_angle_max: float = _p(0.6, "rad", "maximum road-wheel steer angle")
    steering_ratio: float = _p(16.0, "-", "steering-wheel to road-wheel angle ratio")
    # --- where the IMU sits (optional; default at the CG) ---------------------------------
    imu_x: float = _p(
        0.0, "m", "IMU position from the CG, forward (ISO 8855); 0: at the CG", positive=False
    )
    imu_y: float = _p(0.0, "m", "IMU position from the CG, left; 0: at the CG", positive=False)
    imu_z: float = _p(
        0.0,
        "m",
        "IMU position from the CG, up; 0: at the CG (documented only: roll and pitch rates "
        "are not measured, so it is not compensated)",
        positive=False,
    )

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "name":
                if not isinstance(value, str):
                    raise VehicleParameterError(
                        f"vehicle key 'name' must be a string, got {value!r}"
                    )
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise VehicleParameterError(
                    f"vehicle key {f.name!r} must be a number [{f.metadata['unit']}], got {value!r}"
                )
            if not math.isfinite(value):
                raise VehicleParameterError(f"vehicle key {f.name!r} must be finite, got {value!r}")
            if f.metadata.get("positive") and value <= 0:
                raise VehicleParameterError(
                    f"vehicle key {f.name!r} must be positive [{f.metadata['unit']}], got {value!r}"
                )
            default = f.default if isinstance(f.default, int | float) else None
            if default and abs(value) > PLAUSIBLE_RATIO * abs(default):
                raise VehicleParameterError(
                    f"vehicle key {f.name!r} = {value!r} [{f.metadata['unit']}] is more than "
                    f"{PLAUSIBLE_RATIO:g} times its typical value {default!r}: check the units"
                )
            # store plain floats so the dataclass is hashable and JSON friendly
            object.__setattr__(self, f.name, float(value))
        for key in ("imu_x", "imu_y", "imu_z"):
            if abs(getattr(self, key)) > IMU_OFFSET_MAX:
                raise VehicleParameterError(
                    f"vehicle key {key!r} = {getattr(self, key)!r} m: an IMU more than "
                    f"{IMU_OFFSET_MAX:g} m from the CG: check the units"
                )
        if self.a + self.b <= 0:  # pragma: no cover - a, b > 0 already; kept for clarity
            raise VehicleParameterError("wheelbase a + b must be positive")
        if self.cg_height >= min(self.track_front, self.track_rear):
            raise VehicleParameterError(
                f"cg_height {self.cg_height} m is not below the track width: check the units"
            )

    # --- derived quantities -------------------------------------------------------------
    @property
    def wheelbase(self) -> float:
        """Wheelbase l = a + b [m]."""
        return self.a + self.b

    @property
    def weight(self) -> float:
        """Vehicle weight m g [N]."""
        return self.mass * GRAVITY

    @property
    def wheel_x(self) -> tuple[float, float, float, float]:
        """Longitudinal wheel-centre positions from the CG, order fl, fr, rl, rr [m]."""
        return (self.a, self.a, -self.b, -self.b)

    @property
    def wheel_y(self) -> tuple[float, float, float, float]:
        """Lateral wheel-centre positions from the CG (y left), order fl, fr, rl, rr [m]."""
        tf, tr = self.track_front / 2, self.track_rear / 2
        return (tf, -tf, tr, -tr)

    @property
    def cornering_stiffness(self) -> tuple[float, float, float, float]:
        """Cornering stiffness per wheel, order fl, fr, rl, rr [N/rad]."""
        cf, cr = self.cornering_stiffness_front, self.cornering_stiffness_rear
        return (cf, cf, cr, cr)

    def replace(self, **changes: Any) -> VehicleParams:
        """Return a validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """All fields as a plain dict (the ``[vehicle]`` table)."""
        return dataclasses.asdict(self)

    def to_toml(self) -> str:
        """The ``[vehicle]`` table as TOML text, with units in comments."""
        lines = ["[vehicle]"]
        for f in fields(self):
            v = getattr(self, f.name)
            text = f'"{v}"' if isinstance(v, str) else repr(float(v))
            unit = f.metadata.get("unit", "")
            lines.append(f"{f.name} = {text}" + (f"  # {unit}" if unit else ""))
        return "\n".join(lines) + "\n"

    @classmethod
    def field_units(cls) -> dict[str, str]:
        """Unit of every field, e.g. ``{"mass": "kg", ...}``."""
        return {f.name: f.metadata.get("unit", "") for f in fields(cls)}


def vehicle_from_mapping(table: Mapping[str, Any], *, source: str = "mapping") -> VehicleParams:
    """Build :class:`VehicleParams` from a ``[vehicle]`` table.

    Parameters
    ----------
    table : mapping
        Keys as in the data contract (plus optional simulator keys).
    source : str
        Where the table came from, for error messages.

    Raises
    ------
    VehicleParameterError
        For a missing contract key, an unknown (e.g. misspelt) key or an invalid value.
    """
    known = {f.name for f in fields(VehicleParams)}
    unknown = sorted(set(table) - known)
    if unknown:
        hints = []
        for key in unknown:
            import difflib

            close = difflib.get_close_matches(key, sorted(known), n=1)
            hints.append(f"{key!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise VehicleParameterError(f"{source}: unknown vehicle key(s) " + ", ".join(hints))
    missing = [k for k in CONTRACT_KEYS if k not in table]
    if missing:
        raise VehicleParameterError(
            f"{source}: missing vehicle key(s) {', '.join(map(repr, missing))} "
            "(required by the data contract)"
        )
    try:
        return VehicleParams(**dict(table))
    except VehicleParameterError as exc:
        raise VehicleParameterError(f"{source}: {exc}") from None


def load_vehicle(source: str | Path | None = None) -> VehicleParams:
    """Load vehicle parameters from a TOML file or a shipped name.

    Parameters
    ----------
    source : str or path, optional
        A path to a TOML file with a ``[vehicle]`` table, or a shipped name
        (``"paper-table4"``, ``"default"``). ``None`` gives the paper's Table 4 vehicle.

    Returns
    -------
    VehicleParams
    """
    if source is None:
        source = "default"
    if isinstance(source, str) and source in NAMED_VEHICLES:
        text = (
            resources.files("tireforce.params").joinpath("data", NAMED_VEHICLES[source]).read_text()
        )
        label = f"built-in vehicle {source!r}"
    else:
        path = Path(source)
        if not path.is_file():
            raise VehicleParameterError(
                f"vehicle file {str(path)!r} not found (shipped names: {', '.join(NAMED_VEHICLES)})"
            )
        text = path.read_text()
        label = str(path)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleParameterError(f"{label}: not valid TOML: {exc}") from None
    if "vehicle" not in doc or not isinstance(doc["vehicle"], Mapping):
        raise VehicleParameterError(f"{label}: no [vehicle] table")
    return vehicle_from_mapping(doc["vehicle"], source=label)
