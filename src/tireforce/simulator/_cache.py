"""Keep numba's on-disk cache honest.

numba's ``cache=True`` checks only the source file of the function it compiled, not the
modules it calls, so an edit of ``tire.py`` would leave a stale compiled ``integrate`` in
place. This guard hashes all kernel sources and drops the cached objects when they change.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

KERNEL_SOURCES = ("brush.py", "tire.py", "vehicle.py", "driver.py", "integrator.py")


def invalidate_stale_cache() -> None:
    """Delete this package's numba cache files when any kernel source changed."""
    here = Path(__file__).parent
    digest = hashlib.sha256()
    for name in KERNEL_SOURCES:
        try:
            digest.update((here / name).read_bytes())
        except OSError:
            return
    cache = here / "__pycache__"
    stamp = cache / "numba-kernel.sha256"
    try:
        if stamp.is_file() and stamp.read_text() == digest.hexdigest():
            return
        cache.mkdir(exist_ok=True)
        for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
            f.unlink(missing_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:  # read-only install or a concurrent clean-up: numba recompiles if needed
        pass
