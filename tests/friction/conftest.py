"""Fixtures of the friction tests."""

from __future__ import annotations

import pytest

from tireforce.params import load_vehicle


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle()
