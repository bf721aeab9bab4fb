"""Keep numba's on-disk cache honest.

numba's ``cache=True`` checks only the source file of the function it compiled, not the
modules it calls, so an edit of ``tire.py`` would leave a stale compiled ``integrate`` in
place. This guard hashes all kernel sources and drops the cached objects when they change.
"""

from __future__ import annotations

from pathlib import Path

from tireforce.numba_cache import invalidate_stale_cache as _invalidate

KERNEL_SOURCES = ("brush.py", "tire.py", "vehicle.py", "driver.py", "integrator.py")


def invalidate_stale_cache() -> None:
    """Delete this package's numba cache files when any kernel source changed."""
    _invalidate(Path(__file__).parent, KERNEL_SOURCES)
