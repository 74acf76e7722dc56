"""Build the wheel, install it into a fresh venv (core only) and run the quickstart from there.

    python tools/check_wheel.py [--python python3.11] [--keep]      (make wheel-check)

What a new user does after ``pip install ortho-gym``, with none of this repository on
``sys.path``: the wheel is built from a copy of the working tree's files (tracked and untracked,
ignored ones left out, so a stale ``build/`` cannot slip into it); its listing must hold every
source module under its installed name (``envs/`` → ``ortho_gym/envs``, ``baselines/`` →
``ortho_gym/baselines``), ``py.typed`` and the ``ortho-gym`` entry point; a venv made by
``--python`` installs it with ``constraints.txt`` and no extra (no torch may come with it);
``examples/quickstart.py --duration 1`` runs from a directory outside the repository, and so do
``ortho-gym list`` and the package's own files check. The caches (references, URDFs, numba's)
start empty, as on a first install, so the run includes the kernels' first compilation.
Exits 1 naming the step that failed; everything is made in one temporary directory, removed
at the end unless ``--keep``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Source directory → installed package directory (``[tool.setuptools] package-dir``).
PACKAGE_DIRS: dict[str, str] = {
    "ortho_gym": "ortho_gym",
    "envs": "ortho_gym/envs",
    "baselines": "ortho_gym/baselines",
}

#: Non-module files the installed package must carry.
DATA_FILES: tuple[str, ...] = ("ortho_gym/py.typed",)

#: Run inside the new venv: the package comes from its site-packages, with its data files.
IMPORT_CHECK = """
import importlib.resources, importlib.util, pathlib, sys
import ortho_gym, ortho_gym.envs, ortho_gym.baselines
from ortho_gym.baselines import ControllerBase  # noqa: F401
where = pathlib.Path(ortho_gym.__file__).resolve()
assert pathlib.Path(sys.prefix).resolve() in where.parents, where
assert importlib.resources.files("ortho_gym").joinpath("py.typed").is_file()
assert importlib.util.find_spec("torch") is None, "the core install pulled torch"
print(where.parent)
"""


class CheckFailed(RuntimeError):
    """A step of the check failed; the message names it."""


def source_files(root: Path = ROOT) -> list[str]:
    """The working tree's files, relative to ``root``: tracked and untracked, not ignored."""
    listing = subprocess.run(
        ["git", "-C", str(root), "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        capture_output=True,
        check=True,
    ).stdout.decode()
    return sorted(name for name in listing.split("\0") if name and (root / name).is_file())


def expected_wheel_modules(files: Sequence[str]) -> set[str]:
    """The installed path of every source module of :data:`PACKAGE_DIRS` in ``files``."""
    out = set()
    for name in files:
        top, _, rest = name.partition("/")
        if top in PACKAGE_DIRS and rest and name.endswith(".py"):
            out.add(f"{PACKAGE_DIRS[top]}/{rest}")
    return out


def copy_tree(files: Sequence[str], dest: Path, root: Path = ROOT) -> Path:
    """Copy ``files`` (relative to ``root``) under ``dest``; return ``dest``."""
    for name in files:
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / name, target)
    return dest


def run(step: str, command: Sequence[str], cwd: Path, env: dict[str, str]) -> str:
    """Run ``command``; its stdout, or :class:`CheckFailed` naming ``step`` with the output."""
    shown = " ".join("<code>" if "\n" in str(part) else str(part) for part in command)
    print(f"[wheel-check] {step}: {shown}", flush=True)
    done = subprocess.run(
        list(map(str, command)), cwd=cwd, env=env, capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        tail = (done.stdout + done.stderr)[-4000:]
        raise CheckFailed(f"{step} failed (exit {done.returncode}):\n{tail}")
    return done.stdout


def clean_env(work: Path) -> dict[str, str]:
    """The environment of the venv's commands: no repository on the path, empty caches."""
    env = {
        key: value
        for key, value in os.environ.items()
        if key not in {"PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME", "NUMBA_CACHE_DIR"}
    }
    env["ORTHO_GYM_CACHE"] = str(work / "cache")
    env["XDG_CACHE_HOME"] = str(work / "cache")
    env["MPLCONFIGDIR"] = str(work / "cache" / "matplotlib")
    return env


def build_wheel(
    work: Path, python: str = sys.executable, root: Path = ROOT, isolated: bool = True
) -> Path:
    """Build the wheel of a clean copy of the working tree into ``work/dist``; its path.

    ``isolated=False`` builds with ``python``'s own setuptools (``--no-build-isolation``:
    no build environment to install, seconds instead of tens of seconds).
    """
    files = source_files(root)
    tree = copy_tree(files, work / "src", root)
    dist = work / "dist"
    isolation = [] if isolated else ["--no-build-isolation"]
    command = [python, "-m", "pip", "wheel", "--quiet", "--no-deps", *isolation, "-w", dist, tree]
    run("build", command, work, dict(os.environ))
    wheels = sorted(dist.glob("ortho_gym-*.whl"))
    if len(wheels) != 1:
        raise CheckFailed(f"build made {[w.name for w in wheels]}, expected one ortho_gym wheel")
    check_listing(wheels[0], expected_wheel_modules(files))
    return wheels[0]


def check_listing(wheel: Path, modules: set[str]) -> None:
    """The wheel holds ``modules``, :data:`DATA_FILES` and the ``ortho-gym`` entry point."""
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        entry_points = next((n for n in names if n.endswith(".dist-info/entry_points.txt")), "")
        scripts = archive.read(entry_points).decode() if entry_points else ""
    missing = sorted((modules | set(DATA_FILES)) - names)
    if missing:
        raise CheckFailed(f"the wheel lacks {len(missing)} file(s): {missing[:20]}")
    if "ortho-gym = ortho_gym.cli:main" not in scripts:
        raise CheckFailed(f"the wheel has no ortho-gym entry point (entry_points.txt: {scripts!r})")


def install_and_run(wheel: Path, work: Path, python: str, root: Path = ROOT) -> None:
    """Fresh venv, core install of ``wheel``, then the import check, quickstart and list."""
    env = clean_env(work)
    venv = work / "venv"
    run("venv", [python, "-m", "venv", venv], work, env)
    vpy = venv / "bin" / "python"
    constraints = root / "constraints.txt"
    run("install", [vpy, "-m", "pip", "install", "-q", "-c", constraints, wheel], work, env)
    outside = work / "run"
    outside.mkdir()
    shutil.copy2(root / "examples" / "quickstart.py", outside / "quickstart.py")
    print(run("import", [vpy, "-c", IMPORT_CHECK], outside, env), end="")
    out = run("quickstart", [vpy, "quickstart.py", "--duration", "1"], outside, env)
    if "episode_cost" not in out:
        raise CheckFailed(f"quickstart printed no episode_cost:\n{out[-2000:]}")
    listed = run("list", [venv / "bin" / "ortho-gym", "list"], outside, env)
    if "OrthoGym/PolishSphere-v2" not in listed:
        raise CheckFailed(f"ortho-gym list does not list OrthoGym/PolishSphere-v2:\n{listed}")


def main(argv: Sequence[str] | None = None) -> int:
    """Run every step in a temporary directory; 0 when all pass, 1 naming the failed step."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--python", default="python3.11", help="interpreter of the fresh venv")
    parser.add_argument("--keep", action="store_true", help="keep the temporary directory")
    args = parser.parse_args(argv)
    if shutil.which(args.python) is None and not Path(args.python).is_file():
        print(f"[wheel-check] no interpreter {args.python!r} (give --python)", file=sys.stderr)
        return 1
    start = time.perf_counter()
    work = Path(tempfile.mkdtemp(prefix="ortho-gym-wheel-check-"))
    try:
        wheel = build_wheel(work)
        install_and_run(wheel, work, args.python)
    except CheckFailed as failure:
        print(f"[wheel-check] FAILED: {failure}", file=sys.stderr)
        return 1
    finally:
        if args.keep:
            print(f"[wheel-check] kept {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)
    print(f"[wheel-check] ok: {wheel.name} ({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
