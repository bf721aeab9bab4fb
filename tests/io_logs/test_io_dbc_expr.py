"""Lenient DBC repairs, the safe expression grammar, DBC unit spellings, combined entries
and a shared signal on the frame-by-frame decode path."""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
import pytest

from tireforce import units
from tireforce.io.channels import ChannelMapError, parse_channel_map
from tireforce.io.dbc import DbcWarning, dbc_warnings, parse_dbc_text, signal_bits
from tireforce.io.expr import Expression, ExpressionError

MESSY = """VERSION ""
NS_ :
BS_:
BU_: X
BO_ 300 Good: 8 X
 SG_ Speed : 0|16@1+ (0.01,0) [0|655.35] "km/h" X
BO_ 1275 2017_5: 8 X
 SG_ 0_COUNTER : 7|4@0+ (1,0) [0|15] "" X
BO_ 123456 Wide: 8 X
 SG_ W : 0|8@1+ (1,0) [0|255] "" X
BO_ 1075054137 Bad_Id: 8 X
 SG_ B : 0|8@1+ (1,0) [0|255] "" X
CM_ 145 "a comment without an object type";
CM_ "a general comment without semicolon"
CM_ SG_ 123456 W "on the wide message";
VAL_ 300 Missing 0 "A" 1 "B" ;
"""


def test_messy_dbc_is_repaired_and_every_repair_noted():
    import cantools

    with pytest.raises(Exception):  # noqa: B017 - cantools raises several error types
        cantools.database.load_string(MESSY, database_format="dbc", strict=False)
    db, notes = parse_dbc_text(MESSY, "messy.dbc")
    names = {m.name for m in db.messages}
    assert names == {"Good", "_2017_5", "Wide"}
    wide = db.get_message_by_name("Wide")
    assert wide.is_extended_frame and wide.frame_id == 123456
    assert wide.get_signal_by_name("W").comment == "on the wide message"
    text = "\n".join(notes)
    for what in (
        "read as an extended (29-bit) id",
        "neither 11 nor 29 bits",
        "comment without object type dropped",
        "general comment without ';' closed",
        "'2017_5' starts with a digit",
        "'0_COUNTER' starts with a digit",
        "VAL_ of unknown signal Missing dropped",
    ):
        assert what in text, what


def test_load_dbc_warns_once_and_keeps_the_notes(tmp_path):
    from tireforce.io.can import load_dbc

    p = tmp_path / "messy.dbc"
    p.write_text(MESSY)
    with pytest.warns(DbcWarning) as rec:
        db = load_dbc(p)
    assert len([w for w in rec if w.category is DbcWarning]) == 1
    assert len(dbc_warnings(db)) == 7


def test_big_endian_bits_follow_the_sawtooth():
    class S:  # a Motorola signal: MSB at bit 3 of byte 0, 12 bits
        start, length, byte_order = 3, 12, "big_endian"

    assert signal_bits(S) == {3, 2, 1, 0, *range(8, 16)}


def test_expression_grammar():
    e = Expression("where(q == 3, -abs(a) + b / 4, min(a, b, 0))", ["a", "b", "q"])
    got = e({"a": [2.0, -1.0], "b": [8.0, 1.0], "q": [3, 0]})
    np.testing.assert_allclose(got, [-2.0 + 2.0, -1.0])
    assert Expression("bit(x, 2)", ["x"])({"x": [4, 3]}).tolist() == [1.0, 0.0]
    assert Expression("-x", ["x"])({"x": 2.0}).tolist() == -2.0
    for bad, why in [
        ("x.real", "Attribute"),
        ("x ** 2", "Pow"),
        ("exec('1')", "only the functions"),
        ("abs(x, x)", "takes 1"),
        ("x if x else 1", "IfExp"),
        ("[x]", "List"),
        ("y", "unknown name 'y'"),
        ("1 +", "not valid"),
        ("max(x, key=1)", "keyword"),
    ]:
        with pytest.raises(ExpressionError, match=why):
            Expression(bad, ["x"])


@pytest.mark.parametrize(
    ("spelling", "unit"),
    [
        ("degrees", "deg"),
        ("Deg", "deg"),
        ("°", "deg"),
        ("Unit_DegreOfArc", "deg"),
        ("Unit_KiloMeterPerHour", "km/h"),
        ("kph", "km/h"),
        ("KPH", "km/h"),
        ("deg/sec", "deg/s"),
        ("°/s", "deg/s"),
        ("Unit_DegreOfArcPerSecon", "deg/s"),
        ("m/s²", "m/s^2"),
        ("Unit_MeterPerSeconSquar", "m/s^2"),
        ("U/min", "rpm"),
        ("Unit_MinutInver", "rpm"),
        ("NM", "N m"),
        ("Unit_NewtoMeter", "N m"),
    ],
)
def test_dbc_unit_spellings(spelling, unit):
    assert units.same_unit(spelling, unit)


def test_ambiguous_and_one_letter_units_are_not_guessed():
    for u in ("km/h or MPH", "grad", "G", "M", "SED"):
        assert not units.is_known(u), u
    assert units.factor_to_si("g") == pytest.approx(9.80665)


def test_combined_entries_with_sentinels_and_quality():
    ch = {
        "yaw_rate": {
            "source": "Y",
            "sign_source": "S",
            "unit": "deg/s",
            "invalid": [163.83],
            "quality": [{"source": "Q", "valid": [3]}, {"source": "F", "invalid": [1]}],
        },
        "delta_fl": {"source": "C", "fine_source": "Fi", "unit": "deg", "steering_ratio": 10.0},
    }
    cmap = parse_channel_map({"channels": ch}, require_sensors=False)
    spec = cmap["yaw_rate"]
    x = spec.combine(
        {
            "Y": np.array([1.0, 2.0, 163.83, 4.0, 5.0]),
            "S": np.array([0, 1, 0, 0, 1]),
            "Q": np.array([3, 3, 3, 2, 3]),
            "F": np.array([0, 0, 0, 0, 1]),
        }
    )
    np.testing.assert_array_equal(x, [1.0, -2.0, np.nan, np.nan, np.nan])
    fine = cmap["delta_fl"].combine({"C": np.array([3.0, -1.5]), "Fi": np.array([0.4, -0.2])})
    np.testing.assert_allclose(cmap["delta_fl"].to_si(fine), np.radians([3.4, -1.7]) / 10.0)
    with pytest.raises(ChannelMapError, match="invalid_raw needs raw DBC values"):
        parse_channel_map(
            {"channels": {"ax": {"source": "A", "unit": "g", "invalid_raw": [255]}}},
            require_sensors=False,
        )["ax"].combine({"A": np.array([1.0])})


def test_sae_axes_flip_lateral_yaw_and_steer_only():
    ch = {
        c: {"source": c, "unit": u}
        for c, u in [
            ("ax", "g"),
            ("ay", "g"),
            ("yaw_rate", "deg/s"),
            ("delta_fl", "deg"),
            ("omega_fl", "rpm"),
        ]
    }
    sae = parse_channel_map({"map": {"axes": "SAE J670"}, "channels": ch}, require_sensors=False)
    iso = parse_channel_map({"channels": ch}, require_sensors=False)
    for col, flips in [
        ("ax", False),
        ("ay", True),
        ("yaw_rate", True),
        ("delta_fl", True),
        ("omega_fl", False),
    ]:
        a, b = sae.to_si(col, [1.0])[0], iso.to_si(col, [1.0])[0]
        assert a == pytest.approx(-b if flips else b), col
    entry = dict(ch, ay={"source": "ay", "unit": "g", "axes": "ISO 8855"})
    mixed = parse_channel_map({"map": {"axes": "SAE"}, "channels": entry}, require_sensors=False)
    assert mixed.to_si("ay", [1.0])[0] == pytest.approx(units.G)


def test_shared_signal_on_the_frame_by_frame_path(tmp_path, synth_df):
    """A shared steering angle in a message decoded by cantools (a 64-bit field over 9
    bytes) is decoded once: no 'operands could not be broadcast' in raster.assemble."""
    from tireforce.io import load_input
    from tireforce.io.can import encode_samples, write_can_log

    dbc = tmp_path / "wide.dbc"
    dbc.write_text(
        'VERSION ""\nNS_ :\nBS_:\nBU_: X\n'
        "BO_ 288 Steer: 16 X\n"
        ' SG_ SWA : 4|64@1- (1e-6,0) [-1000|1000] "deg" X\n'
        "BO_ 289 Dyn: 8 X\n"
        ' SG_ AX : 0|16@1- (0.001,0) [-30|30] "m/s^2" X\n'
        ' SG_ AY : 16|16@1- (0.001,0) [-30|30] "m/s^2" X\n'
        ' SG_ R : 32|16@1- (0.0001,0) [-3|3] "rad/s" X\n'
        "BO_ 290 Wheels: 8 X\n"
        + "".join(
            f' SG_ W{w.upper()} : {16 * k}|16@1+ (0.01,0) [0|655] "rad/s" X\n'
            for k, w in enumerate(("fl", "fr", "rl", "rr"))
        )
    )
    ch = {
        "ax": {"source": "AX"},
        "ay": {"source": "AY"},
        "yaw_rate": {"source": "R"},
        "delta_fl": {"source": "SWA", "steering_ratio": 15.0, "shared": True},
        "delta_fr": {"source": "SWA", "steering_ratio": 15.0, "shared": True},
        **{f"omega_{w}": {"source": f"W{w.upper()}"} for w in ("fl", "fr", "rl", "rr")},
    }
    frames = encode_samples(synth_df, dbc, {"channels": ch}, t_origin=time.time())
    log = write_can_log(frames, tmp_path / "w.blf")
    with warnings.catch_warnings():
        warnings.simplefilter("error", DbcWarning)  # a clean DBC: no notes
        df, meta = load_input(log, dbc=dbc, channels={"channels": ch})
    mean = 0.5 * (synth_df["delta_fl"] + synth_df["delta_fr"]).to_numpy()
    np.testing.assert_allclose(df["delta_fl"], mean, atol=math.radians(0.5e-6) / 15 + 1e-15)
    np.testing.assert_array_equal(df["delta_fl"], df["delta_fr"])
    assert meta["can"]["messages"]["Steer"]["frames"] == len(synth_df)


def _frames_of(reader_frames):
    return [
        (
            m.timestamp,
            m.arbitration_id,
            m.is_extended_id,
            m.is_remote_frame,
            m.channel,
            bytes(m.data),
        )
        for m in reader_frames
    ]


def test_blf_arrays_equal_python_can(tmp_path, data_dir):
    import can

    from tireforce.io.blf import read_blf_arrays

    extra = [
        can.Message(
            timestamp=1765000001.0,
            arbitration_id=0x18DAF110,
            is_extended_id=True,
            is_fd=True,
            data=bytes(range(64)),
            channel=1,
        ),
        can.Message(
            timestamp=1765000001.5, arbitration_id=0x123, is_remote_frame=True, dlc=4, channel=0
        ),
        can.Message(timestamp=1765000002.0, arbitration_id=0x7FF, data=b"\x01\x02\x03", channel=0),
    ]
    mixed = write_can_log_list(tmp_path / "mixed.blf", extra)
    for path in (data_dir / "drive.blf", data_dir / "faults.blf", mixed):
        ref = _frames_of(can.LogReader(str(path)))
        fa = read_blf_arrays(path)
        got = [
            (
                fa.t[i],
                int(fa.arbitration_id[i]),
                bool(fa.extended[i]),
                bool(fa.remote[i]),
                int(fa.channel[i]),
                bytes(fa.data[i, : fa.length[i]]),
            )
            for i in range(fa.t.size)
        ]
        assert got == ref, path.name
    errors = [can.Message(timestamp=1765000003.0, is_error_frame=True, arbitration_id=0, dlc=0)]
    assert read_blf_arrays(write_can_log_list(tmp_path / "err.blf", errors)) is None


def write_can_log_list(path, frames):
    from tireforce.io.can import write_can_log

    return write_can_log(frames, path)
