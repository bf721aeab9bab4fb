"""The numpy frame readers of ASC and MF4 bus logging give python-can's frames, and
read_can_log gives the same samples and counters through them as through python-can."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _oem_styles import DBC, SAS_ZERO_DEG, doc_map, write_dbc

from tireforce.io.asc import read_asc_arrays
from tireforce.io.can import (
    FRAME_READERS,
    CanLogError,
    encode_samples,
    read_can_log,
    write_can_log,
)
from tireforce.io.dbc import DbcWarning
from tireforce.io.mf4bus import read_mf4_bus_arrays
from tireforce.params import load_vehicle

T0 = 1765000000.0


def _reference(path):
    import can

    kw = {"relative_timestamp": False} if path.suffix == ".asc" else {}
    with can.LogReader(str(path), **kw) as reader:
        return [
            (
                m.timestamp,
                m.arbitration_id,
                m.is_extended_id,
                m.is_remote_frame,
                m.is_error_frame,
                m.is_rx,
                m.channel,
                bytes(m.data),
            )
            for m in reader
        ]


def _ours(fa):
    err = fa.error_mask()
    return [
        (
            float(fa.t[i]),
            int(fa.arbitration_id[i]),
            bool(fa.extended[i]),
            bool(fa.remote[i]),
            bool(err[i]),
            bool(fa.rx[i]),
            int(fa.channel[i]),
            bytes(fa.data[i, : fa.length[i]]),
        )
        for i in range(fa.t.size)
    ]


def _read_arrays(path):
    return read_asc_arrays(path) if path.suffix == ".asc" else read_mf4_bus_arrays(path)


def _mixed_frames():
    import can

    out = []
    for k in range(40):
        t = T0 + 0.01 * k
        out.append(can.Message(timestamp=t, arbitration_id=0x1A0, data=bytes([k, 255 - k] * 4)))
        out.append(
            can.Message(
                timestamp=t + 0.001,
                arbitration_id=0x18DAF110,
                is_extended_id=True,
                is_fd=True,
                bitrate_switch=bool(k % 2),
                data=bytes((k + j) % 256 for j in range(64)),
                channel=1,
                is_rx=bool(k % 3),
            )
        )
        if k % 7 == 0:
            out.append(
                can.Message(timestamp=t + 0.002, arbitration_id=0x123, is_remote_frame=True, dlc=4)
            )
        if k % 9 == 0:
            out.append(
                can.Message(timestamp=t + 0.003, is_error_frame=True, arbitration_id=0, channel=0)
            )
        if k % 5 == 0:
            out.append(can.Message(timestamp=t + 0.004, arbitration_id=0x7FF, data=b"\x01\x02\x03"))
    return out


@pytest.mark.parametrize("suffix", [".asc", ".mf4"])
def test_mixed_log_equals_python_can(tmp_path, suffix):
    path = write_can_log(_mixed_frames(), tmp_path / f"mixed{suffix}")
    fa = _read_arrays(path)
    assert fa is not None
    ref = _reference(path)
    assert len(ref) == 40 + 40 + 6 + 5 + 8
    assert _ours(fa) == ref


def test_fixture_asc_equals_python_can(data_dir):
    fa = read_asc_arrays(data_dir / "drive.asc")
    assert _ours(fa) == _reference(data_dir / "drive.asc")
    assert fa.t.size == 2000


HAND_ASC = """date Sat Dec 06 05:46:40.000 2025
base {base}  timestamps absolute
// a comment in the header
no internal events logged
// version 13.0.0
Begin Triggerblock Sat Dec 06 05:46:40.000 2025
   0.000000 Start of measurement
   0.001000 1  Statistic: D 0 R 0 XD 0 XR 0 E 0 O 0 B 0.00%
   0.002000 1  {id1}             Rx   d 8 {data8}  Length = 228000 BitCount = 118 ID = 432
   0.003000 2  {id2}x        Tx   d 3 {data3}
   0.004000 1  ErrorFrame
   0.005000 1  {id1}             Rx   r
   0.006000 1  {id1}             Rx   r 2
   0.007000 CANFD   1 Rx {id2}x  ESP_21                  1 0 9 12 {data12}   0    0   3000   0 0 0 0 0
   0.008000 CANFD   2 Tx {id1}                            0 1 8  8 {data8}   0    0   1000   0 0 0 0 0
   0.009000 CANFD   1 Rx ErrorFrame
   0.010000 CANFD   1 Rx {id1}                            0 0 0  0    0    0   1000   0 0 0 0 0
   0.011000 1  J1939TP FEE3p 6 0 0 - Rx d 23 A0 0F A6 60 3B D1 40 1F DE 80 25 DF C0 2B E1
End TriggerBlock
Begin Triggerblock Sat Dec 06 06:00:00.000 2025
   0.500000 1  {id1}             Rx   d 2 {data2}
End TriggerBlock
"""


@pytest.mark.parametrize("base", ["hex", "dec"])
def test_hand_written_asc_equals_python_can(tmp_path, base):
    """CANoe-style lines: comments, statistics, trailing fields, named CAN FD frames, remote
    and error frames, two trigger blocks, decimal base."""

    def fmt(values):
        return " ".join((f"{v:02X}" if base == "hex" else str(v)) for v in values)

    text = HAND_ASC.format(
        base=base,
        id1="1B0" if base == "hex" else "432",
        id2="18DAF110" if base == "hex" else str(0x18DAF110),
        data8=fmt([0x2B, 0xFF, 8, 0, 3, 0, 0, 0]),
        data3=fmt([1, 2, 3]),
        data12=fmt(range(200, 212)),
        data2=fmt([9, 10]),
    )
    path = tmp_path / "hand.asc"
    path.write_text(text)
    fa = read_asc_arrays(path)
    ref = _reference(path)
    assert len(ref) == 10
    assert _ours(fa) == ref
    assert fa.t[-1] - fa.t[0] == pytest.approx(800.0 + 0.5 - 0.002, abs=1e-6)  # 06:00:00 - 05:46:40


def test_unparseable_asc_line_falls_back_to_python_can(tmp_path):
    path = tmp_path / "bad.asc"
    path.write_text(
        "base hex  timestamps absolute\ninternal events logged\n"
        "   0.002000 1  1B0             Rx   d 8 2B FF 08 00 03 00 0G 00\n"
    )
    assert read_asc_arrays(path) is None  # python-can fails on 0G: its error is reported


def _style_frames(style, tmp_path, run_df):
    vehicle = load_vehicle()
    dbc = write_dbc(style, tmp_path)
    run_df = run_df.iloc[:150]
    extra = {}
    if style == "fd_mux":
        sw = 0.5 * (run_df["delta_fl"] + run_df["delta_fr"]).to_numpy() * 13.5
        extra = {"SAS11.SAS_Angle": np.degrees(sw) + SAS_ZERO_DEG, "SAS_CAL.SAS_Zero": SAS_ZERO_DEG}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DbcWarning)
        frames = encode_samples(
            run_df,
            dbc,
            doc_map(style),
            vehicle=vehicle,
            t_origin=T0,
            extra=extra,
            cycle_times=True,
        )
    return frames, dbc, vehicle


@pytest.mark.parametrize("style", sorted(DBC))
@pytest.mark.parametrize("suffix", [".asc", ".mf4"])
def test_style_logs_equal_python_can_and_read_the_same(
    tmp_path, run_df, style, suffix, monkeypatch
):
    frames, dbc, vehicle = _style_frames(style, tmp_path, run_df)
    path = write_can_log(frames, tmp_path / f"{style}{suffix}")
    fa = _read_arrays(path)
    assert fa is not None
    assert _ours(fa) == _reference(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DbcWarning)
        fast, meta_fast = read_can_log(path, dbc, doc_map(style), vehicle=vehicle, raster=0.01)
        monkeypatch.setitem(FRAME_READERS, suffix, (lambda p: None, "off"))
        slow, meta_slow = read_can_log(path, dbc, doc_map(style), vehicle=vehicle, raster=0.01)
    assert meta_fast["can"]["reader"].startswith("numpy")
    assert meta_slow["can"]["reader"] == "python-can"
    assert fast.equals(slow)
    for key in ("frames", "unknown_frames", "unused_frames", "decode_errors", "error_frames"):
        assert meta_fast["can"][key] == meta_slow["can"][key], key
    assert meta_fast["start_time"] == meta_slow["start_time"]


@pytest.mark.parametrize(
    "line",
    [
        "   0.002000 CANFD   1 Rx",  # python-can cannot split it
        "   0.002000 1  1B0             Rx   d",  # no DLC
        "   0.002000 1  1B0             Rx   d 2 1FF 00",  # a byte of three digits
    ],
)
def test_lines_python_can_fails_on_are_left_to_it(tmp_path, line):
    path = tmp_path / "odd.asc"
    path.write_text(f"base hex  timestamps absolute\ninternal events logged\n{line}\n")
    assert read_asc_arrays(path) is None
    with pytest.raises(CanLogError, match="odd.asc"):  # python-can's error, one line
        read_can_log(path, "paper-car", "paper-car")


def test_a_date_python_can_cannot_read_is_left_to_it(tmp_path):
    path = tmp_path / "date.asc"
    path.write_text("date Sat Dec 99 99:46:40.000 2025\nbase hex  timestamps absolute\n")
    assert read_asc_arrays(path) is None
    with pytest.raises(CanLogError, match="date.asc"):
        read_can_log(path, "paper-car", "paper-car")
