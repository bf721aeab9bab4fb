"""Simulator runs for the friction tests, cached per process."""

from __future__ import annotations

import sys
from functools import lru_cache
from pathlib import Path

# the input builders live in benchmarks/friction_inputs.py (shared with the benchmark)
_ROOT = str(Path(__file__).resolve().parents[2])
if _ROOT not in sys.path:
    sys.path.insert(0, _ROOT)

from tireforce.params import load_vehicle  # noqa: E402
from tireforce.simulator import simulate  # noqa: E402


@lru_cache(maxsize=8)
def sim(name: str, seed: int = 3):
    """Contract frame of a shipped scenario (Table 4 car)."""
    return simulate(name, vehicle=load_vehicle(), seed=seed).data
