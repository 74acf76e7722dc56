"""The wheel installs a working package: every module under its installed name, ``py.typed``.

The fast tests read ``pyproject.toml`` and build the wheel (no install); the slow one runs
``tools/check_wheel.py``: a fresh venv, a core install of the wheel, the quickstart and
``ortho-gym list`` from outside the repository (``make wheel-check``).
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
import tomllib
import zipfile
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _check_wheel() -> ModuleType:
    spec = importlib.util.spec_from_file_location("check_wheel", ROOT / "tools" / "check_wheel.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _setuptools() -> dict[str, object]:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_every_source_package_is_listed_and_mapped() -> None:
    check = _check_wheel()
    config = _setuptools()
    package_dir = {value: key for key, value in config["package-dir"].items()}
    assert package_dir == {src: dst.replace("/", ".") for src, dst in check.PACKAGE_DIRS.items()}
    found = set()
    for source, installed in check.PACKAGE_DIRS.items():
        for init in (ROOT / source).rglob("__init__.py"):
            relative = init.parent.relative_to(ROOT / source).parts
            found.add(".".join((installed.replace("/", "."), *relative)))
    assert found == set(config["packages"])


def test_the_package_data_holds_py_typed() -> None:
    data = _setuptools()["package-data"]
    for path in _check_wheel().DATA_FILES:
        package, _, name = path.rpartition("/")
        assert name in data[package.replace("/", ".")]
        assert (ROOT / path).is_file()


def test_the_wheel_holds_every_module_and_the_entry_point(tmp_path: Path) -> None:
    check = _check_wheel()
    wheel = check.build_wheel(tmp_path, isolated=False)  # CheckFailed names what is missing
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"ortho_gym/envs/contact_env.py", "ortho_gym/baselines/hybrid.py"} <= names
    assert not any(name.startswith(("envs/", "baselines/", "tests/")) for name in names)


def test_a_wheel_without_a_module_is_refused(tmp_path: Path) -> None:
    check = _check_wheel()
    wheel = tmp_path / "ortho_gym-0-py3-none-any.whl"
    with zipfile.ZipFile(wheel, "w") as archive:
        archive.writestr("ortho_gym/__init__.py", "")
        archive.writestr("ortho_gym/py.typed", "")
    with pytest.raises(check.CheckFailed, match=r"lacks 1 file\(s\): \['ortho_gym/envs/x.py'\]"):
        check.check_listing(wheel, {"ortho_gym/__init__.py", "ortho_gym/envs/x.py"})


@pytest.mark.slow
def test_a_fresh_venv_installs_the_wheel_and_runs_the_quickstart() -> None:
    python = shutil.which("python3.11") or sys.executable
    assert _check_wheel().main(["--python", python]) == 0
