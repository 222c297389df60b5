"""Cached kernels are dropped when any kernel source changes (numba alone only notices
changes to a kernel's own file, not to helpers it inlines from other modules)."""

from __future__ import annotations

import shutil

from spnkit import _numba_config


def _package(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "kernels" / "__pycache__").mkdir(parents=True)
    (pkg / "kernels" / "a.py").write_text("x = 1\n")
    (pkg / "kernels" / "b.py").write_text("y = 2\n")
    shutil.copy(_numba_config.__file__, pkg / "_numba_config.py")
    return pkg


def _cached(pkg):
    files = [pkg / "kernels" / "__pycache__" / n for n in ("a.f-1.py311.nbi", "a.f-1.py311.1.nbc")]
    for f in files:
        f.write_bytes(b"cached")
    return files


def test_a_change_to_any_kernel_source_drops_every_cached_kernel(tmp_path):
    pkg = _package(tmp_path)
    assert _numba_config.purge_stale_cache(pkg)  # first run: no stamp yet
    files = _cached(pkg)
    assert not _numba_config.purge_stale_cache(pkg)  # sources unchanged: cache kept
    assert all(f.exists() for f in files)
    (pkg / "kernels" / "b.py").write_text("y = 3\n")  # a helper module, not a's own file
    assert _numba_config.purge_stale_cache(pkg)
    assert not any(f.exists() for f in files)
    assert not _numba_config.purge_stale_cache(pkg)


def test_explicit_sources_guard_another_package(tmp_path):
    """The public form: a package names the files its cached kernels depend on."""
    import spnkit

    pkg = _package(tmp_path)
    dep = tmp_path / "constants.py"
    dep.write_text("N = 1\n")
    assert spnkit.purge_stale_numba_cache(pkg, [dep])
    files = _cached(pkg)
    (pkg / "kernels" / "a.py").write_text("x = 2\n")  # not a listed source: cache kept
    assert not spnkit.purge_stale_numba_cache(pkg, [dep])
    assert all(f.exists() for f in files)
    dep.write_text("N = 2\n")
    assert spnkit.purge_stale_numba_cache(pkg, [dep])
    assert not any(f.exists() for f in files)
