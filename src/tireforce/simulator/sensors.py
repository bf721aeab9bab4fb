"""Sensor and CAN models: what the car's sensors report of the simulated truth.

Channels are grouped as they travel on the CAN bus; each group has its own delay, jitter and
frame-drop rate (the paper's real data had delays, dropped frames and channels out of sync):

======  ========================================  =========================================
group   columns                                   model
======  ========================================  =========================================
imu     ax, ay, yaw_rate                          specific force / body rate + white noise,
                                                  constant bias and random-walk bias drift
wheels  omega_fl ... omega_rr                     white noise (tooth-pitch errors), LSB
                                                  quantisation of the CAN signal
steer   delta_fl, delta_fr                        white noise, LSB quantisation
ins     u                                         white noise
motor   torque_fl ... torque_rr                   white noise, LSB quantisation
======  ========================================  =========================================

A dropped frame is NaN (``drop_mode="nan"``) or repeats the previous frame
(``drop_mode="hold"``, a stale value). Noise values are standard deviations per output sample
at the output rate.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from tireforce.contract import WHEELS
from tireforce.errors import TireforceError

GROUPS: dict[str, tuple[str, ...]] = {
    "imu": ("ax", "ay", "yaw_rate"),
    "wheels": tuple(f"omega_{w}" for w in WHEELS),
    "steer": ("delta_fl", "delta_fr"),
    "ins": ("u",),
    "motor": tuple(f"torque_{w}" for w in WHEELS),
}


@dataclass(frozen=True, slots=True, kw_only=True)
class SensorSpec:
    """Noise, bias, quantisation and CAN timing of the sensor set.

    Attributes
    ----------
    accel_noise : float
        Accelerometer white noise, std per sample [m/s^2].
    accel_bias : float
        Std of the constant accelerometer bias drawn per run [m/s^2].
    accel_drift : float
        Accelerometer bias random walk [m/s^2 per sqrt(s)].
    gyro_noise, gyro_bias : float
        Yaw-rate white noise and bias std [rad/s].
    gyro_drift : float
        Gyro bias random walk [rad/s per sqrt(s)].
    wheel_noise, wheel_lsb : float
        Wheel-speed noise std and quantisation step [rad/s].
    steer_noise, steer_lsb : float
        Wheel-angle noise std and quantisation step [rad].
    speed_noise : float
        GPS/INS speed noise std [m/s].
    torque_noise, torque_lsb : float
        Motor torque report noise std and quantisation [N m].
    delay : dict
        Constant delay per group [s] (channels out of sync when they differ).
    jitter : float
        Uniform random sampling jitter of every frame, upper bound [s].
    drop_rate : float
        Probability that a group's frame is lost [-].
    drop_mode : {"nan", "hold"}
        What a lost frame becomes.
    """

    accel_noise: float = 0.0
    accel_bias: float = 0.0
    accel_drift: float = 0.0
    gyro_noise: float = 0.0
    gyro_bias: float = 0.0
    gyro_drift: float = 0.0
    wheel_noise: float = 0.0
    wheel_lsb: float = 0.0
    steer_noise: float = 0.0
    steer_lsb: float = 0.0
    speed_noise: float = 0.0
    torque_noise: float = 0.0
    torque_lsb: float = 0.0
    delay: dict = field(default_factory=dict)
    jitter: float = 0.0
    drop_rate: float = 0.0
    drop_mode: str = "nan"

    def __post_init__(self) -> None:
        for k, v in asdict(self).items():
            if isinstance(v, float | int) and not isinstance(v, bool) and v < 0:
                raise TireforceError(f"sensor parameter {k!r} must be >= 0, got {v!r}")
        unknown = set(self.delay) - set(GROUPS)
        if unknown:
            raise TireforceError(f"unknown sensor group(s) in delay: {sorted(unknown)}")
        if self.drop_mode not in ("nan", "hold"):
            raise TireforceError(f"drop_mode must be 'nan' or 'hold', got {self.drop_mode!r}")
        if not 0 <= self.drop_rate < 0.5:
            raise TireforceError("drop_rate must be in [0, 0.5)")

    def to_dict(self) -> dict:
        """Plain dict (for the JSON sidecar)."""
        return asdict(self)


#: Named sensor sets. MTi-G-710 figures: Xsens MTi 600/700-series datasheet
#: (accelerometer noise density 60 ug/sqrt(Hz), gyro 0.01 deg/s/sqrt(Hz), in-run bias
#: stability 10 deg/h), taken at the 100 Hz output (50 Hz bandwidth).
PRESETS: dict[str, SensorSpec] = {
    "ideal": SensorSpec(),
    "default": SensorSpec(
        accel_noise=0.05,
        accel_bias=0.03,
        accel_drift=0.002,
        gyro_noise=0.002,
        gyro_bias=0.001,
        gyro_drift=5e-5,
        wheel_noise=0.05,
        wheel_lsb=0.01,
        steer_noise=5e-4,
        steer_lsb=2e-4,
        speed_noise=0.05,
        torque_noise=2.0,
        torque_lsb=0.5,
    ),
    "mtig710": SensorSpec(
        accel_noise=60e-6 * 9.80665 * np.sqrt(50.0),
        accel_bias=0.01,
        accel_drift=5e-4,
        gyro_noise=np.deg2rad(0.01) * np.sqrt(50.0),
        gyro_bias=np.deg2rad(0.2),
        gyro_drift=np.deg2rad(10.0 / 3600.0),
        wheel_noise=0.05,
        wheel_lsb=0.01,
        steer_noise=5e-4,
        steer_lsb=2e-4,
        speed_noise=0.02,
        torque_noise=2.0,
        torque_lsb=0.5,
    ),
    # the paper's real test: an MTi-G-710 on a car (body vibration adds to the IMU noise),
    # production wheel-speed sensors, a 10 ms CAN cycle with delays, jitter and lost frames
    "real-test": SensorSpec(
        accel_noise=0.15,
        accel_bias=0.05,
        accel_drift=0.002,
        gyro_noise=0.004,
        gyro_bias=np.deg2rad(0.2),
        gyro_drift=np.deg2rad(10.0 / 3600.0),
        wheel_noise=0.15,
        wheel_lsb=0.0217,  # CAN LSB of 1/46 rad/s
        steer_noise=1e-3,
        steer_lsb=1e-3,
        speed_noise=0.05,
        torque_noise=5.0,
        torque_lsb=1.0,
        delay={"imu": 0.0, "wheels": 0.02, "steer": 0.01, "ins": 0.05, "motor": 0.01},
        jitter=0.002,
        drop_rate=0.005,
        drop_mode="nan",
    ),
    # a production ESC sensor cluster on the chassis CAN: MEMS accelerometers and gyro with
    # uncalibrated offsets (Bosch SMI-class: accel offset ~0.1 m/s^2, gyro ~0.3 deg/s), wheel
    # speeds in 0.03 km/h steps (about 0.024 rad/s at a 0.35 m radius), the steering-angle
    # sensor's 0.1 deg at the steering wheel (ratio 16), hub torque in 1 N m steps
    "automotive": SensorSpec(
        accel_noise=0.08,
        accel_bias=0.10,
        accel_drift=0.003,
        gyro_noise=0.003,
        gyro_bias=np.deg2rad(0.3),
        gyro_drift=np.deg2rad(20.0 / 3600.0),
        wheel_noise=0.05,
        wheel_lsb=0.0236,
        steer_noise=5e-4,
        steer_lsb=np.deg2rad(0.1) / 16.0,
        speed_noise=0.1,
        torque_noise=5.0,
        torque_lsb=1.0,
        delay={"imu": 0.0, "wheels": 0.01, "steer": 0.01, "ins": 0.05, "motor": 0.01},
        jitter=0.001,
        drop_rate=0.002,
        drop_mode="hold",
    ),
}


def sensor_spec(preset: str | SensorSpec = "default", **overrides) -> SensorSpec:
    """A named sensor set, optionally with some fields changed."""
    if isinstance(preset, SensorSpec):
        base = preset
    else:
        if preset not in PRESETS:
            raise TireforceError(f"unknown sensor preset {preset!r} (known: {', '.join(PRESETS)})")
        base = PRESETS[preset]
    return replace(base, **overrides) if overrides else base


def _quantise(x: np.ndarray, lsb: float) -> np.ndarray:
    return np.round(x / lsb) * lsb if lsb > 0 else x


def measure(
    t_fine: np.ndarray,
    truth: Mapping[str, np.ndarray],
    t_out: np.ndarray,
    spec: SensorSpec,
    rng: np.random.Generator,
) -> dict[str, np.ndarray]:
    """Sample the true signals as the sensors and the CAN bus deliver them.

    Parameters
    ----------
    t_fine : ndarray
        Integrator time grid [s].
    truth : mapping
        True value of every sensor column on ``t_fine`` (SI units; ``ax``/``ay`` already the
        specific force in the body frame, ``yaw_rate`` the body-z rate).
    t_out : ndarray
        Output (CAN cycle) time stamps [s].
    spec : SensorSpec
        Sensor set.
    rng : numpy.random.Generator
        Source of every random draw.

    Returns
    -------
    dict
        Measured column -> array on ``t_out``.
    """
    n = t_out.size
    dt_out = float(np.median(np.diff(t_out))) if n > 1 else 0.01
    out: dict[str, np.ndarray] = {}
    for group, cols in GROUPS.items():
        delay = float(spec.delay.get(group, 0.0))
        t_s = t_out - delay
        if spec.jitter > 0:
            t_s = t_s - rng.uniform(0.0, spec.jitter, n)
        t_s = np.clip(t_s, t_fine[0], t_fine[-1])
        dropped = rng.random(n) < spec.drop_rate if spec.drop_rate > 0 else np.zeros(n, bool)
        dropped[0] = False
        for col in cols:
            y = np.interp(t_s, t_fine, truth[col])
            if group == "imu":
                acc = col in ("ax", "ay")
                noise = spec.accel_noise if acc else spec.gyro_noise
                bias = spec.accel_bias if acc else spec.gyro_bias
                drift = spec.accel_drift if acc else spec.gyro_drift
                y = y + rng.normal(0.0, bias) + noise * rng.standard_normal(n)
                if drift > 0:
                    y = y + np.cumsum(drift * np.sqrt(dt_out) * rng.standard_normal(n))
            elif group == "wheels":
                y = _quantise(y + spec.wheel_noise * rng.standard_normal(n), spec.wheel_lsb)
            elif group == "steer":
                y = _quantise(y + spec.steer_noise * rng.standard_normal(n), spec.steer_lsb)
            elif group == "ins":
                y = y + spec.speed_noise * rng.standard_normal(n)
            elif group == "motor":
                y = _quantise(y + spec.torque_noise * rng.standard_normal(n), spec.torque_lsb)
            if dropped.any():
                if spec.drop_mode == "nan":
                    y = np.where(dropped, np.nan, y)
                else:
                    idx = np.where(dropped, 0, np.arange(n))
                    y = y[np.maximum.accumulate(idx)]
            out[col] = y
    return out
