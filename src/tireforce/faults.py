"""Fault injection and scoring: the fault matrix of issue 15.

Each fault of :data:`FAULTS` takes a clean contract DataFrame (with truth) and returns an
:class:`Injected`: the faulted frame, the time span in which an input is corrupt, and the
flag latency it is allowed. :func:`score_fault` runs an estimator on the clean and the
faulted frame and measures what a user would see:

* ``outcome``: ``ok``, ``refused: <message>`` (a clear one-line error) or
  ``traceback: <exception>``;
* ``nan_out``: non-finite numbers in the estimate;
* ``latency``: seconds from the fault's onset to the first row that is flagged (``valid``
  false or a flag bit the clean run lacks in that row);
* ``valid_while_corrupt``: rows with ``valid`` true while an input is corrupt;
* ``recovery``: worst-wheel NRMS of Fx, Fy, Fz (RMSE over max |truth| of the run) over the
  ``recovery_window`` seconds after the fault ends, faulted over clean; for a fault that
  lasts to the end of the file, the window after the allowed latency (a *degraded*
  ratio).

This module is for tests and reports only: the estimator never imports it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from tireforce.contract import FORCE_COLUMNS, WHEELS
from tireforce.errors import TireforceError
from tireforce.params.vehicle import GRAVITY
from tireforce.types import FLAG_BITS

#: Flag bits that say "an input was bad" (``valid`` false); kept in step with
#: :attr:`tireforce.types.Estimate.valid`.
RECOVERY_WINDOW = 5.0
NRMS_FLOOR = 0.01  # clean NRMS below 1 % is scored as 1 %


@dataclass
class Injected:
    """A faulted recording.

    Attributes
    ----------
    data : DataFrame
        The faulted contract frame (truth columns kept where they still hold).
    onset, end : float
        Time span in which an input is corrupt [s] (``end`` = inf: to the end of the file).
    latency : float
        Flag latency allowed [s].
    score_truth : bool
        Whether the truth columns still describe the faulted frame (recovery is scored).
    """

    data: pd.DataFrame
    onset: float
    end: float
    latency: float = 0.1
    score_truth: bool = True


@dataclass(frozen=True)
class Fault:
    """One row of the fault matrix: a name, what it does and its injector."""

    name: str
    description: str
    inject: Callable[[pd.DataFrame, np.random.Generator], Injected]
    detected_by: str = "guard"  # "guard" (flags), "file" (a refusal when read), "estimator"


def _onset(df: pd.DataFrame, share: float = 0.4) -> float:
    t = df["t"].to_numpy()
    return float(t[0] + share * (t[-1] - t[0]))


def _span(df, t0, duration):
    t = df["t"].to_numpy()
    return (t >= t0) & (t < t0 + duration)


def _noise_std(x: np.ndarray) -> float:
    """Sensor noise from the first differences (white noise: std(diff) = sqrt(2) sigma)."""
    d = np.diff(x[np.isfinite(x)])
    return float(np.median(np.abs(d - np.median(d))) * 1.4826 / math.sqrt(2.0))


def nan_burst(df, rng):
    out = df.copy()
    t0 = _onset(df)
    out.loc[_span(df, t0, 0.5), ["omega_fl", "omega_fr", "omega_rl", "omega_rr"]] = np.nan
    out.loc[_span(df, t0, 2.0), "ay"] = np.nan
    return Injected(out, t0, t0 + 2.0)


def stuck_yaw_rate(df, rng):
    out = df.copy()
    t0 = _onset(df)
    m = _span(df, t0, 3.0)
    out.loc[m, "yaw_rate"] = float(df.loc[m, "yaw_rate"].iloc[0])
    return Injected(out, t0, t0 + 3.0, latency=0.2)


def spikes(df, rng):
    """20 samples of 10 sigma spikes in a_x and the yaw rate, spread over 2 s."""
    out = df.copy()
    t0 = _onset(df)
    idx = np.flatnonzero(_span(df, t0, 2.0))
    pick = np.sort(rng.choice(idx, size=min(20, idx.size), replace=False))
    for c in ("ax", "yaw_rate"):
        sigma = max(_noise_std(df[c].to_numpy()), 0.05 if c == "ax" else 0.005)
        sign = rng.choice([-1.0, 1.0], size=pick.size)
        out.loc[pick, c] = df.loc[pick, c].to_numpy() + 10.0 * sigma * sign
    t = df["t"].to_numpy()
    return Injected(out, float(t[pick[0]]), float(t[pick[-1]]) + 1e-9)


def wheel_zero(df, rng):
    out = df.copy()
    t0 = _onset(df)
    out.loc[_span(df, t0, 1.0), "omega_fl"] = 0.0
    return Injected(out, t0, t0 + 1.0)


def time_jump(df, rng):
    """The clock jumps 5 s forward (the data itself is continuous)."""
    out = df.copy()
    t0 = _onset(df)
    after = df["t"] >= t0
    out.loc[after, "t"] = df.loc[after, "t"] + 5.0
    return Injected(out, t0 + 5.0, t0 + 5.0)


def time_gap(df, rng):
    """5 s of data are missing."""
    t0 = _onset(df)
    out = df[~_span(df, t0, 5.0)].reset_index(drop=True)
    return Injected(out, t0 + 5.0, t0 + 5.0)


def ay_in_g(df, rng):
    out = df.copy()
    t0 = _onset(df)
    after = df["t"] >= t0
    out.loc[after, "ay"] = df.loc[after, "ay"] / GRAVITY
    # a unit change, not a bias step: issue 15's 0.1 s
    return Injected(out, t0, math.inf, latency=0.1)


def ax_bias(df, rng):
    out = df.copy()
    t0 = _onset(df)
    after = df["t"] >= t0
    out.loc[after, "ax"] = df.loc[after, "ax"] + 0.5
    return Injected(out, t0, math.inf, latency=1.0)


def steer_degrees_mid(df, rng):
    out = df.copy()
    t0 = _onset(df)
    after = df["t"] >= t0
    for c in ("delta_fl", "delta_fr"):
        out.loc[after, c] = np.degrees(df.loc[after, c])
    return Injected(out, t0, math.inf)


def _static_rows(df, duration, rng):
    """``duration`` seconds at rest before the drive, with the sensors' noise."""
    from tireforce.params import load_vehicle

    veh = load_vehicle()
    t = df["t"].to_numpy()
    dt = float(np.median(np.diff(t)))
    n = int(round(duration / dt))
    rest = pd.DataFrame({c: np.zeros(n) for c in df.columns})
    rest["t"] = t[0] + dt * np.arange(n)
    for c in ("ax", "ay", "yaw_rate"):
        rest[c] = rng.normal(0.0, _noise_std(df[c].to_numpy()), n)
    for c in ("delta_fl", "delta_fr"):
        rest[c] = float(df[c].iloc[0])
    # static loads by hand: m g b / (2 l) on each front tire, m g a / (2 l) on each rear
    l = veh.a + veh.b
    for k, w in enumerate(WHEELS):
        rest[f"fz_{w}"] = veh.mass * GRAVITY * (veh.b if k < 2 else veh.a) / (2 * l)
    if "mu" in df.columns:
        rest["mu"] = float(df["mu"].iloc[0])
    for c in df.columns:
        if not pd.api.types.is_numeric_dtype(df[c]):
            rest[c] = df[c].iloc[0]
    drive = df.copy()
    drive["t"] = df["t"] + n * dt
    return pd.concat([rest, drive], ignore_index=True), float(t[0] + n * dt)


def standstill(df, rng):
    out, t_drive = _static_rows(df, 5.0, rng)
    # not a fault: the rows at rest must carry the standstill flag
    return Injected(out, float(out["t"].iloc[0]), float(out["t"].iloc[0]) + 1e-9)


def reversing(df, rng):
    """3 s of reversing at 2.5 m/s: the drive's motion mirrored and slowed.

    u, the wheel speeds and the yaw rate are negated and scaled to a mean of -2.5 m/s
    (a_x with them); steer and a_y (= u r, both negated) keep their sign. Signed wheel
    speed sensors, as the contract's ``omega`` (rad/s, ISO 8855) are.
    """
    out = df.copy()
    t0 = _onset(df)
    m = _span(df, t0, 3.0)
    from tireforce.params import load_vehicle

    u = df.loc[m, ["omega_rl", "omega_rr"]].to_numpy().mean() * load_vehicle().wheel_radius
    scale = 2.5 / max(abs(u), 2.5)
    cols = ["ax", "yaw_rate", *(f"omega_{w}" for w in WHEELS)]
    if "u" in out.columns:
        cols.append("u")
    out.loc[m, cols] = -scale * df.loc[m, cols].to_numpy()
    out.loc[m, "ay"] = scale * scale * df.loc[m, "ay"].to_numpy()
    return Injected(out, t0, t0 + 3.0, score_truth=False)


def no_u(df, rng):
    return Injected(df.drop(columns=["u"], errors="ignore"), 0.0, 0.0, latency=math.inf)


def no_torque(df, rng):
    cols = [f"torque_{w}" for w in WHEELS]
    return Injected(df.drop(columns=cols, errors="ignore"), 0.0, 0.0, latency=math.inf)


def rate_50hz(df, rng):
    return Injected(df.iloc[::2].reset_index(drop=True), 0.0, 0.0, latency=math.inf)


def rate_200hz(df, rng):
    """Linear interpolation to 200 Hz (the sensors' noise is interpolated too)."""
    t = df["t"].to_numpy()
    tt = np.arange(t[0], t[-1], float(np.median(np.diff(t))) / 2)
    cols = {
        c: np.interp(tt, t, df[c].to_numpy(float))
        for c in df.columns
        if c != "t" and pd.api.types.is_numeric_dtype(df[c])
    }
    out = pd.DataFrame({"t": tt, **cols})
    return Injected(out, 0.0, 0.0, latency=math.inf)


# --- file-level faults: a clear refusal when the file is read -------------------------
def duplicate_stamp(df, rng):
    out = df.copy()
    k = int(np.searchsorted(df["t"].to_numpy(), _onset(df)))
    out.loc[k, "t"] = out.loc[k - 1, "t"]
    return Injected(out, 0.0, 0.0)


def steer_degrees(df, rng):
    out = df.copy()
    for c in ("delta_fl", "delta_fr"):
        out[c] = np.degrees(df[c])
    return Injected(out, 0.0, 0.0)


def wheel_rpm(df, rng):
    out = df.copy()
    for w in WHEELS:
        out[f"omega_{w}"] = df[f"omega_{w}"] * 60.0 / (2 * np.pi)
    return Injected(out, 0.0, 0.0)


FAULTS: dict[str, Fault] = {
    f.name: f
    for f in (
        Fault("nan_burst", "wheel speeds NaN 0.5 s, a_y NaN 2 s", nan_burst),
        Fault("stuck", "yaw rate stuck for 3 s", stuck_yaw_rate),
        Fault("spikes", "20 samples of 10 sigma spikes in a_x and yaw rate", spikes),
        Fault("wheel_zero", "one wheel speed reads 0 for 1 s", wheel_zero),
        Fault("time_jump", "t jumps 5 s forward", time_jump),
        Fault("time_gap", "5 s of samples missing", time_gap),
        Fault("duplicate_stamp", "a duplicated time stamp", duplicate_stamp, "file"),
        Fault("steer_degrees", "steer angles in degrees (whole file)", steer_degrees, "file"),
        Fault("steer_degrees_mid", "steer angles in degrees from 40 % on", steer_degrees_mid),
        Fault("ay_in_g", "a_y in g from 40 % on", ay_in_g),
        Fault("ax_bias", "a_x bias +0.5 m/s^2 from 40 % on", ax_bias),
        Fault("standstill", "5 s at rest before the drive", standstill),
        Fault("reversing", "3 s reversing (motion mirrored)", reversing),
        Fault("no_u", "no GPS speed u", no_u, "estimator"),
        Fault("no_torque", "no hub torques", no_torque, "estimator"),
        Fault("rate_50hz", "50 Hz input", rate_50hz, "estimator"),
        Fault("rate_200hz", "200 Hz input", rate_200hz, "estimator"),
        Fault("wheel_rpm", "wheel speeds in rpm", wheel_rpm, "file"),
    )
}


# ------------------------------------------------------------------------- scoring
def _nrms(est: pd.DataFrame, truth: pd.DataFrame, rows: np.ndarray, scale: dict) -> dict:
    out = {}
    for d in ("fx", "fy", "fz"):
        for c in FORCE_COLUMNS[d]:
            e = est[c].to_numpy()[rows] - truth[c].to_numpy()[rows]
            e = e[np.isfinite(e)]
            out[c] = float(np.sqrt(np.mean(e * e)) / scale[c]) if e.size else math.nan
    return out


@dataclass
class FaultScore:
    """What one fault did to the estimate (see the module docstring)."""

    fault: str
    outcome: str
    nan_out: int = 0
    latency: float = math.nan
    latency_allowed: float = math.nan
    valid_while_corrupt: int = 0
    corrupt_rows: int = 0
    recovery: float = math.nan
    extra: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """The goals of issue 15 for this fault."""
        if self.outcome.startswith("traceback") or self.nan_out:
            return False
        if self.outcome.startswith("refused"):
            return self.extra.get("refusal_expected", False)
        if self.corrupt_rows and not self.latency <= self.latency_allowed + 1e-9:
            return False
        if self.valid_while_corrupt:
            return False
        return not (self.recovery > 1.5)

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["passed"] = self.passed
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()
        }


def _is_refusal(exc: Exception) -> bool:
    return isinstance(exc, TireforceError)


def score_fault(
    predict,
    clean: pd.DataFrame,
    fault: Fault,
    *,
    seed: int = 0,
    clean_estimate: pd.DataFrame | None = None,
) -> FaultScore:
    """Inject ``fault`` into ``clean`` and score ``predict`` (a DataFrame -> estimate frame).

    File-level faults (``fault.detected_by == "file"``) go through
    :func:`tireforce.io.tabular.validate_dataset` and :func:`check_plausibility` first,
    as ``tireforce estimate`` does; a clear refusal is their pass.
    """
    from tireforce.io.tabular import check_plausibility, validate_dataset

    rng = np.random.default_rng(seed)
    inj = fault.inject(clean, rng)
    df = inj.data
    expected_refusal = fault.detected_by == "file"
    try:
        validate_dataset(df, source="faulted")
        check_plausibility(df, source="faulted")
        est = predict(df)
    except Exception as exc:  # scored, not raised: a traceback is a failed fault
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if _is_refusal(exc):
            return FaultScore(
                fault.name, f"refused: {msg}", extra={"refusal_expected": expected_refusal}
            )
        return FaultScore(fault.name, f"traceback: {type(exc).__name__}: {msg}")
    if expected_refusal:
        score = FaultScore(fault.name, "accepted (a refusal was expected)")
    else:
        score = FaultScore(fault.name, "ok")
    numeric = est.select_dtypes(include=[np.number, bool]).to_numpy(float)
    score.nan_out = int(np.count_nonzero(~np.isfinite(numeric)))
    if clean_estimate is None:
        clean_estimate = predict(clean)
    t = est["t"].to_numpy()
    # the clean run's flags at the same truth row (match on the row's position in the drive)
    ref = clean_estimate.set_index(clean["t"].to_numpy())
    base_t = df["t"].to_numpy()
    if fault.name == "time_jump":
        base_t = np.where(base_t >= inj.onset, base_t - 5.0, base_t)
    if fault.name == "standstill":
        base_t = base_t - (base_t[0] - clean["t"].iloc[0]) - 5.0
    clean_flags = ref["flags"].reindex(base_t, method="nearest", tolerance=1e-6)
    clean_flags = clean_flags.fillna(0).to_numpy(np.int64)
    flags = est["flags"].to_numpy(np.int64)
    valid = est["valid"].to_numpy(bool)
    new = (flags & ~clean_flags) != 0
    flagged = new | ~valid
    score.latency_allowed = inj.latency
    if fault.name == "standstill":
        rest = t < inj.onset + 5.0 - 1e-9
        score.corrupt_rows = int(rest.sum())
        at_rest = (flags & FLAG_BITS["standstill"]) != 0
        first = np.flatnonzero(at_rest & rest)
        score.latency = float(t[first[0]] - t[0]) if first.size else math.inf
        score.extra["rest_rows_flagged"] = float(at_rest[rest].mean())
        score.extra["fz_rest_error_N"] = float(
            np.max(
                np.abs(
                    est.loc[rest, list(FORCE_COLUMNS["fz"])].to_numpy()
                    - df.loc[rest, list(FORCE_COLUMNS["fz"])].to_numpy()
                )
            )
        )
        score.extra["fy_rest_max_N"] = float(
            np.max(np.abs(est.loc[rest, list(FORCE_COLUMNS["fy"])].to_numpy()))
        )
        corrupt = np.zeros(len(t), bool)
        end = inj.onset + 5.0
    else:
        corrupt = (t >= inj.onset) & (t < inj.end)
        if inj.end == inj.onset and inj.onset > t[0]:  # an instant fault: the row after it
            corrupt = np.zeros(len(t), bool)
            corrupt[np.searchsorted(t, inj.onset - 1e-9)] = True
        if fault.name == "spikes":
            corrupt = df["ax"].to_numpy() != clean.set_index("t").reindex(df["t"])["ax"].to_numpy()
        score.corrupt_rows = int(corrupt.sum())
        if score.corrupt_rows:
            if fault.name == "spikes":
                score.latency = 0.0 if flagged[corrupt].all() else math.inf
            else:
                first = np.flatnonzero(flagged & (t >= inj.onset))
                score.latency = float(t[first[0]] - inj.onset) if first.size else math.inf
        # "known corrupt": the rows after the allowed latency
        known = corrupt & (t >= inj.onset + inj.latency)
        if fault.name == "spikes":
            known = corrupt
        score.valid_while_corrupt = int(np.count_nonzero(valid & known))
        end = inj.end if math.isfinite(inj.end) else inj.onset + inj.latency
    if inj.score_truth and all(c in df.columns for c in FORCE_COLUMNS["fx"]):
        scale = {
            c: float(np.max(np.abs(clean[c].to_numpy())))
            for d in ("fx", "fy", "fz")
            for c in FORCE_COLUMNS[d]
        }
        # window edges half a sample early: time stamps shifted by the injection (a
        # standstill prepended, a jump) carry float rounding that must not move a row
        # across the edge in one run and not in the other
        half = 0.5 * float(np.median(np.diff(t))) if len(t) > 1 else 0.0
        win_f = (t >= end - half) & (t < end + RECOVERY_WINDOW - half)
        tc = clean_estimate["t"].to_numpy()
        t_clean_end = end
        if fault.name == "standstill":
            t_clean_end = float(clean["t"].iloc[0])
        if fault.name == "time_jump":
            t_clean_end = end - 5.0
        half_c = 0.5 * float(np.median(np.diff(tc))) if len(tc) > 1 else 0.0
        win_c = (tc >= t_clean_end - half_c) & (tc < t_clean_end + RECOVERY_WINDOW - half_c)
        if fault.name in ("rate_50hz", "rate_200hz", "no_u", "no_torque"):
            win_f = np.ones(len(t), bool)
            win_c = np.ones(len(tc), bool)
        if win_f.sum() > 10 and win_c.sum() > 10:
            nf = _nrms(est, df, win_f, scale)
            nc = _nrms(clean_estimate, clean, win_c, scale)
            ratios = {c: nf[c] / max(nc[c], NRMS_FLOOR) for c in nf}
            worst = max(ratios, key=lambda c: ratios[c])
            score.recovery = float(ratios[worst])
            score.extra["recovery_worst"] = worst
    return score


def fault_table(scores) -> str:
    """The fault matrix as a Markdown table."""

    def f(x, fmt):
        return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else fmt % x

    lines = [
        "| fault | outcome | NaN out | latency s (allowed) | valid while corrupt | recovery | pass |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in scores:
        lat = "never" if s.latency == math.inf else f(s.latency, "%.2f")
        lines.append(
            f"| {s.fault} | {s.outcome[:90]} | {s.nan_out} | {lat} ({f(s.latency_allowed, '%.1f')})"
            f" | {s.valid_while_corrupt}/{s.corrupt_rows} | {f(s.recovery, '%.2f')}x"
            f" | {'yes' if s.passed else 'no'} |"
        )
    return "\n".join(lines)


# --------------------------------------------------- the generalisation check (guard)
#: Bits whose presence makes a row invalid (:attr:`tireforce.types.Estimate.valid`).
INVALID_BITS = (
    FLAG_BITS["missing_input"] | FLAG_BITS["stale_input"] | FLAG_BITS["implausible_input"]
)
#: Detector bits counted as false alarms on a clean run (a genuine standstill, reversing,
#: gap or the first samples' warm-up are not alarms).
ALARM_BITS = (
    FLAG_BITS["stale_input"]
    | FLAG_BITS["wheel_speed_fault"]
    | FLAG_BITS["spike"]
    | FLAG_BITS["bias_step"]
    | FLAG_BITS["unit_change"]
)


@dataclass(frozen=True)
class GuardRun:
    """One clean recording for the guard's generalisation check."""

    name: str
    family: str
    data: pd.DataFrame
    vehicle: object  # the data sheet the estimator is given (VehicleParams)


def guard_runs(split: str, runs_per_family: int = 4, seed: int = 0, *, foreign: bool = True):
    """Clean recordings of several plant families for the guard's generalisation check.

    The four plant families of :data:`tireforce.simulator.plants.FAMILIES` (``split`` of
    their mixes: choose thresholds on ``"validation"``, report on ``"test"``), and for
    ``"test"`` the CommonRoad multi-body runs (:mod:`tireforce.simulator.foreign`), a
    plant that is not ours.
    """
    from tireforce.simulator.plants import FAMILIES, plant_mix

    out = []
    for fam in FAMILIES:
        for r in plant_mix(fam, split, runs_per_family, seed=seed):
            out.append(GuardRun(r.name, fam, r.simulate().data, r.plant.vehicle_file))
    if foreign and split == "test":
        from tireforce.simulator.foreign import FOREIGN_RUNS, simulate_foreign, vehicle_file

        for k, r in enumerate(FOREIGN_RUNS):
            out.append(
                GuardRun(r.name, "commonroad", simulate_foreign(r, seed=seed + k), vehicle_file())
            )
    return out


def guard_flags(df: pd.DataFrame, vehicle=None):
    """The whole input guard (plausibility + detectors) over ``df``: (t, flags, ok, z)."""
    from tireforce.conditioning.conditioner import Conditioner
    from tireforce.sensors.guard import CHANNELS
    from tireforce.sensors.stage import InputGuardStage

    Z, T, present = Conditioner.sensor_arrays(df)
    stage = InputGuardStage(vehicle=vehicle)
    stage.set_present(present)
    n = len(T)
    S = {
        "z": Z.copy(),
        "t_in": np.asarray(T, float).reshape(n, 1),
        "ok": np.zeros((n, len(CHANNELS)), bool),
        "t": np.zeros((n, 1)),
        "dt": np.zeros((n, 1)),
        "flags": np.zeros((n, 1), np.int64),
    }
    stage.run(S)
    return S["t"][:, 0], S["flags"][:, 0], S["ok"], S["z"]


@dataclass
class Variant:
    """One injected fault of the generalisation check.

    ``rows``: the corrupt rows; ``latency``: the flag latency allowed [s]; ``end``: the
    fault's end [s] (inf: to the end of the file); ``channel``: the corrupted channel
    (``CHANNELS`` name); ``samples``: an isolated-sample fault (spikes: every corrupt row
    must be flagged and the channel excluded there).
    """

    kind: str
    magnitude: float
    data: pd.DataFrame
    onset: float
    end: float
    latency: float
    channel: str
    rows: np.ndarray
    samples: bool = False


def _draw_onset(t, rng, lo=0.25, hi=0.75, onset=None):
    """``onset`` if given, else drawn uniformly between the shares lo and hi of the file."""
    if onset is not None:
        return float(onset)
    return float(t[0] + rng.uniform(lo, hi) * (t[-1] - t[0]))


def _v_ay_in_g(df, rng, mag, onset=None):
    t = df["t"].to_numpy()
    t0 = _draw_onset(t, rng, onset=onset)
    out = df.copy()
    rows = t >= t0
    out.loc[rows, "ay"] = df.loc[rows, "ay"] / GRAVITY
    return Variant("ay_in_g", GRAVITY, out, t0, math.inf, 0.1, "ay", rows)


def _v_bias(channel):
    def inject(df, rng, mag, onset=None):
        t = df["t"].to_numpy()
        t0 = _draw_onset(t, rng, onset=onset)
        out = df.copy()
        rows = t >= t0
        out.loc[rows, channel] = df.loc[rows, channel] + mag
        return Variant(f"{channel}_bias", mag, out, t0, math.inf, 1.0, channel, rows)

    return inject


def _v_spikes(channel):
    def inject(df, rng, mag, onset=None):
        """20 samples of ``mag`` noise-sigma spikes of random sign spread over 2 s."""
        t = df["t"].to_numpy()
        t0 = _draw_onset(t, rng, 0.15, 0.8, onset=onset)
        idx = np.flatnonzero((t >= t0) & (t < t0 + 2.0))
        pick = np.sort(rng.choice(idx, size=min(20, idx.size), replace=False))
        floor = {"ax": 0.05, "ay": 0.05, "yaw_rate": 0.005}[channel]
        sigma = max(_noise_std(df[channel].to_numpy()), floor)
        out = df.copy()
        out.loc[pick, channel] = df.loc[pick, channel].to_numpy() + mag * sigma * rng.choice(
            [-1.0, 1.0], size=pick.size
        )
        rows = np.zeros(len(t), bool)
        rows[pick] = True
        return Variant(
            f"{channel}_spikes", mag, out, float(t[pick[0]]), float(t[pick[-1]]), 0.0, channel,
            rows, samples=True,
        )  # fmt: skip

    return inject


def _v_stuck(channel):
    def inject(df, rng, mag, onset=None):
        t = df["t"].to_numpy()
        t0 = _draw_onset(t, rng, onset=onset)
        rows = (t >= t0) & (t < t0 + mag)
        out = df.copy()
        out.loc[rows, channel] = float(df.loc[rows, channel].iloc[0])
        return Variant(f"stuck_{channel}", mag, out, t0, t0 + mag, 0.2, channel, rows)

    return inject


def _v_wheel_zero(df, rng, mag, onset=None):
    t = df["t"].to_numpy()
    t0 = _draw_onset(t, rng, onset=onset)
    w = WHEELS[int(rng.integers(4))]
    rows = (t >= t0) & (t < t0 + mag)
    out = df.copy()
    out.loc[rows, f"omega_{w}"] = 0.0
    return Variant("wheel_zero", mag, out, t0, t0 + mag, 0.1, f"omega_{w}", rows)


def _v_steer_deg(df, rng, mag, onset=None):
    t = df["t"].to_numpy()
    t0 = _draw_onset(t, rng, onset=onset)
    rows = t >= t0
    out = df.copy()
    for c in ("delta_fl", "delta_fr"):
        out.loc[rows, c] = np.degrees(df.loc[rows, c])
    return Variant("steer_degrees_mid", 180 / math.pi, out, t0, math.inf, 0.1, "delta_fl", rows)


#: Fault kinds of the generalisation check: injector(df, rng, magnitude, onset=None) (the
#: onset drawn where not given) and the magnitudes drawn (the fault matrix's own size
#: included).
GENERALISATION: dict[str, tuple[Callable, tuple[float, ...]]] = {
    "ay_in_g": (_v_ay_in_g, (GRAVITY,)),
    "ax_bias": (_v_bias("ax"), (-1.0, -0.5, -0.4, -0.3, 0.3, 0.4, 0.5, 1.0)),
    "yaw_rate_spikes": (_v_spikes("yaw_rate"), (10.0,)),
    "ax_spikes": (_v_spikes("ax"), (10.0,)),
    "stuck_yaw_rate": (_v_stuck("yaw_rate"), (1.0, 3.0)),
    "stuck_ax": (_v_stuck("ax"), (1.0,)),
    "wheel_zero": (_v_wheel_zero, (0.5, 1.0)),
    "steer_degrees_mid": (_v_steer_deg, (180 / math.pi,)),
}


def score_variant(v: Variant, clean_flags: np.ndarray, vehicle=None) -> dict:
    """Latency and validity of one injected fault through the input guard.

    ``first_flag``: seconds from the onset to the first row (at or after it) with a flag
    bit the clean run lacks in that row, or invalid where the clean run is valid
    (:func:`score_fault`'s definition, on the guard alone); ``latency``: seconds from the
    onset until every corrupt row is invalid (the row after the last valid corrupt one),
    the stricter figure: a flag that comes and goes is no detection. For an isolated-sample fault
    (spikes): the share of corrupt rows not flagged (``missed``) instead.
    ``valid_while_corrupt``: corrupt rows from the allowed latency on that are valid.
    """
    from tireforce.sensors.guard import CHANNELS

    t, flags, ok, _ = guard_flags(v.data, vehicle)
    new = ((flags & ~clean_flags) != 0) | (
        ((flags & INVALID_BITS) != 0) & ((clean_flags & INVALID_BITS) == 0)
    )
    valid = (flags & INVALID_BITS) == 0
    out = {"kind": v.kind, "magnitude": float(v.magnitude), "onset": v.onset}
    if v.samples:
        ch = CHANNELS.index(v.channel)
        missed = v.rows & (ok[:, ch] | valid)
        out["missed"] = int(missed.sum())
        out["corrupt"] = int(v.rows.sum())
        out["latency"] = 0.0 if not missed.any() else math.inf
        out["passed"] = not missed.any()
        return out
    after = t >= v.onset - 1e-9
    first = np.flatnonzero(new & after)
    out["first_flag"] = float(t[first[0]] - v.onset) if first.size else math.inf
    # held: from the onset to the row after the last valid corrupt one
    missed = np.flatnonzero(v.rows & valid & after)
    lat = float(t[missed[-1]] - v.onset + np.median(np.diff(t))) if missed.size else 0.0
    if missed.size == 0 and first.size:
        lat = out["first_flag"]
    known = v.rows & (t >= v.onset + v.latency)
    out["latency"] = lat
    out["valid_while_corrupt"] = int(np.count_nonzero(valid & known))
    out["corrupt"] = int(known.sum())
    out["passed"] = lat <= v.latency + 1e-9 and out["valid_while_corrupt"] == 0
    return out


def resample(df: pd.DataFrame, rate: float) -> pd.DataFrame:
    """A recording at another sample rate: every k-th row (a slower rate) or the linear
    interpolation of :func:`rate_200hz` (a faster one, to twice the rate only)."""
    dt = float(np.median(np.diff(df["t"].to_numpy())))
    native = 1.0 / dt
    if abs(rate - native) < 1e-6 * native:
        return df
    if rate < native:
        return df.iloc[:: int(round(native / rate))].reset_index(drop=True)
    if abs(rate - 2 * native) < 1e-6 * native:
        return rate_200hz(df, None).data
    raise ValueError(f"rate {rate} Hz: only slower rates or twice {native:g} Hz")


def generalisation_check(
    runs, *, seed: int = 0, kinds=None, draws: int = 1, rates=(100.0,)
) -> dict:
    """Every fault kind of :data:`GENERALISATION` on every run, at random onsets.

    Parameters
    ----------
    runs : list of GuardRun
    seed : int
        Seed of the onsets, wheels and spike positions.
    kinds : iterable of str, optional
        Fault kinds (all by default).
    draws : int
        Onsets drawn per run, kind and magnitude.
    rates : tuple of float
        Sample rates the runs are resampled to [Hz] (:func:`resample`).

    Returns
    -------
    dict
        ``false_alarms``: per run, rows of the clean run with an alarm bit
        (:data:`ALARM_BITS`) per bit name; ``variants``: one :func:`score_variant` dict
        per injected fault, with the run's name and family.
    """
    rng = np.random.default_rng(seed)
    res = {"false_alarms": [], "variants": []}
    for run in runs:
        for rate in rates:
            data = resample(run.data, rate)
            tag = {"run": run.name, "family": run.family, "rate": float(rate)}
            t, flags, _, _ = guard_flags(data, run.vehicle)
            fa = {
                b: int(np.count_nonzero(flags & v)) for b, v in FLAG_BITS.items() if v & ALARM_BITS
            }
            res["false_alarms"].append({**tag, "rows": len(t), **fa})
            for kind in kinds or GENERALISATION:
                inject, mags = GENERALISATION[kind]
                for mag in mags:
                    for _ in range(draws):
                        v = inject(data, rng, mag)
                        res["variants"].append({**tag, **score_variant(v, flags, run.vehicle)})
    return res


def generalisation_table(res: dict) -> str:
    """Latency distribution per fault kind and magnitude, and clean-run alarm rows."""

    def q(x, p):
        x = np.sort(np.asarray(x, float))
        return float(x[min(int(math.ceil(p * x.size)) - 1, x.size - 1)]) if x.size else math.nan

    lines = [
        "| fault | magnitude | Hz | runs | passed | latency median s | p90 s | max s"
        " | valid while corrupt |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    groups: dict = {}
    for v in res["variants"]:
        groups.setdefault((v["kind"], v["magnitude"], v["rate"]), []).append(v)
    for (kind, mag, rate), vs in sorted(groups.items()):
        lat = [v["latency"] for v in vs]
        if "missed" in vs[0]:
            extra = f"missed {sum(v['missed'] for v in vs)}/{sum(v['corrupt'] for v in vs)}"
        else:
            extra = f"{sum(v['valid_while_corrupt'] for v in vs)}/{sum(v['corrupt'] for v in vs)}"
        lines.append(
            f"| {kind} | {mag:g} | {rate:g} | {len(vs)} | {sum(v['passed'] for v in vs)} | {q(lat, 0.5):.3f}"
            f" | {q(lat, 0.9):.3f} | {max(lat):.3f} | {extra} |"
        )
    fa = res["false_alarms"]
    bits = [k for k in fa[0] if k not in ("run", "family", "rows", "rate")] if fa else []
    lines += [
        "",
        "| family | runs | rows | " + " | ".join(bits) + " |",
        "|---" * (3 + len(bits)) + "|",
    ]
    fams: dict = {}
    for r in fa:
        fams.setdefault(r["family"], []).append(r)
    for fam, rs in fams.items():
        cells = " | ".join(str(sum(r[b] for r in rs)) for b in bits)
        lines.append(f"| {fam} | {len(rs)} | {sum(r['rows'] for r in rs)} | {cells} |")
    return "\n".join(lines)
