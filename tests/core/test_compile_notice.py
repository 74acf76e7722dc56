"""The first-run line: printed once when a kernel module has no numba cache index yet."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

import ortho_gym.compile_notice as notice


@pytest.fixture(autouse=True)
def fresh_process(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(notice, "_announced", False)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)


def kernel_file(tmp_path: Path) -> Path:
    source = tmp_path / "pkg" / "linked.py"
    source.parent.mkdir()
    source.write_text("# kernels\n")
    return source


def test_a_cold_cache_is_announced_once(tmp_path: Path) -> None:
    source = kernel_file(tmp_path)
    out = io.StringIO()
    assert notice.announce_first_compile(source, out) is True
    assert notice.announce_first_compile(source, out) is False
    assert out.getvalue() == notice.MESSAGE + "\n"


def test_an_index_next_to_the_module_means_warm(tmp_path: Path) -> None:
    source = kernel_file(tmp_path)
    cache = source.parent / "__pycache__"
    cache.mkdir()
    (cache / "linked._tangent_plane_pose_c-32.py311.nbi").write_bytes(b"")
    out = io.StringIO()
    assert notice.announce_first_compile(source, out) is False
    assert out.getvalue() == ""


def test_an_index_under_numba_cache_dir_means_warm(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    source = kernel_file(tmp_path)
    user = tmp_path / "numba_cache" / "deep" / "pkg"
    user.mkdir(parents=True)
    (user / "linked.f-1.py311.nbi").write_bytes(b"")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba_cache"))
    assert not notice.kernel_cache_is_cold(source)
    (user / "linked.f-1.py311.nbi").unlink()
    assert notice.kernel_cache_is_cold(source)


def test_the_package_kernels_are_cached_here() -> None:
    """In this test run the kernels have been compiled: the line stays silent."""
    import ortho_gym.surfaces.linked as linked

    assert not notice.kernel_cache_is_cold(linked.__file__)
