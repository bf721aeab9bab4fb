"""Channel maps: which log channel or DBC signal feeds which contract column, in which unit.

A channel map is a small TOML file. Each entry of its ``[channels]`` table maps one
contract column to one source (an MDF channel name, or a DBC signal ``Signal`` /
``Message.Signal``) with the source unit and an optional linear correction::

    [map]
    name = "paper-car"
    wheel_radius = 0.353          # m; needed only for wheel speeds given as km/h or m/s
    max_age = 0.05                # s; optional stale limit for every channel

    [channels]
    ax       = { source = "Imu.AccelLong", unit = "g" }
    yaw_rate = { source = "Imu.YawRate",   unit = "deg/s", sign = -1 }   # SAE: clockwise
    delta_fl = { source = "SteeringWheelAngle", unit = "deg", steering_ratio = 15.8, shared = true }
    delta_fr = { source = "SteeringWheelAngle", unit = "deg", steering_ratio = 15.8, shared = true }
    omega_fl = { source = "WheelSpeedFL",  unit = "rpm" }

An entry may combine several signals (all in the source unit, before the conversion)::

    yaw_rate = { source = "ESP_02.ESP_Gierrate", sign_source = "ESP_02.ESP_VZ_Gierrate" }
    delta_fl = { source = "STEER.ANGLE", fine_source = "STEER.FRACTION", steering_ratio = 14 }
    omega_fl = { expression = "(hi * 256 + lo) * 0.01", inputs = { hi = "W.H", lo = "W.L" } }

``sign_source``: magnitude and sign bit, the value is negative where the sign signal
equals ``sign_negative`` (default 1); ``fine_source``: coarse + fine part; ``expression``:
a few named ``inputs`` combined through the safe grammar of :mod:`tireforce.io.expr`.
Per entry, ``invalid = [...]`` (physical values, source unit) and ``invalid_raw = [...]``
(raw DBC integers) mark sentinels ("no data", "init") of the main input (a table
``{ name = [...] }`` names the input of a combination), and ``quality = { source = "Q",
valid = [3] }`` (or ``invalid = [...]``, or a list of such tables) turns the value into NaN
where a validity or quality signal says so; the estimator bridges and flags NaN inputs.

``unit`` may be left out for DBC and MDF sources: the file's unit is then read through
the table of :mod:`tireforce.units`, and a file unit the table does not know (or none) is
an error that asks for ``unit`` in the map. ``axes = "SAE J670"`` (in ``[map]`` or an
entry) flips the lateral, yaw and steer columns of a source in SAE axes (y right, z down)
into the contract's ISO 8855 axes; ``"ISO 8855"`` is the default.

Conversion of a source value ``raw`` (the channel's physical value, after the DBC or MDF
conversion and the combination) into the contract's SI value::

    x   = scale * raw + offset                 # still in `unit`
    si  = sign * axes_sign * to_si(x, unit)    # tireforce.units, checked table
    si /= steering_ratio                       # only when given (steering-wheel angle)
    si /= wheel_radius                         # only for a speed-unit wheel speed -> rad/s

Errors (all :class:`ChannelMapError`, naming the column, source or key): an unknown
column, a required sensor column left unmapped, an unknown unit, a unit whose dimension
does not fit the column (e.g. ``deg`` for ``omega_fl``), the same column given twice, the
same source used by two columns without ``shared = true`` on both, unknown keys, a sign
other than +-1, and a non-positive ratio, radius or age.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from tireforce import units
from tireforce.contract import (
    ESTIMATOR_INPUTS,
    SENSOR_COLUMNS,
    TRUE_UNITS,
    TRUTH_COLUMNS,
    unit_of,
)
from tireforce.errors import DataContractError
from tireforce.io.expr import Expression, ExpressionError

#: Columns a channel map may feed (``t`` comes from the log's time stamps).
MAPPABLE_COLUMNS: tuple[str, ...] = (
    tuple(c for c in ESTIMATOR_INPUTS if c != "t") + TRUTH_COLUMNS + tuple(TRUE_UNITS)
)

#: Sensor columns every map must feed.
REQUIRED_COLUMNS: tuple[str, ...] = tuple(c for c in SENSOR_COLUMNS if c != "t")

_ENTRY_KEYS = {
    "source",
    "sign_source",
    "sign_negative",
    "fine_source",
    "expression",
    "inputs",
    "invalid",
    "invalid_raw",
    "quality",
    "axes",
    "unit",
    "scale",
    "offset",
    "sign",
    "steering_ratio",
    "wheel_radius",
    "group",
    "max_age",
    "shared",
    "comment",
}
_MAP_KEYS = {"name", "description", "wheel_radius", "max_age", "raster", "resample", "axes"}

#: Named axis conventions -> sign of each contract column whose axis differs from ISO 8855.
#: SAE J670 has y to the right and z down: lateral quantities, yaw rate and steer angles
#: change sign; x quantities, wheel spin and vertical loads do not (loads are magnitudes).
AXES: dict[str, dict[str, int]] = {
    "ISO 8855": {},
    "SAE J670": {
        c: -1
        for c in (
            "ay",
            "yaw_rate",
            "delta_fl",
            "delta_fr",
            "fy_fl",
            "fy_fr",
            "fy_rl",
            "fy_rr",
            "true_v",
            "true_sideslip",
            "true_yaw_rate",
            "true_ay",
            "true_roll",
            "true_slip_angle_fl",
            "true_slip_angle_fr",
            "true_slip_angle_rl",
            "true_slip_angle_rr",
        )
    },
}
_AXES_ALIASES = {"iso": "ISO 8855", "iso8855": "ISO 8855", "sae": "SAE J670", "saej670": "SAE J670"}


def axes_name(value: str, where: str) -> str:
    """The canonical name of an axis convention (``"SAE J670"``, ``"ISO 8855"``)."""
    key = str(value).replace(" ", "").replace("-", "").lower()
    name = _AXES_ALIASES.get(key)
    if name is None:
        raise ChannelMapError(f"{where}: axes must be one of {', '.join(AXES)}, got {value!r}")
    return name


class ChannelMapError(DataContractError):
    """A channel map is malformed or does not fit the data contract."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ChannelSpec:
    """How one contract column is made from one source channel.

    Attributes
    ----------
    column : str
        Contract column (e.g. ``"omega_fl"``).
    source : str
        MDF channel name, or DBC signal name (``"Signal"`` or ``"Message.Signal"``).
    unit : str
        Unit of the source's physical value (a key of :data:`tireforce.units.UNIT_TABLE`).
    scale, offset : float
        Linear correction applied in the source unit: ``scale * raw + offset``.
    sign : int
        +1 or -1 (e.g. -1 for a yaw rate positive clockwise, SAE J670 axes).
    steering_ratio : float or None
        Steering-wheel to road-wheel ratio [-] for a steering-wheel angle source.
    wheel_radius : float or None
        Rolling radius [m] for a wheel speed given as circumferential speed.
    group : int, str or None
        MDF only: data-group index or group name/comment, for channels that occur in
        several groups.
    max_age : float or None
        Stale limit [s]: older held values become NaN. ``None``: the reader's default.
    shared : bool
        Allow the same source to feed other columns too.
    """

    column: str
    source: str
    unit: str | None
    scale: float = 1.0
    offset: float = 0.0
    sign: int = 1
    steering_ratio: float | None = None
    wheel_radius: float | None = None
    group: int | str | None = None
    max_age: float | None = None
    shared: bool = False
    comment: str = ""
    inputs: dict[str, str] = field(default_factory=dict)
    expression: Expression | None = None
    invalid: dict[str, tuple[float, ...]] = field(default_factory=dict)
    invalid_raw: dict[str, tuple[int, ...]] = field(default_factory=dict)
    quality: tuple[tuple[str, tuple[float, ...] | None, tuple[float, ...]], ...] = ()
    axes: str | None = None
    axes_sign: int = 1
    form: str = "plain"
    sign_negative: float = 1.0

    @property
    def sources(self) -> list[str]:
        """Every signal the entry reads: its inputs, then its quality signals."""
        out = list(dict.fromkeys(self.inputs.values()))
        for q, _, _ in self.quality:
            if q not in out:
                out.append(q)
        return out

    @property
    def combined(self) -> bool:
        """``True`` when the entry combines several signals or checks quality/sentinels."""
        return (
            self.expression is not None
            or bool(self.quality)
            or bool(self.invalid)
            or bool(self.invalid_raw)
        )

    def combine(
        self,
        values: Mapping[str, np.ndarray],
        raws: Mapping[str, np.ndarray] | None = None,
    ) -> np.ndarray:
        """The entry's source-unit value from its signals, NaN where invalid.

        Parameters
        ----------
        values : mapping
            Source name -> physical values [DBC/MDF unit], aligned on the same samples.
        raws : mapping, optional
            Source name -> raw integers (CAN), for ``invalid_raw``.

        Returns
        -------
        ndarray
            Combined value [``unit``]; NaN where a sentinel or the quality signal says so.
        """
        named = {k: np.asarray(values[src], dtype=float) for k, src in self.inputs.items()}
        if self.expression is None:
            out = named[next(iter(self.inputs))].copy()
        else:
            out = self.expression(named)
        bad = np.zeros(out.shape, dtype=bool)
        for k, vals in self.invalid.items():
            bad |= np.isin(named[k], vals)
        for k, vals in self.invalid_raw.items():
            src = self.inputs[k]
            if raws is None or src not in raws:
                raise ChannelMapError(
                    f"column {self.column!r}: invalid_raw needs raw DBC values of {src!r} "
                    "(CAN logs only; use invalid = [...] with physical values)"
                )
            bad |= np.isin(np.asarray(raws[src]), np.asarray(vals))
        for src, valid, invalid in self.quality:
            q = np.asarray(values[src], dtype=float)
            if valid is not None:
                bad |= ~np.isin(q, valid)
            bad |= np.isin(q, invalid) | ~np.isfinite(q)
        return np.where(bad, np.nan, out)

    def resolve_unit(self, file_unit: str | None, where: str = "") -> ChannelSpec:
        """Check the map's unit against the unit the file gives its main source, or take
        the file's unit when the map gives none.

        A file unit of the table that differs from the map's unit is an error; a file unit
        the table does not know (or none) is accepted only when the map states ``unit``.
        """
        where = where or f"column {self.column!r}"
        fu = (file_unit or "").strip()
        known = bool(fu) and units.is_known(fu)
        if self.unit is not None:
            if known and not units.same_unit(fu, self.unit):
                raise ChannelMapError(
                    f"{where}: the file gives {self.source!r} in {fu!r}, the channel map "
                    f"says {self.unit!r}"
                )
            return self
        if not known:
            what = f"in {fu!r}, a unit tireforce.units does not know" if fu else "no unit"
            raise ChannelMapError(
                f"{where}: the file gives {self.source!r} {what}; state it in the channel "
                f'map (unit = "...", contract unit {self.target_unit!r})'
            )
        return self.with_unit(fu, where)

    def with_unit(self, unit: str, where: str = "") -> ChannelSpec:
        """This entry with ``unit`` filled in (from the file), checked against the column."""
        _check_dimension(where or f"column {self.column!r}", self.column, unit, self.source)
        return replace(self, unit=unit)

    @property
    def target_unit(self) -> str:
        """SI unit of the contract column."""
        return unit_of(self.column) or "-"

    @property
    def needs_wheel_radius(self) -> bool:
        """``True`` for a wheel speed given as a circumferential speed (km/h, m/s)."""
        return (
            self.unit is not None
            and units.dimension_of(self.unit) == "speed"
            and units.dimension_of(self.target_unit) == "angular_velocity"
        )

    def _radius(self, wheel_radius: float | None) -> float:
        r = self.wheel_radius if self.wheel_radius is not None else wheel_radius
        if r is None:
            raise ChannelMapError(
                f"column {self.column!r}: source {self.source!r} is a speed in {self.unit!r}; "
                "give wheel_radius (in the entry or in [map]) or a vehicle to turn it into "
                "rad/s"
            )
        return float(r)

    def _factor(self, wheel_radius: float | None) -> float:
        if self.unit is None:
            raise ChannelMapError(
                f"column {self.column!r}: source {self.source!r} has no unit yet (it is read "
                "from the DBC or MDF file)"
            )
        f = self.sign * self.axes_sign * units.factor_to_si(self.unit)
        if self.steering_ratio is not None:
            f /= self.steering_ratio
        if self.needs_wheel_radius:
            f /= self._radius(wheel_radius)
        return f

    def to_si(self, raw, wheel_radius: float | None = None) -> np.ndarray:
        """Convert source values into the contract column's SI unit.

        Parameters
        ----------
        raw : array_like
            Physical source values [``unit``].
        wheel_radius : float, optional
            Fallback rolling radius [m] when the entry and the map give none.

        Returns
        -------
        ndarray
            Values [SI unit of ``column``].
        """
        x = self.scale * np.asarray(raw, dtype=float) + self.offset
        return x * self._factor(wheel_radius)

    def to_si_scalar(self, raw: float, wheel_radius: float | None = None) -> float:
        """:meth:`to_si` for one value, in plain floats (the same IEEE operations)."""
        return (self.scale * float(raw) + self.offset) * self._factor(wheel_radius)

    def from_si(self, values, wheel_radius: float | None = None) -> np.ndarray:
        """The inverse of :meth:`to_si`: contract SI values into source values [``unit``]."""
        x = np.asarray(values, dtype=float) / self._factor(wheel_radius)
        return (x - self.offset) / self.scale


@dataclass(frozen=True, slots=True, kw_only=True)
class ChannelMap:
    """A parsed channel map (see the module docstring for the file format).

    Attributes
    ----------
    entries : dict
        Contract column -> :class:`ChannelSpec`.
    name : str
        Label of the map.
    wheel_radius : float or None
        Default rolling radius [m] for speed-unit wheel speeds.
    max_age : float or None
        Default stale limit [s].
    raster : float or None
        Default output raster [s].
    resample : str or None
        Default resampling, ``"hold"`` or ``"linear"``.
    path : str
        File it was read from (``"<mapping>"`` otherwise).
    """

    entries: dict[str, ChannelSpec]
    name: str = "channel-map"
    description: str = ""
    wheel_radius: float | None = None
    max_age: float | None = None
    raster: float | None = None
    resample: str | None = None
    axes: str = "ISO 8855"
    path: str = "<mapping>"
    _extra: dict[str, Any] = field(default_factory=dict)

    def __iter__(self):
        return iter(self.entries.values())

    def __len__(self) -> int:
        return len(self.entries)

    def __contains__(self, column: object) -> bool:
        return column in self.entries

    def __getitem__(self, column: str) -> ChannelSpec:
        return self.entries[column]

    @property
    def columns(self) -> list[str]:
        """Mapped contract columns, in contract order."""
        return [c for c in MAPPABLE_COLUMNS if c in self.entries]

    @property
    def sources(self) -> list[str]:
        """Distinct source names (inputs and quality signals), in column order."""
        seen: dict[str, None] = {}
        for c in self.columns:
            for src in self.entries[c].sources:
                seen.setdefault(src, None)
        return list(seen)

    def with_units(self, units_of: Mapping[str, str]) -> ChannelMap:
        """This map with the units of entries that gave none filled in (column -> unit)."""
        entries = dict(self.entries)
        for col, unit in units_of.items():
            if entries[col].unit is None:
                entries[col] = entries[col].with_unit(unit, f"{self.path}: column {col!r}")
        return replace(self, entries=entries)

    def to_si(self, column: str, raw, wheel_radius: float | None = None) -> np.ndarray:
        """Convert source values of ``column`` to SI (see :meth:`ChannelSpec.to_si`)."""
        return self.entries[column].to_si(raw, self._fallback_radius(wheel_radius))

    def from_si(self, column: str, values, wheel_radius: float | None = None) -> np.ndarray:
        """Convert SI values of ``column`` back into source values."""
        return self.entries[column].from_si(values, self._fallback_radius(wheel_radius))

    def _fallback_radius(self, wheel_radius: float | None) -> float | None:
        # entry radius > [map] radius > the caller's (vehicle's) radius
        return self.wheel_radius if self.wheel_radius is not None else wheel_radius

    def check_wheel_radius(self, wheel_radius: float | None) -> None:
        """Fail early when a speed-unit wheel speed has no radius to convert with."""
        for spec in self:
            if spec.needs_wheel_radius:
                spec._radius(self._fallback_radius(wheel_radius))


def _positive(where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ChannelMapError(f"{where}: {key} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise ChannelMapError(f"{where}: {key} must be positive, got {value!r}")
    return v


def _number(where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ChannelMapError(f"{where}: {key} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ChannelMapError(f"{where}: {key} must be finite, got {value!r}")
    return v


def _check_dimension(where: str, column: str, unit: str, source: str) -> None:
    try:
        dim = units.dimension_of(unit)
    except units.UnitError as exc:
        raise ChannelMapError(f"{where}: {exc}") from None
    target = unit_of(column) or "-"
    target_dim = units.dimension_of(target)
    if not (dim == target_dim or (dim == "speed" and target_dim == "angular_velocity")):
        raise ChannelMapError(
            f"{where}: column {column!r} is {target_dim} ({target}); unit {unit!r} of source "
            f"{source!r} is {dim}"
        )


def _source_name(where: str, key: str, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ChannelMapError(f"{where}: {key} must be a non-empty signal or channel name")
    return value.strip()


def _numbers(where: str, key: str, value: Any, integer: bool = False) -> tuple:
    vals = value if isinstance(value, list) else [value]
    out = []
    for v in vals:
        if (
            isinstance(v, bool)
            or not isinstance(v, int | float)
            or (integer and not isinstance(v, int))
        ):
            kind = "integers" if integer else "numbers"
            raise ChannelMapError(f"{where}: {key} must be a list of {kind}, got {value!r}")
        out.append(int(v) if integer else float(v))
    return tuple(out)


def _inputs(where: str, raw: Mapping[str, Any]) -> tuple[dict[str, str], Expression | None]:
    """The named inputs and the expression of an entry (plain, sign, fine or expression)."""
    forms = [k for k in ("sign_source", "fine_source", "expression") if k in raw]
    if len(forms) > 1:
        raise ChannelMapError(f"{where}: give only one of {', '.join(forms)}")
    if "expression" in raw:
        if "source" in raw:
            raise ChannelMapError(f"{where}: an expression entry takes inputs, not source")
        table = raw.get("inputs")
        if not isinstance(table, Mapping) or not table:
            raise ChannelMapError(
                f'{where}: expression needs inputs = {{ name = "Message.Signal", ... }}'
            )
        inputs = {str(k): _source_name(where, f"inputs.{k}", v) for k, v in table.items()}
        text = raw["expression"]
        if not isinstance(text, str):
            raise ChannelMapError(f"{where}: expression must be a string")
        try:
            expr = Expression(text, list(inputs))
        except ExpressionError as exc:
            raise ChannelMapError(f"{where}: {exc}") from None
        unused = sorted(set(inputs) - set(expr.used))
        if unused:
            raise ChannelMapError(
                f"{where}: input(s) {', '.join(unused)} not used by the expression"
            )
        return inputs, expr
    if "inputs" in raw:
        raise ChannelMapError(f"{where}: inputs are for expression entries")
    if "source" not in raw:
        raise ChannelMapError(f"{where}: needs a non-empty 'source' string (or an expression)")
    src = _source_name(where, "source", raw["source"])
    if "sign_source" in raw:
        neg = raw.get("sign_negative", 1)
        if isinstance(neg, bool) or not isinstance(neg, int | float):
            raise ChannelMapError(f"{where}: sign_negative must be a number")
        inputs = {"value": src, "sign": _source_name(where, "sign_source", raw["sign_source"])}
        return inputs, Expression(f"where(sign == {float(neg)!r}, -value, value)", list(inputs))
    if "sign_negative" in raw:
        raise ChannelMapError(f"{where}: sign_negative needs sign_source")
    if "fine_source" in raw:
        inputs = {"coarse": src, "fine": _source_name(where, "fine_source", raw["fine_source"])}
        return inputs, Expression("coarse + fine", list(inputs))
    return {"value": src}, None


def _per_input(where: str, key: str, value: Any, inputs: Mapping[str, str], integer: bool):
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if k not in inputs:
                raise ChannelMapError(
                    f"{where}: {key} names {k!r}, not an input ({', '.join(inputs)})"
                )
            out[k] = _numbers(where, f"{key}.{k}", v, integer)
        return out
    return {next(iter(inputs)): _numbers(where, key, value, integer)}


def _quality(where: str, value: Any) -> tuple:
    rules = value if isinstance(value, list) else [value]
    out = []
    for q in rules:
        if not isinstance(q, Mapping) or "source" not in q:
            raise ChannelMapError(
                f'{where}: quality must be {{ source = "Message.Signal", valid = [...] }} '
                "(or invalid = [...]), or a list of such tables"
            )
        extra = sorted(set(q) - {"source", "valid", "invalid"})
        if extra:
            raise ChannelMapError(f"{where}: quality has unknown key(s) {', '.join(extra)}")
        if "valid" not in q and "invalid" not in q:
            raise ChannelMapError(f"{where}: quality needs valid = [...] or invalid = [...]")
        valid = _numbers(where, "quality.valid", q["valid"]) if "valid" in q else None
        invalid = _numbers(where, "quality.invalid", q["invalid"]) if "invalid" in q else ()
        out.append((_source_name(where, "quality.source", q["source"]), valid, invalid))
    return tuple(out)


def _parse_entry(where: str, column: str, raw: Any, map_axes: str | None = None) -> ChannelSpec:
    if isinstance(raw, str):
        raise ChannelMapError(
            f"{where}: column {column!r} needs a table with source and unit, e.g. "
            f'{column} = {{ source = "{raw}", unit = "..." }}'
        )
    if not isinstance(raw, Mapping):
        raise ChannelMapError(f"{where}: column {column!r} must be a table, got {raw!r}")
    unknown = sorted(set(raw) - _ENTRY_KEYS)
    if unknown:
        raise ChannelMapError(
            f"{where}: column {column!r} has unknown key(s) {', '.join(unknown)} "
            f"(allowed: {', '.join(sorted(_ENTRY_KEYS))})"
        )
    here = f"{where}: column {column!r}"
    inputs, expr = _inputs(here, raw)
    source = next(iter(inputs.values()))
    unit = raw.get("unit")
    if unit is not None:
        if not isinstance(unit, str):
            raise ChannelMapError(f"{here}: unit must be a string, got {unit!r}")
        _check_dimension(here, column, unit, source)
    target_dim = units.dimension_of(unit_of(column) or "-")
    steering_ratio = raw.get("steering_ratio")
    wheel_radius = raw.get("wheel_radius")
    if steering_ratio is not None:
        if target_dim != "angle":
            raise ChannelMapError(f"{here}: steering_ratio applies to steer angles only")
        steering_ratio = _positive(here, "steering_ratio", steering_ratio)
    if wheel_radius is not None:
        wheel_radius = _positive(here, "wheel_radius", wheel_radius)
    sign = raw.get("sign", 1)
    if isinstance(sign, bool) or sign not in (1, -1):
        raise ChannelMapError(f"{here}: sign must be 1 or -1, got {sign!r}")
    scale = _number(here, "scale", raw.get("scale", 1.0))
    if scale == 0:
        raise ChannelMapError(f"{here}: scale must not be 0")
    offset = _number(here, "offset", raw.get("offset", 0.0))
    max_age = raw.get("max_age")
    if max_age is not None:
        max_age = _positive(here, "max_age", max_age)
    group = raw.get("group")
    if group is not None and (isinstance(group, bool) or not isinstance(group, int | str)):
        raise ChannelMapError(f"{here}: group must be a group index or name, got {group!r}")
    shared = raw.get("shared", False)
    if not isinstance(shared, bool):
        raise ChannelMapError(f"{here}: shared must be true or false")
    axes = axes_name(raw["axes"], here) if "axes" in raw else map_axes
    axes_sign = AXES[axes].get(column, 1) if axes is not None else 1
    return ChannelSpec(
        column=column,
        source=source,
        unit=unit,
        scale=scale,
        offset=offset,
        sign=int(sign),
        steering_ratio=steering_ratio,
        wheel_radius=wheel_radius,
        group=group,
        max_age=max_age,
        shared=shared,
        comment=str(raw.get("comment", "")),
        inputs=inputs,
        expression=expr,
        invalid=_per_input(here, "invalid", raw["invalid"], inputs, False)
        if "invalid" in raw
        else {},
        invalid_raw=_per_input(here, "invalid_raw", raw["invalid_raw"], inputs, True)
        if "invalid_raw" in raw
        else {},
        quality=_quality(here, raw["quality"]) if "quality" in raw else (),
        axes=axes,
        axes_sign=axes_sign,
        form=_form(raw),
        sign_negative=float(raw.get("sign_negative", 1)),
    )


def _form(raw: Mapping[str, Any]) -> str:
    for key, form in (
        ("sign_source", "sign"),
        ("fine_source", "fine"),
        ("expression", "expression"),
    ):
        if key in raw:
            return form
    return "plain"


_HEADER = re.compile(r"^\s*\[\s*([^\[\]]+?)\s*\]\s*(#.*)?$")
_KEY = re.compile(r"^\s*(\"[^\"]+\"|'[^']+'|[A-Za-z0-9_\-]+)\s*=")


def _duplicates(text: str) -> list[str]:
    """Contract columns that a map's ``[channels]`` table gives twice (before TOML parsing,
    so the error can name them instead of only a line number)."""
    seen: set[str] = set()
    dups: list[str] = []
    section = ""
    for line in text.splitlines():
        m = _HEADER.match(line)
        if m:
            section = m.group(1).replace(" ", "")
            if section.startswith("channels."):
                col = section.split(".", 1)[1].strip("\"'")
                if col in seen:
                    dups.append(col)
                seen.add(col)
            continue
        if section == "channels":
            k = _KEY.match(line)
            if k:
                col = k.group(1).strip("\"'")
                if col in seen:
                    dups.append(col)
                seen.add(col)
    return dups


def parse_channel_map(
    data: Mapping[str, Any], *, where: str = "<mapping>", require_sensors: bool = True
) -> ChannelMap:
    """Build a :class:`ChannelMap` from a parsed mapping (the TOML file's content).

    Parameters
    ----------
    data : mapping
        With a ``channels`` table and an optional ``map`` table.
    where : str, optional
        Name used in error messages.
    require_sensors : bool, optional
        Require every required sensor column (``ax`` ... ``omega_rr``) to be mapped.

    Returns
    -------
    ChannelMap
    """
    unknown_top = sorted(set(data) - {"map", "channels"})
    if unknown_top:
        raise ChannelMapError(
            f"{where}: unknown table(s) {', '.join(unknown_top)} (expected [map] and [channels])"
        )
    channels = data.get("channels")
    if not isinstance(channels, Mapping) or not channels:
        raise ChannelMapError(f"{where}: needs a non-empty [channels] table")
    header = data.get("map", {})
    if not isinstance(header, Mapping):
        raise ChannelMapError(f"{where}: [map] must be a table")
    unknown = sorted(set(header) - _MAP_KEYS)
    if unknown:
        raise ChannelMapError(
            f"{where}: [map] has unknown key(s) {', '.join(unknown)} "
            f"(allowed: {', '.join(sorted(_MAP_KEYS))})"
        )
    map_axes = axes_name(header["axes"], f"{where}: [map]") if "axes" in header else None
    entries: dict[str, ChannelSpec] = {}
    for column, raw in channels.items():
        if column == "t":
            raise ChannelMapError(
                f"{where}: column 't' cannot be mapped: time comes from the log's time stamps"
            )
        if column not in MAPPABLE_COLUMNS:
            raise ChannelMapError(
                f"{where}: unknown contract column {column!r} (mappable: "
                f"{', '.join(MAPPABLE_COLUMNS[:15])}, ... and truth columns)"
            )
        entries[column] = _parse_entry(where, column, raw, map_axes)
    by_source: dict[str, list[str]] = {}
    for spec in entries.values():
        by_source.setdefault(spec.source, []).append(spec.column)
    for source, cols in by_source.items():
        if len(cols) > 1 and not all(entries[c].shared for c in cols):
            raise ChannelMapError(
                f"{where}: duplicated mapping: source {source!r} feeds columns "
                f"{', '.join(cols)}; if that is intended (e.g. one steering-wheel angle for "
                "both front wheels) set shared = true on each"
            )
    if require_sensors:
        missing = [c for c in REQUIRED_COLUMNS if c not in entries]
        if missing:
            raise ChannelMapError(
                f"{where}: required sensor column(s) not mapped: {', '.join(missing)}"
            )
    wheel_radius = header.get("wheel_radius")
    if wheel_radius is not None:
        wheel_radius = _positive(f"{where}: [map]", "wheel_radius", wheel_radius)
    max_age = header.get("max_age")
    if max_age is not None:
        max_age = _positive(f"{where}: [map]", "max_age", max_age)
    raster = header.get("raster")
    if raster is not None:
        raster = _positive(f"{where}: [map]", "raster", raster)
    resample = header.get("resample")
    if resample is not None and resample not in ("hold", "linear"):
        raise ChannelMapError(f"{where}: [map] resample must be 'hold' or 'linear'")
    return ChannelMap(
        entries={c: entries[c] for c in MAPPABLE_COLUMNS if c in entries},
        name=str(header.get("name", Path(where).stem)),
        description=str(header.get("description", "")),
        wheel_radius=wheel_radius,
        max_age=max_age,
        raster=raster,
        resample=resample,
        axes=map_axes or "ISO 8855",
        path=where,
    )


def load_channel_map(path: str | Path, *, require_sensors: bool = True) -> ChannelMap:
    """Read a channel map from a TOML file.

    Parameters
    ----------
    path : str or Path
        The TOML file, or the name of a map shipped in ``tireforce/io/data`` (e.g.
        ``"paper-car"``).
    require_sensors : bool, optional
        Require all required sensor columns to be mapped (default).

    Returns
    -------
    ChannelMap

    Raises
    ------
    ChannelMapError
        For any problem, naming the column, key or unit.
    """
    p = Path(path)
    if not p.is_file():
        shipped = resources.files("tireforce.io") / "data" / f"{path}.toml"
        if not str(path).endswith(".toml") and shipped.is_file():
            p = Path(str(shipped))
        else:
            raise ChannelMapError(f"{path}: channel map not found")
    text = p.read_text(encoding="utf-8")
    dups = _duplicates(text)
    if dups:
        raise ChannelMapError(f"{p}: duplicated mapping for column(s) {', '.join(dups)}")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ChannelMapError(f"{p}: not valid TOML ({exc})") from None
    return parse_channel_map(data, where=str(p), require_sensors=require_sensors)


def as_channel_map(channels, *, require_sensors: bool = True) -> ChannelMap:
    """Accept a :class:`ChannelMap`, a path to a TOML file or a mapping."""
    if isinstance(channels, ChannelMap):
        return channels
    if isinstance(channels, Mapping):
        return parse_channel_map(channels, require_sensors=require_sensors)
    return load_channel_map(channels, require_sensors=require_sensors)


__all__ = [
    "MAPPABLE_COLUMNS",
    "REQUIRED_COLUMNS",
    "ChannelMap",
    "ChannelMapError",
    "ChannelSpec",
    "AXES",
    "as_channel_map",
    "axes_name",
    "load_channel_map",
    "parse_channel_map",
]
