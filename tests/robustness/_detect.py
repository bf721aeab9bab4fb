"""Shared helpers of the input-guard tests: the detectors over a contract frame, and the
batch == sample-by-sample check."""

from __future__ import annotations

import numpy as np

from tireforce.conditioning.conditioner import Conditioner
from tireforce.sensors.detectors import FaultDetector
from tireforce.sensors.guard import CHANNELS


def detect(df):
    """The fault detectors over ``df``: (t, flags, usable, corrected readings)."""
    Z, T, present = Conditioner.sensor_arrays(df)
    pres = np.array([c in present for c in CHANNELS])
    ok = np.isfinite(Z) & pres
    flags = FaultDetector().run(Z, T, ok, pres)
    return T, flags, ok, Z


def assert_batch_equals_step(df):
    """``FaultDetector.run`` over ``df`` equals its ``step`` sample by sample (flags, usable
    channels and corrected readings to 1e-9)."""
    Z, T, present = Conditioner.sensor_arrays(df)
    pres = np.array([c in present for c in CHANNELS])
    ok_b = np.isfinite(Z) & pres
    Zb = Z.copy()
    flags_b = FaultDetector().run(Zb, T, ok_b, pres)
    det = FaultDetector()
    for i in range(len(T)):
        ok = np.isfinite(Z[i]) & pres
        z = Z[i].copy()
        assert det.step(z, T[i], ok, pres) == flags_b[i]
        np.testing.assert_array_equal(ok, ok_b[i])
        np.testing.assert_allclose(z, Zb[i], rtol=0, atol=1e-9)
