"""The package-wide numba cache guard drops stale compiled kernels (numba_cache.py)."""

from tireforce.numba_cache import STAMP_NAME, invalidate_stale_cache, kernel_sources


def _package(tmp_path):
    root = tmp_path / "pkg"
    (root / "sub" / "__pycache__").mkdir(parents=True)
    (root / "__pycache__").mkdir()
    (root / "kern.py").write_text("from numba import njit\n")
    (root / "sub" / "callee.py").write_text("import numba\nX = 1\n")
    (root / "plain.py").write_text("X = 1\n")
    return root


def _cached(root):
    f = root / "sub" / "__pycache__" / "callee.f-1.py311.nbi"
    f.write_bytes(b"x")
    return f


def test_only_numba_modules_are_kernel_sources(tmp_path):
    root = _package(tmp_path)
    names = [p.name for p in kernel_sources(root)]
    assert names == ["kern.py", "callee.py"]


def test_a_callee_edit_drops_the_callers_cache(tmp_path):
    root = _package(tmp_path)
    assert invalidate_stale_cache(root)  # no stamp yet: dropped and stamped
    assert (root / "__pycache__" / STAMP_NAME).is_file()
    f = _cached(root)
    assert not invalidate_stale_cache(root)  # unchanged: the cache is kept
    assert f.exists()
    (root / "plain.py").write_text("X = 2\n")  # no numba in it: no effect
    assert not invalidate_stale_cache(root) and f.exists()
    (root / "sub" / "callee.py").write_text("import numba\nX = 2\n")
    assert invalidate_stale_cache(root)
    assert not f.exists()


def test_a_missing_folder_is_no_error_and_creates_nothing(tmp_path):
    assert invalidate_stale_cache(tmp_path / "absent") is False
    assert not (tmp_path / "absent").exists()
