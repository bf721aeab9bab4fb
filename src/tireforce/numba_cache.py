"""Keep numba's on-disk cache honest.

numba's ``cache=True`` checks only the source file of the function it compiled, not the
modules it calls, so an edit of a callee would leave a stale compiled caller in place
(with another callee's state layout: wrong indices, not an error). This guard hashes a
package's kernel sources and drops its cached objects when any of them changed.
"""

from __future__ import annotations

import hashlib
from pathlib import Path


def invalidate_stale_cache(here: Path, sources) -> None:
    """Delete the numba cache files of package folder ``here`` when a source changed.

    Parameters
    ----------
    here : Path
        The package folder whose ``__pycache__`` holds the cache.
    sources : sequence of str
        Kernel source files, relative to ``here``, whose compiled code calls each other.
    """
    here = Path(here)
    digest = hashlib.sha256()
    for name in sources:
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
