"""I/O throughput and the live node's cycle time.

* Read throughput of ``tireforce.io.load_input`` from MDF4 (vendor names and units, five
  groups at 100/50/10 Hz), BLF and ASC (through ``paper-car.dbc``), against reading the
  same run from Parquet in the same process: contract samples (rows) per second and, for
  CAN, frames per second.
* The live node (:class:`tireforce.io.live.LiveNode`) on python-can's virtual bus, fed by
  a replay at the recorded pace: percentiles of the cycle time (close a raster point ->
  ``step`` -> five estimate frames sent) with a physics-only stepper, and its ratio to
  the 10 ms CAN cycle; plus the unpaced throughput of the node (cycles per second).

* Decoding throughput per byte order and layout (frames per second): little-endian
  (``paper-car``), big-endian (the Toyota- and Ford-style test DBCs), multiplexed CAN FD
  (the fd_mux style), and the production ``vw_mqb.dbc`` of the ``opendbc`` package when it
  is installed: the vectorised decoder alone (``decode_frames`` over all frames of a
  message) against cantools frame by frame, and ``read_can_log`` end to end on the same
  frames written as BLF, ASC and MF4 bus logging (the numpy frame readers of
  ``tireforce.io.blf``, ``.asc`` and ``.mf4bus``), against the same read with python-can
  parsing the ASC lines.

Sizes: ``TIREFORCE_BENCH_IO_SECONDS`` (default 120 s of log at 100 Hz) and
``TIREFORCE_BENCH_LIVE_SECONDS`` (default 5 s of paced replay).
Run alone with ``python -m benchmarks.bench_io``.
"""

from __future__ import annotations

import os
import tempfile
import threading
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

SENSOR_MAP = {
    "ax": ("AccX", "g"),
    "ay": ("AccY", "g"),
    "yaw_rate": ("YawRate", "deg/s"),
    "delta_fl": ("WhlAng_FL", "deg"),
    "delta_fr": ("WhlAng_FR", "deg"),
    **{f"omega_{w}": (f"WhlSpd_{w.upper()}", "rpm") for w in ("fl", "fr", "rl", "rr")},
    "u": ("VehSpd", "km/h"),
    **{f"torque_{w}": (f"MotTrq_{w.upper()}", "Nm") for w in ("fl", "fr", "rl", "rr")},
}
GROUPS = {
    "IMU 100 Hz": (["ax", "ay", "yaw_rate"], 1),
    "Wheel speeds 100 Hz": (["omega_fl", "omega_fr", "omega_rl", "omega_rr"], 1),
    "Steering 50 Hz": (["delta_fl", "delta_fr"], 2),
    "GPS 10 Hz": (["u"], 10),
    "Torques 100 Hz": (["torque_fl", "torque_fr", "torque_rl", "torque_rr"], 1),
}


def synthetic_run(duration: float, dt: float = 0.01, seed: int = 0) -> pd.DataFrame:
    """A plausible contract run (20 m/s, sinusoidal steer) [SI units]."""
    rng = np.random.default_rng(seed)
    t = np.round(np.arange(0.0, duration, dt), 9)
    u = 20.0 + 2.0 * np.sin(2 * np.pi * 0.2 * t)
    delta = 0.04 * np.sin(2 * np.pi * 0.5 * t)
    r = u * delta / 2.91
    cols = {
        "t": t,
        "ax": np.gradient(u, t) + 0.02 * rng.standard_normal(t.size),
        "ay": u * r + 0.02 * rng.standard_normal(t.size),
        "yaw_rate": r,
        "delta_fl": delta,
        "delta_fr": delta,
        "u": u,
    }
    for w, side in (("fl", -1), ("fr", 1), ("rl", -1), ("rr", 1)):
        cols[f"omega_{w}"] = (u + side * 0.8375 * r) / 0.353
        cols[f"torque_{w}"] = 150.0 + 50.0 * np.sin(t)
    return pd.DataFrame(cols)


class PhysicsStepper:
    """Static loads + load transfer on the raw ax, ay (S29), constant mu: the live-node
    stand-in with the estimator's ``step`` interface."""

    def __init__(self) -> None:
        from tireforce.params import load_vehicle

        self.vehicle = load_vehicle()

    def reset(self) -> None:
        pass

    def step(self, sample: Mapping[str, float]):
        from tireforce.physics import load_transfer_ratio, vertical_loads
        from tireforce.types import Estimate

        ax = sample.get("ax", 0.0)
        ay = sample.get("ay", 0.0)
        ax = ax if np.isfinite(ax) else 0.0
        ay = ay if np.isfinite(ay) else 0.0
        fz = vertical_loads(ax, ay, self.vehicle).reshape(4)
        return Estimate(
            t=float(sample["t"]),
            mu=0.85,
            mu_sigma=0.05,
            mu_observable=True,
            road_type="dry_asphalt",
            fx=0.01 * fz,
            fy=fz * ay / 9.80665,
            fz=fz,
            ltr=float(load_transfer_ratio(fz)),
        )


def _best(fn, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def read_rows(seconds: float) -> list[dict]:
    """Read throughput rows (MF4, BLF, ASC, Parquet)."""
    from tireforce.io import load_input, parse_channel_map, write_dataset
    from tireforce.io.can import encode_samples, write_can_log
    from tireforce.io.mdf import write_mdf

    df = synthetic_run(seconds)
    cmap = parse_channel_map(
        {"channels": {c: {"source": s, "unit": u} for c, (s, u) in SENSOR_MAP.items()}}
    )
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="tireforce-bench-io-") as tmp:
        tmp = Path(tmp)
        pq = write_dataset(df, tmp / "run.parquet")
        mf4 = write_mdf(df, tmp / "run.mf4", channels=cmap, groups=GROUPS)
        frames = encode_samples(df, "paper-car", "paper-car", t_origin=time.time())
        blf = write_can_log(frames, tmp / "run.blf")
        asc = write_can_log(frames, tmp / "run.asc")
        n = len(df)
        t_pq = _best(lambda: load_input(pq))
        results = {
            "mf4": _best(lambda: load_input(mf4, channels=cmap)),
            "blf": _best(lambda: load_input(blf, channels="paper-car", dbc="paper-car")),
            "asc": _best(lambda: load_input(asc, channels="paper-car", dbc="paper-car")),
        }
        rows.append({"name": "read parquet", "value": n / t_pq, "unit": "samples/s"})
        for kind, sec in results.items():
            rows.append(
                {
                    "name": f"read {kind}",
                    "value": n / sec,
                    "unit": "samples/s",
                    "ratio_to": "read parquet",
                    "ratio": (n / sec) / (n / t_pq),
                    "log_seconds": seconds,
                }
            )
            if kind in ("blf", "asc"):
                rows.append(
                    {"name": f"read {kind} frames", "value": len(frames) / sec, "unit": "frames/s"}
                )
        rows.append(
            {"name": "read mf4 vs real time", "value": seconds / results["mf4"], "unit": "x"}
        )
        rows.append(
            {"name": "read blf vs real time", "value": seconds / results["blf"], "unit": "x"}
        )
    return rows


def _style_inputs(style: str, df: pd.DataFrame):
    """DBC, channel map and extra signal values of a test DBC style (tests/io_logs)."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "io_logs"))
    from _oem_styles import SAS_ZERO_DEG, doc_map, write_dbc

    extra = {}
    if style == "fd_mux":
        sw = 0.5 * (df["delta_fl"] + df["delta_fr"]).to_numpy() * 13.5
        extra = {"SAS11.SAS_Angle": np.degrees(sw) + SAS_ZERO_DEG, "SAS_CAL.SAS_Zero": SAS_ZERO_DEG}
    return write_dbc, doc_map(style), extra


def _python_can_read(log, dbc, cmap, vehicle, read_can_log) -> float:
    """Seconds of ``read_can_log`` with the numpy frame reader of the suffix switched off."""
    from tireforce.io.can import FRAME_READERS

    suffix = Path(log).suffix
    saved = FRAME_READERS[suffix]
    FRAME_READERS[suffix] = (lambda p: None, "off")
    try:
        return _best(lambda: read_can_log(log, dbc, cmap, vehicle=vehicle, raster=0.01), repeat=1)
    finally:
        FRAME_READERS[suffix] = saved


def decode_rows(seconds: float) -> list[dict]:
    """Frames per second of the vectorised decoder, cantools and the whole read of a BLF,
    an ASC and an MF4 bus log (and of the ASC through python-can), per DBC layout."""
    import warnings

    from tireforce.io.can import (
        decode_frames,
        encode_samples,
        load_dbc,
        read_can_log,
        resolve_map,
        write_can_log,
    )
    from tireforce.io.dbc import DbcWarning
    from tireforce.params import load_vehicle

    vehicle = load_vehicle()
    df = synthetic_run(seconds, seed=4)
    rows: list[dict] = []
    cases = [
        ("little-endian", "paper-car"),
        ("big-endian", "toyota"),
        ("big-endian", "ford"),
        ("multiplexed FD", "fd_mux"),
    ]
    try:
        import opendbc

        mqb = Path(opendbc.__file__).parent / "dbc" / "vw_mqb.dbc"
        if mqb.is_file():
            cases.append(("production", "opendbc vw_mqb"))
    except ImportError:
        mqb = None
    with (
        tempfile.TemporaryDirectory(prefix="tireforce-bench-dec-") as tmp,
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("ignore", DbcWarning)
        tmp = Path(tmp)
        for layout, style in cases:
            if style == "paper-car":
                dbc, cmap, extra = "paper-car", "paper-car", {}
            elif style == "opendbc vw_mqb":
                _, cmap, extra = _style_inputs("vw", df)
                dbc = mqb
            else:
                write_dbc, cmap, extra = _style_inputs(style, df)
                dbc = write_dbc(style, tmp)
            frames = encode_samples(df, dbc, cmap, vehicle=vehicle, t_origin=1.0e9, extra=extra)
            db = load_dbc(dbc)
            _, sources = resolve_map(db, cmap)
            by_msg: dict[str, list] = {}
            for m, sig in sources.values():
                by_msg.setdefault(m.name, [m, []])[1].append(sig)
            n_dec = t_vec = t_ct = 0.0
            n_ct = 0
            for m, sigs in by_msg.values():
                data = np.stack(
                    [
                        np.frombuffer(f.data, dtype=np.uint8)
                        for f in frames
                        if f.arbitration_id == m.frame_id
                    ]
                )
                t_vec += _best(lambda m=m, data=data, sigs=sigs: decode_frames(m, data, sigs))
                n_dec += len(data)
                sub = data[:2000]
                t0 = time.perf_counter()
                for row in sub:
                    m.decode(bytes(row), decode_choices=False)
                t_ct += time.perf_counter() - t0
                n_ct += len(sub)
            stem = style.replace(" ", "_")
            t_read = {}
            for suffix in (".blf", ".asc", ".mf4"):
                log = write_can_log(frames, tmp / f"{stem}{suffix}")
                t_read[suffix] = _best(
                    lambda log=log, dbc=dbc, cmap=cmap: read_can_log(
                        log, dbc, cmap, vehicle=vehicle, raster=0.01
                    ),
                    repeat=2,
                )
                if suffix == ".asc":  # python-can's line parser, for the ratio
                    t_read["python-can asc"] = _python_can_read(
                        log, dbc, cmap, vehicle, read_can_log
                    )
            vec = n_dec / t_vec
            ct = n_ct / t_ct
            rows.append(
                {
                    "name": f"decode {layout} ({style}) vectorised",
                    "value": vec,
                    "unit": "frames/s",
                    "ratio_to": "cantools frame by frame",
                    "ratio": vec / ct,
                }
            )
            rows.append(
                {"name": f"decode {layout} ({style}) cantools", "value": ct, "unit": "frames/s"}
            )
            pc = len(frames) / t_read["python-can asc"]
            for suffix in (".blf", ".asc", ".mf4"):
                fps = len(frames) / t_read[suffix]
                rows.append(
                    {
                        "name": f"read {suffix[1:]} {layout} ({style}) end to end",
                        "value": fps,
                        "unit": "frames/s",
                        "ratio_to": "read asc through python-can",
                        "ratio": fps / pc,
                    }
                )
            rows.append(
                {
                    "name": f"read asc {layout} ({style}) through python-can",
                    "value": pc,
                    "unit": "frames/s",
                }
            )
    return rows


def _estimator():
    """A small trained OnlineEstimator (paper-sim, 8 s), or None without simulator/pipeline."""
    try:
        from tireforce.pipeline import OnlineEstimator
        from tireforce.simulator import simulate
    except ImportError:
        return None
    return OnlineEstimator().fit([simulate("paper-sim", seed=1, duration=8.0).data])


def _paced(estimator, label: str, seconds: float) -> list[dict]:
    import can

    from tireforce.io.can import encode_samples
    from tireforce.io.live import LiveNode

    df = synthetic_run(seconds, seed=1)
    frames = encode_samples(df, "paper-car", "paper-car", t_origin=time.time())
    chan = f"bench-io-{os.getpid()}-{label}"
    rows: list[dict] = []
    estimator.reset()
    with (
        can.Bus(interface="virtual", channel=chan) as node_bus,
        can.Bus(interface="virtual", channel=chan, preserve_timestamps=True) as tx,
    ):
        node = LiveNode(estimator, node_bus, "paper-car", "paper-car", silence_timeout=30)
        node.keep_estimates = False
        stop = threading.Event()

        def replay():
            for m in can.MessageSync(frames, timestamps=True):
                tx.send(m)
            time.sleep(0.05)
            stop.set()

        th = threading.Thread(target=replay, daemon=True)
        th.start()
        stats = node.run(stop=stop, duration=seconds + 10)
        th.join(timeout=5)
    for p in ("p50", "p90", "p99", "max"):
        rows.append(
            {
                "name": f"live cycle time {label} {p}",
                "value": stats.step_ms.get(p, float("nan")),
                "unit": "ms",
                "ratio_to": "10 ms CAN cycle",
                "ratio": stats.step_ms.get(p, float("nan")) / 10.0,
                "cycles": stats.cycles,
            }
        )
    for p in ("p50", "p99"):
        rows.append(
            {
                "name": f"live output period {label} {p}",
                "value": stats.period_ms.get(p),
                "unit": "ms",
            }
        )
    return rows


def live_rows(seconds: float) -> list[dict]:
    """Cycle time of the live node on a virtual bus with a paced replay (physics stepper and,
    when available, the trained OnlineEstimator), and its unpaced throughput."""
    import can

    from tireforce.io.can import encode_samples
    from tireforce.io.live import LiveNode

    chan = f"bench-io-{os.getpid()}"
    rows = _paced(PhysicsStepper(), "physics", seconds)
    est = _estimator()
    if est is not None:
        warm = synthetic_run(0.5, seed=3)
        for rec in warm.to_dict("records"):  # compile / warm up outside the measurement
            est.step(rec)
        rows += _paced(est, "estimator", seconds)
    # unpaced: feed every frame of a longer run as fast as possible
    df = synthetic_run(max(seconds, 20.0), seed=2)
    frames = encode_samples(df, "paper-car", "paper-car", t_origin=1000.0)
    with can.Bus(interface="virtual", channel=chan + "-x") as bus:
        node = LiveNode(PhysicsStepper(), bus, "paper-car", "paper-car")
        node.keep_estimates = False
        t0 = time.perf_counter()
        for m in frames:
            node.feed(m)
        node.flush()
        dt = time.perf_counter() - t0
    rows.append(
        {
            "name": "live node unpaced",
            "value": node.stats.cycles / dt,
            "unit": "cycles/s",
            "ratio_to": "100 Hz CAN cycle",
            "ratio": node.stats.cycles / dt / 100.0,
        }
    )
    return rows


def run() -> list[dict]:
    """All rows of this benchmark."""
    seconds = float(os.environ.get("TIREFORCE_BENCH_IO_SECONDS", 120))
    live = float(os.environ.get("TIREFORCE_BENCH_LIVE_SECONDS", 5))
    rows = read_rows(seconds) + decode_rows(seconds) + live_rows(live)
    for r in rows:
        r.setdefault("benchmark", "io")
    return rows


if __name__ == "__main__":
    for row in run():
        extra = f"  ({row['ratio']:.3g} x {row['ratio_to']})" if "ratio" in row else ""
        print(f"{row['name']:<28} {row['value']:>14.4g} {row['unit']}{extra}")
