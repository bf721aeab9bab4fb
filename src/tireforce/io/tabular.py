"""Parquet and CSV datasets of the data contract.

NaN policy
----------
* ``t`` must be finite and strictly increasing; anything else is an error.
* Required sensor columns must exist and must not be entirely NaN. Isolated NaN values
  in sensor columns are allowed: they stand for dropped samples (CAN frames lost), are
  counted in the metadata (``nan_counts``) and are bridged and flagged by the estimator.
* Truth columns may hold NaN (e.g. a force hub that was not recording); evaluation skips
  those rows for that channel only.
* Non-numeric sensor data is an error naming the column.

Units travel in the Parquet schema: each field has ``{"unit": ...}`` metadata and the
schema carries a JSON ``tireforce`` entry (package version and any run metadata). A
Parquet file whose field unit differs from the contract's SI unit is rejected.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tireforce import __version__
from tireforce.contract import (
    ESTIMATOR_INPUTS,
    SENSOR_COLUMNS,
    TRUTH_COLUMNS,
    WHEELS,
    unit_of,
)
from tireforce.errors import DataContractError, OutputExistsError

if TYPE_CHECKING:  # pandas is imported where a table is read whole (not by `estimate`)
    import pandas as pd

#: A table: a DataFrame, or a mapping of column name -> 1-D array (all of one length), as
#: the streaming reader (:mod:`tireforce.io.stream`) gives it without pandas.
Table = Any

SCHEMA_KEY = b"tireforce"
SUFFIXES = {".parquet": "parquet", ".pq": "parquet", ".csv": "csv"}
#: Rows per Parquet row group written (streaming readers hold one row group at a time).
ROW_GROUP_ROWS = 1 << 16


def _format_of(path: Path) -> str:
    fmt = SUFFIXES.get(path.suffix.lower())
    if fmt is None:
        raise DataContractError(
            f"{path}: unsupported file type {path.suffix!r} (use .parquet or .csv; "
            "MDF4 and CAN logs go through `tireforce convert` or --channels)"
        )
    return fmt


def read_dataset(
    path: str | Path,
    *,
    require_truth: bool = False,
    vehicle=None,
    check_units: bool = True,
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Read a contract dataset from Parquet or CSV and validate it.

    Parameters
    ----------
    path : str or Path
        ``.parquet`` or ``.csv`` file.
    require_truth : bool, optional
        Also require the ground-truth force and ``mu`` columns (for training/evaluation).
    vehicle : VehicleParams, optional
        Used by the plausibility checks that compare channels with each other.
    check_units : bool, optional
        Run :func:`check_plausibility` (unit-mistake detection). Default ``True``.

    Returns
    -------
    data : DataFrame
        The dataset, columns as in the file.
    metadata : dict
        ``source``, ``format``, ``units`` (per column), ``nan_counts`` and any metadata
        stored under the ``tireforce`` key of the Parquet schema.
    """
    path = Path(path)
    if not path.is_file():
        raise DataContractError(f"{path}: no such file")
    fmt = _format_of(path)
    meta: dict[str, Any] = {"source": str(path), "format": fmt, "units": {}}
    if fmt == "parquet":
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(path)
        except Exception as exc:  # pyarrow raises several types for corrupt files
            raise DataContractError(f"{path}: not a readable Parquet file ({exc})") from None
        meta.update(schema_metadata(table.schema))
        df = table.to_pandas()
    else:
        import pandas as pd

        try:
            df = pd.read_csv(path, comment="#")
        except Exception as exc:
            raise DataContractError(f"{path}: not a readable CSV file ({exc})") from None
    if check_units:
        check_stored_units(meta["units"], source=str(path))
    meta["nan_counts"] = validate_dataset(df, require_truth=require_truth, source=str(path))
    if check_units:
        check_plausibility(df, vehicle=vehicle, source=str(path))
    return df, meta


def schema_metadata(schema) -> dict[str, Any]:
    """Per-field units (``units``) and the JSON ``tireforce`` entry of a Parquet schema."""
    meta: dict[str, Any] = {"units": {}}
    for f in schema:
        if f.metadata and b"unit" in f.metadata:
            meta["units"][f.name] = f.metadata[b"unit"].decode()
    if schema.metadata and SCHEMA_KEY in schema.metadata:
        try:
            meta.update(json.loads(schema.metadata[SCHEMA_KEY]))
        except json.JSONDecodeError:
            pass
    return meta


def check_stored_units(units: Mapping[str, str], *, source: str = "dataset") -> None:
    """A Parquet field stored in another unit than the contract's is an error."""
    for col, unit in units.items():
        expected = unit_of(col)
        if expected is not None and unit != expected:
            raise DataContractError(
                f"{source}: column {col!r} is stored in {unit!r}, the contract needs "
                f"{expected!r}; convert it on input"
            )


def n_rows(df: Table) -> int:
    """Rows of a table (a DataFrame, or a mapping of column arrays: the first's length)."""
    if isinstance(df, Mapping):
        return len(next(iter(df.values()))) if df else 0
    return len(df)


def column_floats(x) -> np.ndarray:
    """A numeric column (Series or array) as a float array (missing values NaN)."""
    return x.to_numpy(dtype=float) if hasattr(x, "to_numpy") else np.asarray(x, dtype=float)


def not_numeric(col: str, dtype, *, source: str = "dataset") -> DataContractError:
    """The error of a sensor or truth column that is not numeric."""
    return DataContractError(f"{source}: column {col!r} must be numeric, has dtype {dtype}")


def check_numeric(x, col: str, *, source: str = "dataset") -> None:
    """A sensor or truth column must be numeric, not boolean (the dtype kinds of
    ``pandas.api.types.is_numeric_dtype`` less bool: int, unsigned, float, complex).

    Raises
    ------
    DataContractError
        Naming the column and its dtype.
    """
    if x.dtype.kind not in "iufc":
        raise not_numeric(col, x.dtype, source=source)


def check_columns(names, *, require_truth: bool = False, source: str = "dataset") -> None:
    """The contract's required sensor columns (and truth columns) must be among ``names``.

    Raises
    ------
    DataContractError
        Naming the missing columns.
    """
    missing = [c for c in SENSOR_COLUMNS if c not in names]
    if missing:
        raise DataContractError(f"{source}: missing required sensor column(s) {', '.join(missing)}")
    if require_truth:
        missing = [c for c in TRUTH_COLUMNS if c not in names]
        if missing:
            raise DataContractError(
                f"{source}: missing ground-truth column(s) {', '.join(missing)} "
                "(needed to train or evaluate)"
            )


def validate_dataset(
    df: Table, *, require_truth: bool = False, source: str = "dataset"
) -> dict[str, int]:
    """Check columns, dtypes and time stamps against the contract.

    Parameters
    ----------
    df : DataFrame or mapping of column arrays
        The dataset.
    require_truth : bool, optional
        Also require the truth columns ``fx_*``, ``fy_*``, ``fz_*`` and ``mu``.
    source : str, optional
        Name used in error messages.

    Returns
    -------
    dict
        Number of NaN values per sensor/truth column that has any.

    Raises
    ------
    DataContractError
        Naming the column and the problem.
    """
    check_columns(df, require_truth=require_truth, source=source)
    n = n_rows(df)
    if n < 2:
        raise DataContractError(f"{source}: needs at least 2 samples, has {n}")
    checked = [c for c in ESTIMATOR_INPUTS if c in df] + [c for c in TRUTH_COLUMNS if c in df]
    nan_counts: dict[str, int] = {}
    for col in checked:
        check_numeric(df[col], col, source=source)
        values = column_floats(df[col])
        n_nan = int(np.count_nonzero(~np.isfinite(values)))
        if n_nan:
            nan_counts[col] = n_nan
        if col in SENSOR_COLUMNS and n_nan == len(values):
            raise DataContractError(f"{source}: sensor column {col!r} has no finite value")
    check_time_stamps(column_floats(df["t"]), source=source)
    return nan_counts


def check_time_stamps(
    t: np.ndarray, *, source: str = "dataset", row_offset: int = 0, t_before: float = math.nan
) -> None:
    """Time stamps must be finite and strictly increasing.

    Parameters
    ----------
    t : ndarray
        Time stamps [s] (a whole file, or one chunk of it).
    source : str, optional
        Name used in error messages.
    row_offset : int, optional
        Row number of ``t[0]`` in the file (for chunks).
    t_before : float, optional
        The last time stamp of the previous chunk [s].

    Raises
    ------
    DataContractError
        Naming the row and both time stamps.
    """
    if not np.all(np.isfinite(t)):
        raise DataContractError(f"{source}: column 't' has NaN or infinite time stamps")
    tt = np.concatenate([[t_before], t]) if math.isfinite(t_before) else t
    shift = row_offset - (1 if math.isfinite(t_before) else 0)
    dt = np.diff(tt)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0)) + 1
        raise DataContractError(
            f"{source}: time stamps must strictly increase; row {k + shift} has "
            f"t={float(tt[k])!r} after t={float(tt[k - 1])!r}"
        )


def _robust_max(x: np.ndarray) -> float:
    x = np.abs(x[np.isfinite(x)])
    return float(np.percentile(x, 99.5)) if x.size else 0.0


def _slope(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares slope of y on x through the origin and the std of x."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    sx = float(np.std(x)) if x.size else 0.0
    if x.size < 50 or sx == 0:
        return float("nan"), sx
    return float(np.dot(x, y) / np.dot(x, x)), sx


def _unit_evidence(x, y, use, *, sx_min, first, other, rho_min=0.5, n_min=50):
    """Where a file's start first shows each of two units, from the slope of y on x.

    Over the growing prefix of the rows ``use`` (least squares through the origin, as
    :func:`_slope`), the first row at which the slope lies in ``first`` (the contract's
    unit) and the first at which it lies in ``other`` (the unit mistake), each with the
    prefix's std of x above ``sx_min``, correlation above ``rho_min`` and at least
    ``n_min`` rows. A prefix holds only the rows before a mid-file change as long as the
    change has not come, so a file that shows its contract unit first and the other one
    later switched units mid-file.

    Returns
    -------
    first_row, other_row : float
        Row indices (inf where never shown).
    k_other : float
        The slope where the other unit was first shown (nan if never).
    """
    m = use & np.isfinite(x) & np.isfinite(y)
    rows = np.flatnonzero(m)
    if rows.size < n_min:
        return math.inf, math.inf, math.nan
    xx, yy = x[rows], y[rows]
    n = np.arange(1, rows.size + 1, dtype=float)
    sxx, syy, sxy = np.cumsum(xx * xx), np.cumsum(yy * yy), np.cumsum(xx * yy)
    mx, my = np.cumsum(xx) / n, np.cumsum(yy) / n
    var_x = np.maximum(sxx / n - mx * mx, 0.0)
    var_y = np.maximum(syy / n - my * my, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = sxy / sxx
        rho = (sxy / n - mx * my) / np.sqrt(var_x * var_y)
    shown = (n >= n_min) & (np.sqrt(var_x) > sx_min) & (rho > rho_min)

    def at(band):
        hit = np.flatnonzero(shown & (k > band[0]) & (k < band[1]))
        return (float(rows[hit[0]]), float(k[hit[0]])) if hit.size else (math.inf, math.nan)

    first_row, _ = at(first)
    other_row, k_other = at(other)
    return first_row, other_row, k_other


def check_plausibility(df: Table, *, vehicle=None, source: str = "dataset") -> None:
    """Catch unit mistakes (km/h as m/s, degrees as radians, g as m/s^2, rpm as rad/s).

    Two kinds of checks run: magnitude limits that no passenger car reaches in SI, and
    consistency between channels that measure the same motion (a_y = u r in cornering,
    the gyro yaw rate against the rear wheel-speed difference, Eq. 10).

    Parameters
    ----------
    df : DataFrame or mapping of column arrays
        A dataset with the contract's sensor columns.
    vehicle : VehicleParams, optional
        For the wheel-radius and track used by the consistency checks; Table 4 by default.
    source : str, optional
        Name used in error messages.

    Raises
    ------
    DataContractError
        Naming the column and the likely cause.
    """
    from tireforce.params import load_vehicle
    from tireforce.physics.kinematics import yaw_rate_from_wheels
    from tireforce.physics.steady_state import steady_state_yaw_rate, understeer_gradient

    vehicle = vehicle if vehicle is not None else load_vehicle()
    col = {c: column_floats(df[c]) for c in ESTIMATOR_INPUTS if c in df}

    def fail(c: str, msg: str) -> None:
        raise DataContractError(f"{source}: column {c!r} {msg}")

    for w in WHEELS:
        c = f"omega_{w}"
        speed = _robust_max(col[c]) * vehicle.wheel_radius
        if speed > 120.0:
            fail(
                c,
                f"implies {speed:.0f} m/s at the wheel: looks like rpm or deg/s, the contract "
                "needs rad/s",
            )
    if "u" in col and _robust_max(col["u"]) > 100.0:
        fail(
            "u", f"reaches {_robust_max(col['u']):.0f} m/s: looks like km/h, the contract needs m/s"
        )
    # degrees, judged from the file's start: the gyro yaw rate against the steady-state yaw
    # rate of the steer angle, r = u delta / (l + K_us u^2), slope ~1 in rad and ~1/57 in
    # degrees (only where the two are correlated: not in a split-mu stop), and angles above
    # 1.2 rad. A file whose steer angles turn the car as rad first and read degrees later
    # switched unit mid-file: not refused, the input guard flags those rows per sample
    # (tireforce.sensors.detectors, unit_change) and converts them.
    u_ws = vehicle.wheel_radius * (col["omega_rl"] + col["omega_rr"]) / 2
    delta = (col["delta_fl"] + col["delta_fr"]) / 2
    r_kin = steady_state_yaw_rate(u_ws, delta, vehicle.wheelbase, understeer_gradient(vehicle))
    moving = np.isfinite(r_kin) & np.isfinite(col["yaw_rate"]) & (u_ws > 3.0)
    rad_from, deg_from, k_deg = _unit_evidence(
        r_kin, col["yaw_rate"], moving, sx_min=0.01, first=(0.15, 5.0), other=(0.005, 0.05)
    )
    for c in ("delta_fl", "delta_fr"):
        big = np.flatnonzero(np.abs(np.nan_to_num(col[c])) > 1.2)
        if _robust_max(col[c]) > 1.2 and not rad_from < big[0]:
            fail(
                c,
                f"reaches {_robust_max(col[c]):.1f}: road-wheel angles above 1.2 rad are not "
                "plausible; looks like degrees (or a steering-wheel angle), the contract needs "
                "road-wheel rad",
            )
    if deg_from < rad_from:
        fail(
            "delta_fl",
            f"turns the car {1 / k_deg:.0f} times less than the steer angle says (yaw rate "
            "against u delta / (l + K u^2)): looks like degrees, the contract needs "
            "road-wheel rad",
        )
    if _robust_max(col["yaw_rate"]) > 3.0:
        fail(
            "yaw_rate",
            f"reaches {_robust_max(col['yaw_rate']):.1f}: looks like deg/s, the "
            "contract needs rad/s",
        )
    for c in ("ax", "ay"):
        if _robust_max(col[c]) > 25.0:
            fail(c, f"reaches {_robust_max(col[c]):.0f} m/s^2 (over 2.5 g): check the units")
    # consistency: gyro against wheel-speed yaw rate (Eq. 10)
    r_ws = yaw_rate_from_wheels(
        col["omega_rl"], col["omega_rr"], vehicle.wheel_radius, vehicle.track_rear
    )
    k, sx = _slope(r_ws, col["yaw_rate"])
    if sx > 0.05 and np.isfinite(k) and 30.0 < abs(k) < 90.0:
        fail("yaw_rate", f"is {k:.0f} times the wheel-speed yaw rate: looks like deg/s")
    # consistency: a_y against u r (steady cornering)
    u = col.get("u", vehicle.wheel_radius * (col["omega_rl"] + col["omega_rr"]) / 2)
    k, sx = _slope(u * col["yaw_rate"], col["ay"])
    if sx > 1.0 and np.isfinite(k) and 0.06 < k < 0.16:
        fail("ay", f"is {k:.2f} times u*yaw_rate: looks like g, the contract needs m/s^2")


def write_dataset(
    df: pd.DataFrame,
    path: str | Path,
    *,
    force: bool = False,
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Write a dataset or estimate table to Parquet (with units) or CSV.

    Parameters
    ----------
    df : DataFrame
        Data in SI units.
    path : str or Path
        ``.parquet`` or ``.csv``. Parent folders are created.
    force : bool, optional
        Overwrite an existing file. Without it an existing file is an error: nothing
        the user has is overwritten.
    metadata : mapping, optional
        JSON-serialisable run metadata stored in the Parquet schema under ``tireforce``.

    Returns
    -------
    Path
        The path written.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    fmt = _format_of(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path} exists; use --force (force=True) to overwrite it")
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "csv":
        df.to_csv(path, index=False)  # full repr precision: time stamps round-trip exactly
        return path
    table = pa.Table.from_pandas(df, preserve_index=False)
    fields = []
    for f in table.schema:
        unit = unit_of(f.name)
        fields.append(f.with_metadata({"unit": unit}) if unit is not None else f)
    info = {"tireforce_version": __version__, **dict(metadata or {})}
    schema = pa.schema(fields, metadata={SCHEMA_KEY: json.dumps(info, default=str).encode()})
    tmp = path.with_name(path.name + ".partial")
    # row groups of ROW_GROUP_ROWS: a reader can stream the file (tireforce.io.stream)
    pq.write_table(table.cast(schema), tmp, compression="zstd", row_group_size=ROW_GROUP_ROWS)
    tmp.replace(path)
    return path
