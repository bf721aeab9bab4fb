"""Production-style DBCs (VW, Toyota, Ford, CAN FD multiplexed): the worked examples of
docs/io.md on logs encoded from a simulator run, against the simulator's SI original."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest
from _oem_styles import DBC, LOG_SUFFIX, SAS_ZERO_DEG, doc_map, write_dbc

from tireforce.contract import ESTIMATOR_INPUTS, WHEELS
from tireforce.io import load_input
from tireforce.io.can import (
    CanLogError,
    decode_frames,
    encode_samples,
    load_dbc,
    resolve_map,
    write_can_log,
)
from tireforce.io.dbc import DbcWarning
from tireforce.params import load_vehicle

STYLES = ("vw", "toyota", "ford", "fd_mux")
T_ORIGIN = 1765000000.0

#: Production DBCs from the opendbc wheel (MIT), used when it is installed: name -> the
#: style whose documented map fits its messages unchanged.
PRODUCTION = {
    "opendbc:vw_mqb": "vw",
    "opendbc:vw_pq": "vw_pq",
    "opendbc:hyundai_kia_generic": "hyundai_kia",
}
ALL = STYLES + tuple(PRODUCTION)


def _opendbc_file(name: str):
    try:
        import opendbc
    except ImportError:
        return None
    from pathlib import Path

    p = Path(opendbc.__file__).parent / "dbc" / f"{name.split(':', 1)[1]}.dbc"
    return p if p.is_file() else None


def _map_style(style: str) -> str:
    return PRODUCTION.get(style, style)


#: Injected faults: style -> (signal, value [DBC unit], t_from, t_to [s]) and the column
#: they must turn into NaN.
FAULTS = {
    "vw": [("ESP_02.ESP_QBit_Gierrate", 1.0, 1.0, 1.1, "yaw_rate")],
    "ford": [
        ("Yaw_Data_FD1.VehYaw_W_Actl", 65534 * 0.0002 - 6.5, 0.0, 0.1, "yaw_rate"),
        ("Accel_Data_FD1.VehLatAActl_D_Qf", 1.0, 2.0, 2.05, "ay"),
    ],
}


def _extra(style: str, df: pd.DataFrame) -> dict:
    style = _map_style(style)
    t = df["t"].to_numpy()
    extra = {}
    for sig, value, t0, t1, _ in FAULTS.get(style, []):
        extra[sig] = np.where((t >= t0 - 1e-9) & (t < t1 - 1e-9), value, np.nan)
    if style == "fd_mux":
        sw = 0.5 * (df["delta_fl"] + df["delta_fr"]).to_numpy() * 13.5
        extra["SAS11.SAS_Angle"] = np.degrees(sw) + SAS_ZERO_DEG
        extra["SAS_CAL.SAS_Zero"] = SAS_ZERO_DEG
    return extra


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


@pytest.fixture(scope="module")
def style_logs(tmp_path_factory, run_df, vehicle):
    """style -> (log path, DBC path): the fixture run encoded at the style's cycle times."""
    folder = tmp_path_factory.mktemp("oem")
    out = {}
    for style in ALL:
        dbc = write_dbc(style, folder) if style in STYLES else _opendbc_file(style)
        if dbc is None:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DbcWarning)
            frames = encode_samples(
                run_df,
                dbc,
                doc_map(_map_style(style)),
                vehicle=vehicle,
                t_origin=T_ORIGIN,
                extra=_extra(style, run_df),
                cycle_times=True,
            )
        suffix = LOG_SUFFIX.get(style, ".blf")
        out[style] = (write_can_log(frames, folder / f"{style.replace(':', '_')}{suffix}"), dbc)
    return out


def _logs_of(style_logs, style):
    if style not in style_logs:
        pytest.skip(f"{style}: the opendbc package is not installed")
    return style_logs[style]


def _read(style_logs, style, vehicle):
    log, dbc = _logs_of(style_logs, style)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DbcWarning)
        return load_input(
            log, dbc=dbc, channels=doc_map(_map_style(style)), vehicle=vehicle, raster=0.01
        )


def test_strict_cantools_rejects_and_lenient_load_warns(tmp_path):
    import cantools

    for style in ("vw", "toyota"):
        p = write_dbc(style, tmp_path)
        with pytest.raises(Exception, match="overlapping"):
            cantools.database.load_file(str(p), strict=True)
        with pytest.warns(DbcWarning, match="overlap"):
            db = load_dbc(p)
        assert len(db.messages) == 4
    p = write_dbc("fd_mux", tmp_path)
    with pytest.raises(Exception, match="Invalid syntax"):  # the comment without type
        cantools.database.load_file(str(p), strict=False)
    with pytest.warns(DbcWarning, match="non-strict"):
        db = load_dbc(p)
    from tireforce.io.dbc import dbc_warnings

    notes = " ".join(dbc_warnings(db))
    assert "read as an extended (29-bit) id" in notes and "comment without object type" in notes
    m = db.get_message_by_name("SAS_CAL")
    assert m.is_extended_frame and m.frame_id == 417726464


def test_mapped_overlapping_signal_is_an_error(tmp_path):
    p = write_dbc("vw", tmp_path)
    cmap = doc_map("vw")
    cmap["channels"]["torque_fl"] = {"source": "Motor_Unused.Indiziertes_Istmoment", "unit": "Nm"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DbcWarning)
        db = load_dbc(p)
    with pytest.raises(CanLogError, match="Indiziertes_Istmoment and Timeout_Bremsenbotschaft"):
        resolve_map(db, cmap)


def test_unknown_dbc_unit_needs_the_map_unit(tmp_path):
    p = write_dbc("fd_mux", tmp_path)
    cmap = doc_map("fd_mux")
    del cmap["channels"]["u"]["unit"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DbcWarning)
        db = load_dbc(p)
    with pytest.raises(CanLogError, match="'km/h or MPH', a unit tireforce.units does not know"):
        resolve_map(db, cmap)
    cmap["channels"]["u"]["unit"] = "m/s"  # contradicts nothing known: explicit wins
    resolved, _ = resolve_map(db, cmap)
    assert resolved["u"].unit == "m/s"
    cmap["channels"]["omega_fl"]["unit"] = "rpm"  # contradicts the DBC's km/h
    with pytest.raises(CanLogError, match="gives 'WHL_SPD_FL' in 'km/h'.*says 'rpm'"):
        resolve_map(db, cmap)


@pytest.mark.parametrize("style", STYLES)
def test_vectorised_decode_equals_cantools(tmp_path, style):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DbcWarning)
        db = load_dbc(write_dbc(style, tmp_path))
    from tireforce.io.dbc import layout_problems

    broken = layout_problems(db)  # cantools cannot decode overlapping signals
    rng = np.random.default_rng(3)
    for m in (m for m in db.messages if m.name not in broken):
        data = rng.integers(0, 256, size=(64, m.length), dtype=np.uint8)
        if m.is_multiplexed():
            data[:, 0] = data[:, 0] % 2  # multiplexer values the DBC defines
        fields = decode_frames(m, data, m.signals)
        for i in range(len(data)):
            ref = m.decode(bytes(data[i]), decode_choices=False)
            for s in m.signals:
                _, phys, here = fields[s.name]
                assert here[i] == (s.name in ref), (m.name, s.name)
                if here[i]:
                    assert phys[i] == pytest.approx(float(ref[s.name]), rel=1e-12, abs=1e-12)


def _quantum(cmap, sources, col: str, radius: float) -> float:
    """Half a DBC step of a column, in SI."""
    spec = cmap[col]
    name = spec.inputs.get("fine", spec.source)
    step = abs(float(sources[name][1].scale))
    return 0.5 * step * abs(spec._factor(radius))


@pytest.mark.parametrize("style", ALL)
def test_every_column_within_quantisation_and_one_cycle(style_logs, style, run_df, vehicle):
    df, meta = _read(style_logs, style, vehicle)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DbcWarning)
        cmap, sources = resolve_map(load_dbc(style_logs[style][1]), doc_map(_map_style(style)))
    orig = run_df.set_index(np.round(run_df["t"], 6))
    rows = orig.loc[np.round(df["t"], 6)]
    assert len(df) >= len(run_df) - 12
    expected_nan = {}
    for _, _, t0, t1, col in FAULTS.get(_map_style(style), []):
        t = df["t"].to_numpy()
        expected_nan[col] = expected_nan.get(col, False) | ((t >= t0 - 1e-6) & (t < t1 - 1e-6))
    for col in cmap.columns:
        spec = cmap[col]
        truth = rows[col].to_numpy()
        if spec.shared:  # one steering-wheel angle for both wheels: their mean was sent
            truth = 0.5 * (rows["delta_fl"] + rows["delta_fr"]).to_numpy()
        got = df[col].to_numpy()
        nan = expected_nan.get(col, np.zeros(len(df), dtype=bool))
        np.testing.assert_array_equal(np.isnan(got), nan, err_msg=f"{style} {col}")
        period = meta["channels"][col]["period_s"]
        lag = max(int(round(period / 0.01)) - 1, 0)  # held for up to one cycle
        full = (
            run_df[col].to_numpy()
            if not spec.shared
            else 0.5 * (run_df["delta_fl"] + run_df["delta_fr"]).to_numpy()
        )
        k = np.searchsorted(np.round(run_df["t"].to_numpy(), 6), np.round(df["t"].to_numpy(), 6))
        hold = np.zeros(len(df))
        for j in range(1, lag + 1):
            hold = np.maximum(hold, np.abs(full[k] - full[np.maximum(k - j, 0)]))
        bound = _quantum(cmap, sources, col, vehicle.wheel_radius) * 1.001 + 1e-12 + hold
        err = np.abs(got - truth)
        assert np.all(err[~nan] <= bound[~nan]), (
            style,
            col,
            float(np.max(err[~nan] - bound[~nan])),
        )
    if style == "fd_mux":
        st = meta["channels"]["yaw_rate"]
        assert st["invalid_samples"] == 0  # frames of mux 0 are not yaw-rate samples
        assert st["period_s"] == pytest.approx(0.02) and st["max_age_s"] == pytest.approx(0.06)
    if style == "ford":
        assert df["t"].iloc[0] == pytest.approx(0.1)  # the start-up sentinel is not a value
        assert meta["channels"]["ay"]["flagged_samples"] == 5


@pytest.fixture(scope="module")
def estimator():
    pipeline = pytest.importorskip("tireforce.pipeline")
    simulator = pytest.importorskip("tireforce.simulator")
    run = simulator.simulate("paper-sim", seed=1, duration=8.0).data  # a training run
    config = pipeline.EstimatorConfig(use_torque=False)  # production logs carry no hub torques
    return pipeline.OnlineEstimator(config=config).fit([run])


def agreement(est_log: pd.DataFrame, est_ref: pd.DataFrame, static_fz) -> dict[str, float]:
    """Worst per-wheel NRMS of Fy and Fz, and worst Fx RMS as a share of the static load."""
    out = {}
    for d in ("fy", "fz"):
        out[d] = max(
            math.sqrt(np.mean((est_log[f"{d}_{w}"] - est_ref[f"{d}_{w}"]) ** 2))
            / np.max(np.abs(est_ref[f"{d}_{w}"]))
            for w in WHEELS
        )
    out["fx"] = max(
        math.sqrt(np.mean((est_log[f"fx_{w}"] - est_ref[f"fx_{w}"]) ** 2)) / static_fz[i]
        for i, w in enumerate(WHEELS)
    )
    return out


# the fd_mux log's Fy was a strict xfail at 2.04 % (goal 2 %, the yaw acceleration I_z r' its
# quantisation-sensitive term) until the merges of the two-model yaw-acceleration filter
# (observers/rate_filter.py) and the sideslip friction state; it passes since
@pytest.mark.parametrize("style", ALL)
def test_estimates_from_the_log_agree_with_the_si_original(
    style_logs, style, run_df, vehicle, estimator
):
    from tireforce.physics import static_loads

    df, _ = _read(style_logs, style, vehicle)
    t0 = df["t"].iloc[0]
    ref_in = run_df[run_df["t"] >= t0 - 1e-9].reset_index(drop=True)
    cols = [c for c in ESTIMATOR_INPUTS if c in df.columns]
    est_log = estimator.predict(df[cols].reset_index(drop=True))
    est_ref = estimator.predict(ref_in[cols])
    n = min(len(est_log), len(est_ref))
    np.testing.assert_allclose(est_log["t"][:n], est_ref["t"][:n], atol=1e-6)  # BLF time stamps
    score = agreement(est_log[:n], est_ref[:n], np.ravel(static_loads(vehicle)))
    print(style, {k: f"{v:.4f}" for k, v in score.items()})
    assert score["fy"] <= 0.02 and score["fz"] <= 0.02, (style, score)
    assert score["fx"] <= 0.01, (style, score)


def test_estimate_cli_takes_raster(style_logs, tmp_path, vehicle, estimator):
    from typer.testing import CliRunner

    from tireforce.cli import app

    model = tmp_path / "model"
    estimator.save(model)
    log, dbc = style_logs["vw"]
    toml = tmp_path / "vw.toml"
    import re

    from _oem_styles import DOCS

    toml.write_text(re.search(r"<!-- style: vw -->\s*```toml\n(.*?)```", DOCS.read_text(), re.S)[1])
    out = tmp_path / "e.parquet"
    args = ["estimate", "--model", str(model), "--input", str(log), "--dbc", str(dbc)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DbcWarning)
        res = CliRunner().invoke(
            app, [*args, "--channels", str(toml), "--raster", "0.02", "--out", str(out)]
        )
    assert res.exit_code == 0, res.output
    e = pd.read_parquet(out)
    assert np.median(np.diff(e["t"])) == pytest.approx(0.02)


def test_opendbc_production_files_load_and_decode():
    """Optional: real production DBCs from the opendbc wheel (MIT), when installed."""
    opendbc = pytest.importorskip("opendbc")
    from pathlib import Path

    folder = Path(opendbc.__file__).parent / "dbc"
    names = [
        "toyota_2017_ref_pt",
        "vw_pq",
        "vw_mqb",
        "hyundai_kia_generic",
        "ford_fusion_2018_pt",
        "acura_ilx_2016_nidec",
    ]
    rng = np.random.default_rng(0)
    for name in names:
        p = folder / f"{name}.dbc"
        if not p.is_file():
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DbcWarning)
            db = load_dbc(p)
        assert len(db.messages) > 10, name
        for m in db.messages[:40]:
            data = rng.integers(0, 256, size=(8, m.length), dtype=np.uint8)
            fields = decode_frames(m, data, m.signals)
            for i in range(len(data)):
                try:
                    ref = m.decode(bytes(data[i]), decode_choices=False)
                except Exception:
                    continue
                for s in m.signals:
                    if s.name in ref:
                        assert fields[s.name][1][i] == pytest.approx(float(ref[s.name]))


def test_dbc_texts_are_small():
    assert all(len(t) < 4000 for t in DBC.values())


@pytest.mark.parametrize("style", STYLES)
def test_live_node_assembles_the_same_samples_as_the_log_reader(
    style_logs, style, vehicle, vchannel
):
    import can
    from _io_synth import PhysicsStepper

    from tireforce.io.live import LiveNode

    class Recorder(PhysicsStepper):
        def reset(self):
            super().reset()
            self.samples = []

        def step(self, sample):
            self.samples.append(dict(sample))
            return super().step(sample)

    log, dbc = style_logs[style]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DbcWarning)
        df, _ = load_input(log, dbc=dbc, channels=doc_map(style), vehicle=vehicle)
        with can.Bus(interface="virtual", channel=vchannel) as bus:
            rec = Recorder()
            node = LiveNode(rec, bus, dbc, doc_map(style), vehicle=vehicle)
            for msg in can.LogReader(str(log)):
                node.feed(msg)
            node.flush()
    live = pd.DataFrame(rec.samples)
    assert len(live) == len(df)
    cols = [c for c in ESTIMATOR_INPUTS if c in df.columns]
    np.testing.assert_allclose(live["t"], df["t"], atol=1e-9)
    np.testing.assert_allclose(live[cols].to_numpy(), df[cols].to_numpy(), rtol=0, atol=1e-12)


def test_a_stale_secondary_input_invalidates_the_column(style_logs, tmp_path, vehicle, vchannel):
    """The calibration signal of the fd_mux steering angle (another message, 100 ms) stops
    at t = 2 s: the angle is NaN once it is older than 3 of its periods, offline and live."""
    import can

    from tireforce.io.live import LiveNode

    log, dbc = style_logs["fd_mux"]
    frames = list(can.LogReader(str(log)))
    t0 = frames[0].timestamp
    cal = 417726464
    kept = [m for m in frames if not (m.arbitration_id == cal and m.timestamp - t0 > 2.0 + 1e-6)]
    cut = write_can_log(kept, tmp_path / "cut.blf")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DbcWarning)
        df, meta = load_input(cut, dbc=dbc, channels=doc_map("fd_mux"), vehicle=vehicle)
        with can.Bus(interface="virtual", channel=vchannel) as bus:
            from _io_synth import PhysicsStepper

            samples = []

            class Rec(PhysicsStepper):
                def step(self, sample):
                    samples.append(dict(sample))
                    return super().step(sample)

            node = LiveNode(Rec(), bus, dbc, doc_map("fd_mux"), vehicle=vehicle)
            for msg in can.LogReader(str(cut)):
                node.feed(msg)
            node.flush()
    t = df["t"].to_numpy()
    nan = df["delta_fl"].isna().to_numpy()
    np.testing.assert_array_equal(nan, t > 2.0 + 0.3 + 1e-6)
    assert meta["channels"]["delta_fl"]["flagged_samples"] > 0
    live = pd.DataFrame(samples)
    np.testing.assert_array_equal(live["delta_fl"].isna().to_numpy(), nan)


def test_convert_cli_reports_dbc_notes_and_invalid_samples(style_logs, tmp_path):
    import re

    from _oem_styles import DOCS
    from typer.testing import CliRunner

    from tireforce.cli import app

    log, dbc = style_logs["vw"]
    toml = tmp_path / "vw.toml"
    text = re.search(r"<!-- style: vw -->\s*```toml\n(.*?)```", DOCS.read_text(), re.S)[1]
    toml.write_text(text.replace("[map]\n", "[map]\nwheel_radius = 0.353\n"))
    out = tmp_path / "vw.parquet"
    args = ["convert", "--input", str(log), "--dbc", str(dbc), "--channels", str(toml)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DbcWarning)
        res = CliRunner().invoke(app, [*args, "--raster", "0.01", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "DBC loaded non-strict (1 note(s)" in res.output
    assert "Timeout_Bremsenbotschaft and Indiziertes_Istmoment overlap" in res.output
    assert "yaw_rate: 5 sample(s) invalid (sentinel or quality signal), NaN" in res.output
    back = pd.read_parquet(out)
    assert np.median(np.diff(back["t"])) == pytest.approx(0.01)
