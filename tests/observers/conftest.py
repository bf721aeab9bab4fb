"""Simulator runs shared by the observer tests (simulated once per session, a few seconds)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from tireforce.params import load_vehicle
from tireforce.simulator import Scenario, get_scenario, simulate

from ._helpers import OTHER_CAR


@pytest.fixture(scope="session")
def vehicles():
    base = load_vehicle()
    return {"table4": base, "other": base.replace(name="other", **OTHER_CAR)}


@pytest.fixture(scope="session")
def runs(vehicles):
    """Named runs: (vehicle key, scenario, rate) -> contract DataFrame."""
    out = {}
    specs = [
        ("table4", "iso3888-2", 100.0, 12.0),
        ("table4", "brake-in-turn", 100.0, 12.0),
        ("other", "brake-in-turn", 100.0, 12.0),
        ("other", "iso7401-sine", 100.0, 12.0),
        ("table4", "iso7401-sine", 50.0, 12.0),
        ("table4", "iso7401-sine", 100.0, 12.0),
        ("table4", "iso7401-sine", 200.0, 12.0),
    ]
    for veh_key, name, rate, dur in specs:
        sc = replace(get_scenario(name), output_rate=rate)
        out[(veh_key, name, rate)] = simulate(
            sc, vehicle=vehicles[veh_key], seed=3, duration=dur
        ).data
    straight = Scenario(name="straight-cruise", duration=20.0, speed_kmh=80.0)
    out[("table4", "straight", 100.0)] = simulate(straight, vehicle=vehicles["table4"], seed=4).data
    return out
