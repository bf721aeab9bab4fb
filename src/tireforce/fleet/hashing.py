"""Content hashes of logs and models: what makes a rerun skip a log already estimated.

A log is done for a model when its estimates were written from a file with the same
SHA-256 of its bytes by a model directory with the same hash; anything else is estimated
(again).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

#: Files of a model directory that do not change what the model estimates.
_NOT_HASHED = frozenset({"history.json"})


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex).

    Parameters
    ----------
    path : str or Path
        Any readable file.

    Returns
    -------
    str
        64 hex digits.
    """
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def model_files(model_dir: str | Path) -> dict[str, bytes]:
    """The files of a model directory that define its estimates, by relative POSIX path.

    Parameters
    ----------
    model_dir : str or Path
        A directory written by ``OnlineEstimator.save`` (``manifest.json`` + ``modules/``).

    Returns
    -------
    dict
        Relative path -> file bytes, sorted by path; the training history is left out.
    """
    from tireforce.errors import ModelFileError

    root = Path(model_dir)
    if not (root / "manifest.json").is_file():
        raise ModelFileError(f"{root}: not a tireforce model directory (no manifest.json)")
    files = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if p.is_file() and rel not in _NOT_HASHED:
            files[rel] = p.read_bytes()
    return files


def digest_of_files(files: dict[str, bytes]) -> str:
    """SHA-256 over (path, length, bytes) of each file in path order (hex)."""
    h = hashlib.sha256()
    for rel in sorted(files):
        data = files[rel]
        h.update(rel.encode())
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()


def model_digest(model_dir: str | Path) -> str:
    """Hash of a model directory: :func:`digest_of_files` of :func:`model_files`."""
    return digest_of_files(model_files(model_dir))
