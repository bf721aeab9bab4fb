"""A checked table of unit conversions to SI, used by :mod:`tireforce.io` only.

Everything inside tireforce is SI (``shared/docs/data-contract.md``); vendor logs are not.
Each unit a channel map may name is listed here with its physical dimension and its
factor to the SI unit of that dimension, so that a conversion is always explicit and an
unknown unit is an error, never a guess.

Spellings are matched exactly after removing spaces, then case-insensitively for units
of more than one letter (``"Deg"``, ``"KPH"``, ``"NM"``; never ``"G"`` or ``"M"``). The
table holds the spellings real DBC and MDF files use (:data:`DBC_SPELLINGS`: ``degrees``,
``°``, ``Unit_KiloMeterPerHour``, ``Unit_DegreOfArc``, ``m/s²``, ``U/min`` ...). A spelling
that could mean two units (``"km/h or MPH"``, ``"grad"``, ``"Grad/sec"``: degree in
German, gon elsewhere) is deliberately absent: such a
unit must be stated in the channel map. All conversions are linear through zero (no
offsets: no temperatures are needed).

Examples
--------
>>> to_si([36.0], "km/h")
array([10.])
>>> round(float(to_si(60.0, "rpm")), 6)
6.283185
"""

from __future__ import annotations

import math

import numpy as np

from tireforce.errors import TireforceError
from tireforce.params.vehicle import GRAVITY

G = GRAVITY
"""Standard gravity [m/s^2] (the factor of the unit ``g``)."""

#: SI unit of each dimension.
SI_UNITS: dict[str, str] = {
    "time": "s",
    "length": "m",
    "speed": "m/s",
    "acceleration": "m/s^2",
    "angle": "rad",
    "angular_velocity": "rad/s",
    "angular_acceleration": "rad/s^2",
    "force": "N",
    "torque": "N m",
    "dimensionless": "-",
}

_DEG = math.pi / 180.0
_RPM = 2.0 * math.pi / 60.0

#: unit spelling -> (dimension, factor to the SI unit of the dimension)
UNIT_TABLE: dict[str, tuple[str, float]] = {
    # time
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
    "us": ("time", 1e-6),
    "µs": ("time", 1e-6),
    "min": ("time", 60.0),
    "h": ("time", 3600.0),
    # length
    "m": ("length", 1.0),
    "mm": ("length", 1e-3),
    "cm": ("length", 1e-2),
    "km": ("length", 1e3),
    # speed
    "m/s": ("speed", 1.0),
    "km/h": ("speed", 1.0 / 3.6),
    "kph": ("speed", 1.0 / 3.6),
    "mph": ("speed", 0.44704),
    # acceleration
    "m/s^2": ("acceleration", 1.0),
    "m/s2": ("acceleration", 1.0),
    "m/s²": ("acceleration", 1.0),
    "g": ("acceleration", GRAVITY),
    "mg": ("acceleration", GRAVITY * 1e-3),
    "%g": ("acceleration", GRAVITY * 1e-2),
    # angle
    "rad": ("angle", 1.0),
    "mrad": ("angle", 1e-3),
    "deg": ("angle", _DEG),
    "°": ("angle", _DEG),
    # angular velocity
    "rad/s": ("angular_velocity", 1.0),
    "deg/s": ("angular_velocity", _DEG),
    "°/s": ("angular_velocity", _DEG),
    "rpm": ("angular_velocity", _RPM),
    "1/min": ("angular_velocity", _RPM),
    "rev/min": ("angular_velocity", _RPM),
    "rev/s": ("angular_velocity", 2.0 * math.pi),
    "rps": ("angular_velocity", 2.0 * math.pi),
    # angular acceleration
    "rad/s^2": ("angular_acceleration", 1.0),
    "deg/s^2": ("angular_acceleration", _DEG),
    # force
    "N": ("force", 1.0),
    "kN": ("force", 1e3),
    "daN": ("force", 10.0),
    # torque
    "N m": ("torque", 1.0),
    "Nm": ("torque", 1.0),
    "N.m": ("torque", 1.0),
    "N*m": ("torque", 1.0),
    "kN m": ("torque", 1e3),
    "kNm": ("torque", 1e3),
    # dimensionless
    "-": ("dimensionless", 1.0),
    "1": ("dimensionless", 1.0),
    "": ("dimensionless", 1.0),
    "%": ("dimensionless", 1e-2),
}

#: Spellings found in production DBC files (Vector ``Unit_*`` names of VW/Audi databases,
#: CANdb++ defaults, German abbreviations), each an alias of a unit of :data:`UNIT_TABLE`.
DBC_SPELLINGS: dict[str, str] = {
    # angle
    "degree": "deg",
    "degrees": "deg",
    "Deg": "deg",
    "DEG": "deg",
    "deg.": "deg",
    "Unit_DegreOfArc": "deg",
    "Unit_DegreeOfArc": "deg",
    "°Grad": "deg",
    "radian": "rad",
    "radians": "rad",
    # angular velocity
    "deg/sec": "deg/s",
    "degrees/s": "deg/s",
    "degree/s": "deg/s",
    "deg/s ": "deg/s",
    "Unit_DegreOfArcPerSecon": "deg/s",
    "Unit_DegreOfArcPerSecond": "deg/s",
    "Unit_DegreeOfArcPerSecond": "deg/s",
    "°Grad/s": "deg/s",
    "rad/sec": "rad/s",
    "Unit_RadianPerSecond": "rad/s",
    "U/min": "rpm",
    "1/mn": "rpm",
    "r/min": "rpm",
    "Unit_MinutInver": "rpm",
    "Unit_RevolutionsPerMinut": "rpm",
    # speed
    "kmh": "km/h",
    "km/hr": "km/h",
    "kmph": "km/h",
    "Unit_KiloMeterPerHour": "km/h",
    "Unit_KiloMeterPerHou": "km/h",
    "Unit_MeterPerSecond": "m/s",
    "Unit_MeterPerSecon": "m/s",
    "Unit_KilometerPerHour": "km/h",
    "km / h": "km/h",
    "m/sec": "m/s",
    "mi/h": "mph",
    # acceleration
    "m/sec^2": "m/s^2",
    "m/s/s": "m/s^2",
    "m/(s*s)": "m/s^2",
    "Unit_MeterPerSeconSquar": "m/s^2",
    "Unit_MeterPerSecondSquared": "m/s^2",
    "Unit_Gravi": "g",
    "Unit_Gravity": "g",
    "Unit_ForceOfGravi": "g",
    "Unit_PerCentOfForceOfGravi": "%g",
    "m/sec2": "m/s^2",
    # torque, force
    "Unit_NewtoMeter": "N m",
    "Unit_NewtonMeter": "N m",
    "Unit_Newto": "N",
    "Unit_Newton": "N",
    # time, length, dimensionless
    "sec": "s",
    "Unit_Secon": "s",
    "Unit_Second": "s",
    "Unit_MilliSecon": "ms",
    "Unit_MilliSecond": "ms",
    "Unit_Meter": "m",
    "meter": "m",
    "Unit_MilliMeter": "mm",
    "millimeter": "mm",
    "Unit_Centimeter": "cm",
    "Unit_KiloMeter": "km",
    "Unit_Minut": "min",
    "minute": "min",
    "Unit_Hours": "h",
    "hour": "h",
    "Unit_KiloNewto": "kN",
    "Unit_PerCent": "%",
    "percent": "%",
    "Unit_None": "-",
    "unitless": "-",
}

for _alias, _unit in DBC_SPELLINGS.items():
    UNIT_TABLE.setdefault(_alias.strip(), UNIT_TABLE[_unit])


class UnitError(TireforceError, ValueError):
    """A unit is not in the table, or a conversion between dimensions was asked for."""


def _key(unit: str) -> str:
    return unit.strip()


def _lookup(unit: str) -> tuple[str, float]:
    if not isinstance(unit, str):
        raise UnitError(f"unit must be a string, got {unit!r}")
    key = _key(unit)
    if key in UNIT_TABLE:
        return UNIT_TABLE[key]
    squashed = key.replace(" ", "")
    for name, entry in UNIT_TABLE.items():
        if name.replace(" ", "") == squashed:
            return entry
    if len(squashed) > 1 and squashed.lower() != "mg":
        folded = [
            entry
            for name, entry in UNIT_TABLE.items()
            if len(name) > 1 and name.replace(" ", "").lower() == squashed.lower()
        ]
        if folded and all(e == folded[0] for e in folded):
            return folded[0]
    known = ", ".join(sorted(k for k in UNIT_TABLE if k))
    raise UnitError(f"unknown unit {unit!r}; known units: {known}")


def is_known(unit: str) -> bool:
    """``True`` when ``unit`` is in :data:`UNIT_TABLE`."""
    try:
        _lookup(unit)
    except UnitError:
        return False
    return True


def dimension_of(unit: str) -> str:
    """The physical dimension of a unit (a key of :data:`SI_UNITS`).

    Raises
    ------
    UnitError
        For a unit that is not in the table.
    """
    return _lookup(unit)[0]


def factor_to_si(unit: str) -> float:
    """The factor that turns a value in ``unit`` into the SI unit of its dimension."""
    return _lookup(unit)[1]


def si_unit_of(unit: str) -> str:
    """The SI unit with the same dimension as ``unit`` (e.g. ``"km/h"`` -> ``"m/s"``)."""
    return SI_UNITS[dimension_of(unit)]


def same_unit(a: str, b: str) -> bool:
    """``True`` when two spellings denote the same unit (same dimension and factor)."""
    da, fa = _lookup(a)
    db, fb = _lookup(b)
    return da == db and math.isclose(fa, fb, rel_tol=1e-12)


def to_si(values, unit: str):
    """Convert values from ``unit`` to the SI unit of its dimension.

    Parameters
    ----------
    values : array_like
        Values in ``unit``.
    unit : str
        A unit of :data:`UNIT_TABLE`.

    Returns
    -------
    ndarray
        Values in SI units [SI unit of the dimension].
    """
    return np.asarray(values, dtype=float) * factor_to_si(unit)


def from_si(values, unit: str):
    """Convert SI values into ``unit`` (the inverse of :func:`to_si`)."""
    return np.asarray(values, dtype=float) / factor_to_si(unit)


def convert(values, from_unit: str, to_unit: str):
    """Convert values between two units of the same dimension.

    Raises
    ------
    UnitError
        When the units are unknown or of different dimensions.
    """
    d_from, f_from = _lookup(from_unit)
    d_to, f_to = _lookup(to_unit)
    if d_from != d_to:
        raise UnitError(
            f"cannot convert {from_unit!r} ({d_from}) to {to_unit!r} ({d_to}): different dimensions"
        )
    return np.asarray(values, dtype=float) * (f_from / f_to)


__all__ = [
    "DBC_SPELLINGS",
    "G",
    "SI_UNITS",
    "UNIT_TABLE",
    "UnitError",
    "convert",
    "dimension_of",
    "factor_to_si",
    "from_si",
    "is_known",
    "same_unit",
    "si_unit_of",
    "to_si",
]
