"""Keep numba's on-disk cache honest.

numba's ``cache=True`` checks only the source file of the function it compiled, not the
modules of the kernels it calls (their compiled code is linked into the caller's cached
object, inlined or not), so an edit of a callee would leave a stale compiled caller in
place (with another callee's state layout: wrong indices, not an error). This guard hashes every kernel source of the package (each module that uses numba)
on ``import tireforce`` and drops all cached objects, the generated stage chains'
(:mod:`tireforce.chain`) included, when any of them changed.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

#: The stamp file of the package's kernel sources, under the package's ``__pycache__``.
STAMP_NAME = "numba-kernels.sha256"


def kernel_sources(root: Path) -> list[Path]:
    """The package's modules that use numba, in a fixed order (``__pycache__`` excluded)."""
    out = []
    for path in sorted(Path(root).rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        try:
            if b"numba" in path.read_bytes():
                out.append(path)
        except OSError:
            continue
    return out


def sources_digest(root: Path) -> str:
    """SHA-256 over the relative paths and contents of :func:`kernel_sources`."""
    root = Path(root)
    digest = hashlib.sha256()
    for path in kernel_sources(root):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def invalidate_stale_cache(root: Path) -> bool:
    """Delete every numba cache file under package folder ``root`` when a source changed.

    Parameters
    ----------
    root : Path
        The package folder (its ``__pycache__`` folders hold numba's ``.nbi``/``.nbc``).

    Returns
    -------
    bool
        Whether cache files were dropped (the sources changed since the last stamp).
    """
    root = Path(root)
    stamp = root / "__pycache__" / STAMP_NAME
    try:
        digest = sources_digest(root)
        if stamp.is_file() and stamp.read_text() == digest:
            return False
        for pattern in ("*.nbi", "*.nbc"):
            for f in root.rglob(pattern):
                if "__pycache__" in f.parts:
                    f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
        return True
    except OSError:  # read-only install or a concurrent clean-up: numba recompiles if needed
        return False
