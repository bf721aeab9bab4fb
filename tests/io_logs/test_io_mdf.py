"""MDF4: round trips through a channel map, units, multi-rate groups, duplicate channels,
and estimates written back with units and comments."""

from __future__ import annotations

import tomllib

import numpy as np
import pandas as pd
import pytest
from asammdf import MDF, Signal

from tireforce.errors import OutputExistsError
from tireforce.io import load_input
from tireforce.io.channels import parse_channel_map
from tireforce.io.mdf import MdfError, read_mdf, write_mdf

SENSORS = ["ax", "ay", "yaw_rate", "delta_fl", "delta_fr"] + [
    f"omega_{w}" for w in ("fl", "fr", "rl", "rr")
]
SI_UNITS = {
    "ax": "m/s^2",
    "ay": "m/s^2",
    "yaw_rate": "rad/s",
    "delta_fl": "rad",
    "delta_fr": "rad",
    "u": "m/s",
    **{f"omega_{w}": "rad/s" for w in ("fl", "fr", "rl", "rr")},
}


def si_map():
    return parse_channel_map(
        {"channels": {c: {"source": c, "unit": u} for c, u in SI_UNITS.items()}}
    )


def vendor_map():
    """km/h, deg and rpm, a steering-wheel-free road-wheel angle, SAE yaw sign."""
    ch = {
        "ax": {"source": "AccX", "unit": "g"},
        "ay": {"source": "AccY", "unit": "g"},
        "yaw_rate": {"source": "YawRate", "unit": "deg/s", "sign": -1},
        "delta_fl": {"source": "WhlAngFL", "unit": "deg"},
        "delta_fr": {"source": "WhlAngFR", "unit": "deg"},
        "u": {"source": "VehSpd", "unit": "km/h"},
        **{
            f"omega_{w}": {"source": f"WhlSpd{w.upper()}", "unit": "rpm"}
            for w in ("fl", "fr", "rl", "rr")
        },
    }
    return parse_channel_map({"channels": ch})


def test_round_trip_si_in_several_groups(tmp_path, run_df):
    groups = {
        "IMU": (["ax", "ay", "yaw_rate"], 1),
        "WSS": (SENSORS[5:], 1),
        "STEER": (["delta_fl", "delta_fr"], 1),
        "GPS": (["u"], 1),
    }
    p = write_mdf(run_df, tmp_path / "si.mf4", channels=si_map(), groups=groups)
    df, meta = load_input(p, channels=si_map())
    assert len(df) == len(run_df)
    np.testing.assert_allclose(df["t"], run_df["t"], atol=1e-9)
    for c in SI_UNITS:
        np.testing.assert_allclose(df[c], run_df[c], rtol=0, atol=1e-12, err_msg=c)
    assert meta["raster_s"] == pytest.approx(0.01)
    assert meta["original_names"]["u"] == "u [group 3]"


def test_vendor_units_give_the_same_contract_data(tmp_path, run_df):
    p_si = write_mdf(run_df, tmp_path / "si.mf4", channels=si_map())
    p_v = write_mdf(run_df, tmp_path / "vendor.mf4", channels=vendor_map())
    with MDF(p_v) as m:  # the file really is in vendor units
        assert m.get("WhlSpdFL").unit == "rpm"
        np.testing.assert_allclose(m.get("WhlSpdFL").samples, run_df["omega_fl"] * 60 / (2 * np.pi))
        np.testing.assert_allclose(m.get("YawRate").samples, -np.degrees(run_df["yaw_rate"]))
    a, _ = load_input(p_si, channels=si_map())
    b, _ = load_input(p_v, channels=vendor_map())
    cols = list(SI_UNITS)
    np.testing.assert_allclose(a[cols].to_numpy(), b[cols].to_numpy(), rtol=1e-12, atol=1e-12)


def test_multi_rate_hold_and_linear(tmp_path, run_df):
    groups = {"fast": (SENSORS, 1), "slow": (["u"], 10)}
    p = write_mdf(run_df, tmp_path / "mr.mf4", channels=si_map(), groups=groups)
    df, meta = read_mdf(p, si_map())
    t, u = run_df["t"].to_numpy(), run_df["u"].to_numpy()
    # causal hold: the newest 10 Hz sample at or before each 100 Hz row
    k = (np.arange(len(t)) // 10) * 10
    np.testing.assert_allclose(df["u"], u[k], atol=1e-12)
    np.testing.assert_allclose(df["age_u"], t - t[k], atol=1e-9)
    assert meta["channels"]["u"]["period_s"] == pytest.approx(0.1)
    lin, _ = read_mdf(p, si_map(), resample="linear")
    inside = t <= t[k[-1]]
    np.testing.assert_allclose(lin["u"][inside], np.interp(t[inside], t[::10], u[::10]), atol=1e-9)


def test_channel_in_two_groups_is_explicit(data_dir):
    text = (data_dir / "drive-mf4.toml").read_text()
    data = tomllib.loads(text)
    del data["channels"]["u"]["group"]
    with pytest.raises(MdfError, match=r"'VehSpd' occurs in several groups: 3 \(GPS 10 Hz\), 4"):
        load_input(data_dir / "drive.mf4", channels=data)
    data["channels"]["u"]["group"] = 4
    df, meta = load_input(data_dir / "drive.mf4", channels=data)
    assert meta["channels"]["u"]["period_s"] == pytest.approx(0.01)
    data["channels"]["u"]["group"] = "GPS 10 Hz"
    df, meta = load_input(data_dir / "drive.mf4", channels=data)
    assert meta["channels"]["u"]["period_s"] == pytest.approx(0.1)
    data["channels"]["u"]["group"] = 0
    with pytest.raises(MdfError, match="not in group 0"):
        load_input(data_dir / "drive.mf4", channels=data)


def test_fixture_mf4_matches_the_original(data_dir):
    orig = pd.read_parquet(data_dir / "drive.parquet")
    df, meta = load_input(data_dir / "drive.mf4", channels=data_dir / "drive-mf4.toml")
    assert len(df) == len(orig)
    for c in ("ax", "ay", "yaw_rate", "omega_fl", "omega_rr", "torque_fl"):
        np.testing.assert_allclose(df[c], orig[c], atol=1e-9, err_msg=c)
    # 50 Hz steering held on the 100 Hz raster
    np.testing.assert_allclose(df["delta_fl"][::2], orig["delta_fl"][::2], atol=1e-12)
    assert meta["file_units"]["omega_fl"] == "rpm"
    assert meta["nan_counts"] == {}


def test_missing_channel_and_unit_contradiction(tmp_path, run_df):
    p = write_mdf(run_df, tmp_path / "v.mf4", channels=vendor_map())
    ch = {c: {"source": s.source, "unit": s.unit} for c, s in vendor_map().entries.items()}
    ch["ax"] = {"source": "AccX", "unit": "m/s^2"}  # the file says g
    with pytest.raises(MdfError, match="file gives 'AccX' in 'g', the channel map says"):
        read_mdf(p, parse_channel_map({"channels": ch}))
    ch["ax"] = {"source": "AccXX", "unit": "g"}
    with pytest.raises(MdfError, match="channel 'AccXX' is not in the file"):
        read_mdf(p, parse_channel_map({"channels": ch}))


def test_non_numeric_channel_is_an_error(tmp_path, run_df):
    p = tmp_path / "s.mf4"
    t = run_df["t"].to_numpy()
    m = MDF(version="4.10")
    sigs = [
        Signal(run_df[c].to_numpy(), t, name=c, unit=u) for c, u in SI_UNITS.items() if c != "ax"
    ]
    sigs.append(Signal(np.array([b"x"] * len(t)), t, name="ax", encoding="latin-1"))
    m.append(sigs)
    m.save(p, overwrite=True)
    m.close()
    with pytest.raises(MdfError, match="'ax'.*not numeric"):
        read_mdf(p, si_map())


def test_write_estimates_with_units_comments_and_road_type(tmp_path):
    est = pd.DataFrame(
        {
            "t": [0.0, 0.01, 0.02],
            "mu": [0.8, 0.8, 0.3],
            "road_type": ["dry_asphalt", "dry_asphalt", "ice"],
            "fz_fl": [4000.0, 4010.0, 3990.0],
            "ltr": [0.0, 0.1, -0.1],
            "valid": [True, True, False],
        }
    )
    p = write_mdf(est, tmp_path / "est.mf4")
    with MDF(p) as m:
        assert m.get("fz_fl").unit == "N"
        assert "vertical tire load" in m.get("fz_fl").comment
        assert list(m.get("road_type").samples) == [b"dry_asphalt", b"dry_asphalt", b"ice"]
        np.testing.assert_array_equal(m.get("valid").samples, [1, 1, 0])
        np.testing.assert_allclose(m.get("mu").timestamps, est["t"])
    with pytest.raises(OutputExistsError):
        write_mdf(est, p)
    assert write_mdf(est, p, force=True) == p


def test_combined_entries_units_from_the_file_and_quality(tmp_path, run_df):
    """An MF4 with a sign-magnitude yaw rate, a quality channel, units read from the file
    ("Deg", "Unit_KiloMeterPerHour") and a unit the table does not know."""
    t = run_df["t"].to_numpy()
    yaw_deg = np.degrees(run_df["yaw_rate"].to_numpy())
    bad = (t >= 1.0) & (t < 1.2)
    r = 0.353
    sig = [
        Signal(run_df["ax"].to_numpy(), t, name="AX", unit="m/s²"),
        Signal(run_df["ay"].to_numpy(), t, name="AY", unit="m/s²"),
        Signal(np.abs(yaw_deg), t, name="YawMag", unit="deg/sec"),
        Signal((yaw_deg < 0).astype(np.uint8), t, name="YawSign", unit=""),
        Signal(np.where(bad, 0, 3).astype(np.uint8), t, name="YawQf", unit=""),
        Signal(np.degrees(run_df["delta_fl"].to_numpy()), t, name="DFL", unit="Deg"),
        Signal(np.degrees(run_df["delta_fr"].to_numpy()), t, name="DFR", unit="km/h or deg"),
    ] + [
        Signal(
            run_df[f"omega_{w}"].to_numpy() * r * 3.6, t, name=f"V{w}", unit="Unit_KiloMeterPerHour"
        )
        for w in ("fl", "fr", "rl", "rr")
    ]
    mdf = MDF(version="4.10")
    mdf.append(sig, comment="all")
    p = tmp_path / "c.mf4"
    mdf.save(str(p))
    mdf.close()
    ch = {
        "ax": {"source": "AX"},
        "ay": {"source": "AY"},
        "yaw_rate": {
            "source": "YawMag",
            "sign_source": "YawSign",
            "quality": {"source": "YawQf", "valid": [3]},
        },
        "delta_fl": {"source": "DFL"},
        "delta_fr": {"source": "DFR", "unit": "deg"},  # the file's unit is not in the table
        **{f"omega_{w}": {"source": f"V{w}", "wheel_radius": r} for w in ("fl", "fr", "rl", "rr")},
    }
    df, meta = load_input(p, channels={"channels": ch}, check_units=False)
    ok = ~bad
    np.testing.assert_allclose(df["yaw_rate"][ok], run_df["yaw_rate"][ok], rtol=1e-12, atol=1e-15)
    assert (
        df["yaw_rate"][bad].isna().all() and meta["channels"]["yaw_rate"]["flagged_samples"] == 20
    )
    np.testing.assert_allclose(df["omega_rr"], run_df["omega_rr"], rtol=1e-12)
    np.testing.assert_allclose(df["delta_fr"], run_df["delta_fr"], rtol=1e-12, atol=1e-15)
    assert (
        meta["units"]["delta_fl"] == "Deg" and meta["units"]["omega_fl"] == "Unit_KiloMeterPerHour"
    )
    del ch["delta_fr"]["unit"]
    with pytest.raises(MdfError, match="'km/h or deg', a unit tireforce.units does not know"):
        load_input(p, channels={"channels": ch})
