"""The unit table and channel maps: conversions, and every documented map error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tireforce import units
from tireforce.io.channels import ChannelMapError, load_channel_map, parse_channel_map

SI_CHANNELS = {
    "ax": {"source": "ax", "unit": "m/s^2"},
    "ay": {"source": "ay", "unit": "m/s^2"},
    "yaw_rate": {"source": "r", "unit": "rad/s"},
    "delta_fl": {"source": "dfl", "unit": "rad"},
    "delta_fr": {"source": "dfr", "unit": "rad"},
    "omega_fl": {"source": "wfl", "unit": "rad/s"},
    "omega_fr": {"source": "wfr", "unit": "rad/s"},
    "omega_rl": {"source": "wrl", "unit": "rad/s"},
    "omega_rr": {"source": "wrr", "unit": "rad/s"},
}


def test_unit_table_values():
    assert units.to_si(36.0, "km/h") == pytest.approx(10.0)
    assert units.to_si(60.0, "rpm") == pytest.approx(2 * math.pi)
    assert units.to_si(180.0, "deg") == pytest.approx(math.pi)
    assert units.to_si(1.0, "g") == pytest.approx(9.80665)
    assert units.to_si(2.0, "kN") == pytest.approx(2000.0)
    assert units.to_si(1.0, "kN m") == pytest.approx(1000.0)
    assert units.same_unit("Nm", "N m")
    assert units.convert(100.0, "km/h", "mph") == pytest.approx(62.137, rel=1e-4)
    assert units.from_si(units.to_si(12.3, "deg/s"), "deg/s") == pytest.approx(12.3)


def test_unknown_unit_and_dimension_errors():
    with pytest.raises(units.UnitError, match="furlong"):
        units.to_si(1.0, "furlong/fortnight")
    with pytest.raises(units.UnitError, match="different dimensions"):
        units.convert(1.0, "deg", "m/s")


def test_shipped_map_loads_and_converts():
    cmap = load_channel_map("paper-car")
    assert cmap["yaw_rate"].sign == -1
    assert cmap.to_si("yaw_rate", [57.29577951308232])[0] == pytest.approx(-1.0)
    assert cmap.to_si("omega_fl", [60.0])[0] == pytest.approx(2 * math.pi)
    assert cmap.to_si("u", [36.0])[0] == pytest.approx(10.0)
    back = cmap.from_si("ay", cmap.to_si("ay", [0.3]))
    np.testing.assert_allclose(back, [0.3])


def test_steering_ratio_wheel_radius_scale_offset():
    ch = dict(SI_CHANNELS)
    ch["delta_fl"] = {"source": "sw", "unit": "deg", "steering_ratio": 15.0, "shared": True}
    ch["delta_fr"] = {"source": "sw", "unit": "deg", "steering_ratio": 15.0, "shared": True}
    ch["omega_fl"] = {"source": "v", "unit": "km/h", "wheel_radius": 0.3}
    ch["ax"] = {"source": "ax", "unit": "m/s^2", "scale": 2.0, "offset": 0.5}
    cmap = parse_channel_map({"channels": ch})
    assert cmap.to_si("delta_fl", [150.0])[0] == pytest.approx(math.radians(10.0))
    assert cmap.to_si("omega_fl", [36.0])[0] == pytest.approx(10.0 / 0.3)
    assert cmap.to_si("ax", [1.0])[0] == pytest.approx(2.5)
    assert cmap.from_si("ax", [2.5])[0] == pytest.approx(1.0)


def test_speed_wheel_speed_needs_a_radius():
    ch = dict(SI_CHANNELS, omega_fl={"source": "v", "unit": "km/h"})
    cmap = parse_channel_map({"channels": ch})
    with pytest.raises(ChannelMapError, match="wheel_radius"):
        cmap.to_si("omega_fl", [36.0])
    assert cmap.to_si("omega_fl", [36.0], wheel_radius=0.5)[0] == pytest.approx(20.0)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"omega_rr": None}, "not mapped: omega_rr"),
        ({"ax": {"source": "ax", "unit": "furlong"}}, "unknown unit 'furlong'"),
        ({"ax": {"expression": "a ** 2", "inputs": {"a": "x"}}}, "Pow not allowed"),
        ({"ax": {"expression": "open(a)", "inputs": {"a": "x"}}}, "only the functions"),
        ({"ax": {"expression": "a + b", "inputs": {"a": "x"}}}, "unknown name 'b'"),
        ({"ax": {"source": "ax", "unit": "g", "axes": "NED"}}, "axes must be one of"),
        ({"ax": {"source": "ax", "unit": "g", "quality": {"source": "q"}}}, "valid = "),
        ({"ax": {"source": "ax", "unit": "g", "sign_source": "s", "fine_source": "f"}}, "only one"),
        ({"omega_fl": {"source": "w", "unit": "deg"}}, "'omega_fl' is angular_velocity"),
        ({"ax": {"source": "ay", "unit": "m/s^2"}}, "duplicated mapping: source 'ay'"),
        ({"ax": {"source": "ax", "unit": "g", "gain": 2}}, "unknown key.*gain"),
        ({"speed": {"source": "v", "unit": "m/s"}}, "unknown contract column 'speed'"),
        ({"t": {"source": "time", "unit": "s"}}, "time comes from the log"),
        ({"ax": {"source": "ax", "unit": "g", "sign": 2}}, "sign must be 1 or -1"),
        ({"delta_fl": {"source": "d", "unit": "deg", "steering_ratio": 0}}, "positive"),
    ],
)
def test_map_errors_name_the_problem(change, match):
    ch = dict(SI_CHANNELS)
    for k, v in change.items():
        if v is None:
            ch.pop(k)
        else:
            ch[k] = v
    with pytest.raises(ChannelMapError, match=match):
        parse_channel_map({"channels": ch})


def test_duplicated_column_in_toml_is_named(tmp_path):
    p = tmp_path / "dup.toml"
    lines = ["[channels]"] + [
        f'{c} = {{ source = "{v["source"]}", unit = "{v["unit"]}" }}'
        for c, v in SI_CHANNELS.items()
    ]
    lines.append('ax = { source = "other", unit = "g" }')
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ChannelMapError, match="duplicated mapping for column.*ax"):
        load_channel_map(p)


def test_missing_map_file(tmp_path):
    with pytest.raises(ChannelMapError, match="not found"):
        load_channel_map(tmp_path / "nope.toml")


def test_to_si_and_from_si_are_inverse_for_any_entry():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=80, deadline=None)
    @given(
        unit=st.sampled_from(["rpm", "rad/s", "deg/s", "1/min", "km/h", "m/s", "mph"]),
        scale=st.floats(0.01, 100.0),
        offset=st.floats(-10.0, 10.0),
        sign=st.sampled_from([1, -1]),
        raw=st.floats(-1e4, 1e4),
    )
    def check(unit, scale, offset, sign, raw):
        entry = {"source": "w", "unit": unit, "scale": scale, "offset": offset, "sign": sign}
        if unit in ("km/h", "m/s", "mph"):
            entry["wheel_radius"] = 0.353
        cmap = parse_channel_map({"channels": dict(SI_CHANNELS, omega_fl=entry)})
        si = cmap.to_si("omega_fl", [raw])
        assert cmap.from_si("omega_fl", si)[0] == pytest.approx(raw, rel=1e-9, abs=1e-9)
        # the sign flips the contract value, never the magnitude
        flipped = dict(entry, sign=-sign)
        other = parse_channel_map({"channels": dict(SI_CHANNELS, omega_fl=flipped)})
        assert other.to_si("omega_fl", [raw])[0] == pytest.approx(-si[0])

    check()
