"""The benchmark driver under hostile conditions: a shared storage, refused runs, unreachable
Ray addresses, unusable storage, a full disk, a killed worker, scratch directories of killed
processes, task keys that point outside the output directory.

Every failure here is one line on stderr with exit status 2, before any work where it can be
known then; nothing finished is lost, and no ``--out`` lock is left held.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from ortho_gym.benchmark import BenchmarkOptions, load_suite, run_benchmark
from ortho_gym.benchmark import run as benchmark_run
from ortho_gym.benchmark import tasks as benchmark_tasks
from ortho_gym.benchmark.run import DONE_FILE, SUITE_FILE
from ortho_gym.cli import main
from ortho_gym.files import LOCK_FILE, directory_lock

from .conftest import REPS
from .suites import write_suite

ROOT = Path(__file__).resolve().parents[2]
#: Keys of the tiny suite's tasks.
TRAININGS = [f"train/PlanarCircle-v2/nominal/hybrid+sac/seed_{s}" for s in (0, 1)]
ANALYTIC = [f"eval/PlanarCircle-v2/nominal/{c}" for c in ("hybrid", "impedance")]
#: Bound of every subprocess of these tests (a hang fails the test instead of the suite).
SUBPROCESS_TIMEOUT_S = 90.0

#: The command line of ``ortho-gym`` in a subprocess.
CLI = (sys.executable, "-m", "ortho_gym.cli")

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def _cli(args: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """``ortho-gym ARGS`` in a subprocess, bounded in time."""
    return subprocess.run(
        [*CLI, *args],
        capture_output=True,
        text=True,
        timeout=SUBPROCESS_TIMEOUT_S,
        env=env,
        cwd=ROOT,
    )


def _benchmark(suite: Path, out: Path, *options: str) -> list[str]:
    """The arguments of ``ortho-gym benchmark --suite SUITE --out OUT OPTIONS``."""
    return ["benchmark", "--suite", str(suite), "--out", str(out), *options]


def _error_lines(err: str) -> list[str]:
    """The ``error:`` lines of a command's stderr."""
    return [line for line in err.splitlines() if ": error: " in line]


def _assert_lock_free(directory: Path) -> None:
    """No process holds ``directory``'s lock (taking it succeeds at once)."""
    with directory_lock(directory, "test"):
        pass


def _fake_results(monkeypatch: pytest.MonkeyPatch, finished: Path) -> list[str]:
    """Replace the work of every task with an instant one that returns the files of the tiny
    suite's finished run; returns the keys run, in order."""
    ran: list[str] = []

    def fake(task: benchmark_tasks.Task) -> benchmark_tasks.TaskResult:
        ran.append(task.key)
        directory = finished / task.key
        files = {
            path.relative_to(directory).as_posix(): path.read_bytes()
            for path in sorted(directory.rglob("*"))
            if path.is_file() and path.name != DONE_FILE
        }
        return benchmark_tasks.TaskResult(task.key, files, {})

    monkeypatch.setattr(benchmark_tasks, "run_training", fake)
    monkeypatch.setattr(benchmark_tasks, "run_evaluation_task", fake)
    return ran


# ---------------------------------------------------------------------------- shared storage
_HOLD = """\
import sys
from pathlib import Path
from ortho_gym.files import directory_lock
with directory_lock(Path(sys.argv[1]), "ortho-gym benchmark"):
    print("held", flush=True)
    sys.stdin.readline()
"""


def test_a_training_directory_of_the_storage_in_use_refuses_the_run_naming_its_holder(
    tmp_path: Path,
) -> None:
    """Run B on a storage whose training directory run A holds: refused at once, exit 2, the
    holder named, nothing written in B's --out (no suite.json), its lock released."""
    suite = write_suite(tmp_path)
    storage = tmp_path / "storage"
    held = storage / TRAININGS[0]
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLD, str(held)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        out = tmp_path / "out"
        result = _cli(
            ["benchmark", "--suite", str(suite), "--out", str(out), "--storage", str(storage)]
        )
    finally:
        holder.communicate("\n", timeout=30)
    assert result.returncode == 2, result.stderr
    (line,) = _error_lines(result.stderr)
    assert str(held.resolve()) in line and f"pid {holder.pid}" in line, line
    assert "Traceback" not in result.stderr
    assert not (out / SUITE_FILE).exists()
    assert not (out / "train").exists() and not (out / "eval").exists()
    _assert_lock_free(out)


@pytest.mark.slow
def test_two_benchmark_runs_on_one_storage(tmp_path: Path) -> None:
    """Fault injection with two real runs: B starts while A trains on the same storage (other
    --out): B is refused naming A; A's training is its own (never resumed from B's)."""
    text = (write_suite(tmp_path).read_text(encoding="utf-8")).replace(
        "timesteps: 150", "timesteps: 2000"
    )
    suite_a = write_suite(tmp_path, text, "a.yml")
    suite_b = write_suite(tmp_path, text.replace("timesteps: 2000", "timesteps: 2400"), "b.yml")
    storage = tmp_path / "storage"
    run_a = subprocess.Popen(
        [*CLI, *_benchmark(suite_a, tmp_path / "a", "--storage", str(storage), "--no-plots")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        checkpoint = storage / TRAININGS[0] / "checkpoints"
        deadline = time.monotonic() + SUBPROCESS_TIMEOUT_S
        while time.monotonic() < deadline and not any(checkpoint.glob("*.zip")):
            time.sleep(0.5)
        assert any(checkpoint.glob("*.zip")), "run A wrote no checkpoint"
        result = _cli(_benchmark(suite_b, tmp_path / "b", "--storage", str(storage), "--no-plots"))
        assert result.returncode == 2, result.stderr
        (line,) = _error_lines(result.stderr)
        assert f"pid {run_a.pid}" in line, line
        _, err = run_a.communicate(timeout=600)
    finally:
        if run_a.poll() is None:
            run_a.kill()
    assert run_a.returncode == 0, err
    import json

    for key in TRAININGS:
        record = json.loads((tmp_path / "a" / key / DONE_FILE).read_text(encoding="utf-8"))
        assert record["info"]["resumed_from"] is None


# ---------------------------------------------------------------------------- suite.json
def test_a_refused_run_leaves_suite_json_as_it_was(finished: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    shutil.copytree(finished, out)
    before = (out / SUITE_FILE).read_bytes()
    text = (finished.parent / "tiny.yml").read_text(encoding="utf-8")
    edited = write_suite(tmp_path, text.replace("timesteps: 150", "timesteps: 200"))
    assert main(["benchmark", "--suite", str(edited), "--out", str(out)]) == 2
    assert (out / SUITE_FILE).read_bytes() == before


# ---------------------------------------------------------------------------- Ray
@pytest.mark.parametrize("address", ["127.0.0.1:1", "not-a-host:6379"])
def test_an_unreachable_ray_address_exits_2_naming_it(tmp_path: Path, address: str) -> None:
    pytest.importorskip("ray", reason="the 'ray' extra is not installed")
    out = tmp_path / "out"
    started = time.monotonic()
    result = _cli(_benchmark(write_suite(tmp_path), out, "--ray", address))
    assert result.returncode == 2, result.stderr
    (line,) = _error_lines(result.stderr)
    assert address in line, line
    assert "Traceback" not in result.stderr
    assert time.monotonic() - started < SUBPROCESS_TIMEOUT_S
    assert not (out / SUITE_FILE).exists()
    if out.exists():
        _assert_lock_free(out)


def test_ray_auto_without_a_cluster_exits_2(tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="the 'ray' extra is not installed")
    if subprocess.run(["pgrep", "-f", "gcs_server"], capture_output=True).returncode == 0:
        pytest.skip("a Ray cluster runs on this machine")
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    env["RAY_TMPDIR"] = str(tmp_path / "ray")  # no ray_current_cluster file of an earlier run
    out = tmp_path / "out"
    result = _cli(
        ["benchmark", "--suite", str(write_suite(tmp_path)), "--out", str(out), "--ray", "auto"],
        env=env,
    )
    assert result.returncode == 2, result.stderr
    (line,) = _error_lines(result.stderr)
    assert "--ray auto" in line and "ray start" in line, line
    assert "Traceback" not in result.stderr
    assert not (out / SUITE_FILE).exists()


# ---------------------------------------------------------------------------- storage
@pytest.mark.parametrize("case", ["a file", "under a file", "not writable", "not creatable"])
def test_an_unusable_storage_exits_2_before_any_work(
    finished: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    case: str,
) -> None:
    if case in ("not writable", "not creatable") and not Path("/sys/fs").is_dir():
        pytest.skip("needs /sys (a directory nobody may write, root included)")
    (tmp_path / "file").write_text("x", encoding="utf-8")
    storage = {
        "a file": tmp_path / "file",
        "under a file": tmp_path / "file" / "storage",
        "not writable": Path("/sys/fs"),
        "not creatable": Path("/sys/ortho_gym_storage"),
    }[case]
    ran = _fake_results(monkeypatch, finished)
    out = tmp_path / "out"
    status = main(_benchmark(write_suite(tmp_path), out, "--storage", str(storage)))
    err = capsys.readouterr().err
    assert status == 2, err
    (line,) = _error_lines(err)
    assert "--storage" in line and str(storage) in line, line
    assert ran == []  # before any work
    assert not (out / SUITE_FILE).exists()


# ---------------------------------------------------------------------------- a full disk
def test_a_full_output_disk_is_one_line_and_keeps_what_finished(
    finished: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    _fake_results(monkeypatch, finished)
    real = benchmark_run.write_bytes_atomic

    def filling(path: Path, data: bytes) -> None:
        if TRAININGS[1] in str(path):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, data)

    monkeypatch.setattr(benchmark_run, "write_bytes_atomic", filling)
    out = tmp_path / "out"
    status = main(["benchmark", "--suite", str(write_suite(tmp_path)), "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2, err
    (line,) = _error_lines(err)
    assert "No space left on device" in line and str(out) in line, line
    # the first task is finished and kept; the second has no marker (it is redone)
    assert (out / TRAININGS[0] / DONE_FILE).is_file()
    assert not (out / TRAININGS[1] / DONE_FILE).exists()
    _assert_lock_free(out)


# ---------------------------------------------------------------------------- a killed worker
def _children(pid: int) -> set[int]:
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        children = task / "children"
        found |= {int(p) for p in (children.read_text() if children.exists() else "").split()}
    return found


def _is_worker(pid: int) -> bool:
    try:
        return "spawn_main" in Path(f"/proc/{pid}/cmdline").read_text()
    except OSError:
        return False


@linux_only
def test_a_killed_pool_worker_names_its_task(tmp_path: Path) -> None:
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    driver = subprocess.Popen(
        [*CLI, *_benchmark(write_suite(tmp_path), tmp_path / "out", "--workers", "2")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "TMPDIR": str(tmp)},
    )
    try:
        deadline = time.monotonic() + SUBPROCESS_TIMEOUT_S
        workers: list[int] = []
        # both workers inside their training runs (in their scratch directories)
        while time.monotonic() < deadline and (
            len(workers) < 2 or len(list(tmp.glob("ortho_gym_train_*"))) < 2
        ):
            time.sleep(0.3)
            workers = sorted(p for p in _children(driver.pid) if _is_worker(p))
        assert len(workers) >= 2, "the pool did not start"
        assert len(list(tmp.glob("ortho_gym_train_*"))) == 2, "the training runs did not start"
        os.kill(workers[0], signal.SIGKILL)
        _, err = driver.communicate(timeout=SUBPROCESS_TIMEOUT_S)
    finally:
        if driver.poll() is None:
            driver.kill()
    assert driver.returncode == 2, err
    assert "Traceback" not in err
    (line,) = _error_lines(err)
    assert "worker" in line and "SIGKILL" in line, line
    assert any(key in line for key in TRAININGS), line


# ---------------------------------------------------------------------------- scratch directories
_SCRATCH_HOLD = """\
import sys
from ortho_gym.benchmark.tasks import scratch_directory
with scratch_directory("ortho_gym_train_") as work:
    (work / "checkpoint.zip").write_bytes(b"x" * 1000)
    print(work, flush=True)
    sys.stdin.readline()
"""


def _scratch_process(tmp: Path) -> tuple[subprocess.Popen[str], Path]:
    process = subprocess.Popen(
        [sys.executable, "-c", _SCRATCH_HOLD],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "TMPDIR": str(tmp)},
    )
    assert process.stdout is not None
    return process, Path(process.stdout.readline().strip())


def test_scratch_directories_of_killed_processes_are_removed_at_the_next_start(
    finished: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A task's scratch directory outlives a ``kill -9`` of its process; the next benchmark
    (or task) on that machine removes it, and never one a live process works in."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    live, working = _scratch_process(tmp)
    killed, stale = _scratch_process(tmp)
    killed.kill()
    killed.wait(timeout=30)
    # killed at least a few seconds ago (a younger lock file may be one being taken)
    old = time.time() - 60.0
    os.utime(stale / LOCK_FILE, (old, old))
    try:
        assert stale.is_dir() and working.is_dir()
        monkeypatch.setattr("tempfile.tempdir", str(tmp))
        _fake_results(monkeypatch, finished)
        suite = load_suite(write_suite(tmp_path))
        run_benchmark(suite, BenchmarkOptions(out_dir=tmp_path / "out", reps=REPS, plots=False))
        assert not stale.exists()
        assert (working / "checkpoint.zip").is_file()
    finally:
        live.communicate("\n", timeout=30)
    assert not working.exists()  # its own process removed it at the end


def test_scratch_directories_of_a_killed_training_are_removed(
    finished: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The real thing: a training task killed in its scratch directory (checkpoints and all)."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    script = textwrap.dedent(
        f"""\
        from dataclasses import replace
        from ortho_gym.benchmark import load_suite
        from ortho_gym.benchmark.plan import cells, train_task
        from ortho_gym.benchmark.tasks import run_training
        suite = load_suite({str(write_suite(tmp_path))!r}, check_envs=False)
        (cell,) = cells(suite)
        run_training(replace(train_task(suite, cell, 0, None), timesteps=100000))
        """
    )
    killed = subprocess.Popen(
        [sys.executable, "-c", script], env={**os.environ, "TMPDIR": str(tmp)}
    )
    try:
        deadline = time.monotonic() + SUBPROCESS_TIMEOUT_S
        while time.monotonic() < deadline and not list(tmp.glob("ortho_gym_train_*/checkpoints")):
            time.sleep(0.3)
        assert list(tmp.glob("ortho_gym_train_*/checkpoints")), "the training did not start"
        (lock,) = tmp.glob(f"ortho_gym_train_*/{LOCK_FILE}")
        # the sweep leaves lock files younger than the grace period alone
        time.sleep(max(0.0, benchmark_tasks.SCRATCH_GRACE_S - (time.time() - lock.stat().st_mtime)))
    finally:
        killed.kill()
        killed.wait(timeout=30)
    assert list(tmp.glob("ortho_gym_train_*"))  # left behind by the kill
    monkeypatch.setattr("tempfile.tempdir", str(tmp))
    _fake_results(monkeypatch, finished)
    suite = load_suite(write_suite(tmp_path))
    run_benchmark(suite, BenchmarkOptions(out_dir=tmp_path / "out", reps=REPS, plots=False))
    assert not list(tmp.glob("ortho_gym_train_*"))


def test_a_storage_working_directory_is_storage_slash_the_task_key(tmp_path: Path) -> None:
    """``--storage PATH``: training run ``train/<env>/…/seed_<s>`` works in
    ``PATH/train/<env>/…/seed_<s>/`` (the documented ``PATH/train/<run>/``)."""
    from ortho_gym.benchmark.plan import cells, train_task

    suite = load_suite(write_suite(tmp_path), check_envs=False)
    (cell,) = cells(suite)
    storage = tmp_path / "storage"
    task = train_task(suite, cell, 0, str(storage))
    assert benchmark_tasks.storage_directory(task) == (storage / task.key).resolve()
    assert task.key.startswith("train/")


# ---------------------------------------------------------------------------- inside --out
def test_install_refuses_a_directory_outside_the_output_directory(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "escape"
    victim.mkdir()
    (victim / "precious.txt").write_text("keep me", encoding="utf-8")
    task = benchmark_tasks.EvaluationTask(
        key="eval/../../escape",
        env_id="x",
        controllers=("hybrid",),
        episodes=1,
        seed=0,
        env_kwargs={},
    )
    result = benchmark_tasks.TaskResult(task.key, {"summary.json": b"{}"}, {})
    with pytest.raises(ValueError, match=re.escape(str(out.resolve()))):
        benchmark_run._install(out, task, result)
    assert (victim / "precious.txt").read_text(encoding="utf-8") == "keep me"
    assert not (victim / "summary.json").exists()


def test_a_storage_directory_outside_the_storage_is_refused(tmp_path: Path) -> None:
    from dataclasses import replace

    from ortho_gym.benchmark.plan import cells, train_task

    suite = load_suite(write_suite(tmp_path), check_envs=False)
    (cell,) = cells(suite)
    task = replace(train_task(suite, cell, 0, str(tmp_path / "storage")), key="train/../../x")
    with pytest.raises(ValueError, match="outside"):
        benchmark_tasks.storage_directory(task)


# ---------------------------------------------------------------------------- the docs
def test_the_benchmark_docs_cite_modules_that_exist() -> None:
    text = (ROOT / "docs" / "benchmark.md").read_text(encoding="utf-8")
    cited = set(re.findall(r"ortho_gym/[\w/]+\.py", text))
    assert cited, "the page cites no module"
    assert [c for c in sorted(cited) if not (ROOT / c).is_file()] == []


@pytest.mark.parametrize("page", ["benchmark.md", "residual_rl.md"])
def test_the_docs_say_where_loading_unpickles(page: str) -> None:
    text = (ROOT / "docs" / page).read_text(encoding="utf-8")
    match = re.search(r"\*\*Trust boundary\.\*\*(.+?)\n\n", text, re.S)
    assert match, f"docs/{page} has no trust boundary paragraph"
    paragraph = " ".join(match.group(1).split())
    for words in ("unpickl", "vecnormalize.pkl", "replay buffer", "--storage"):
        assert words in paragraph, words


@pytest.mark.parametrize("address", ["head-node", "head-node:port", "head-node:70000", ":6379"])
def test_a_malformed_ray_address_is_refused_naming_the_forms(address: str) -> None:
    pytest.importorskip("ray", reason="the 'ray' extra is not installed")
    from ortho_gym.benchmark.engines import check_ray_address

    with pytest.raises(ValueError, match=r"expected auto, local, HOST:PORT or ray://HOST:PORT"):
        check_ray_address(address)


def test_many_storage_locks_raise_the_open_file_limit_or_are_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """One open file per locked storage directory: the soft limit is raised towards the hard
    one when the locks need it, and a hard limit too low is refused before any lock."""
    import resource

    limits = {"soft": 1000, "hard": 4000}
    monkeypatch.setattr(resource, "getrlimit", lambda _: (limits["soft"], limits["hard"]))
    monkeypatch.setattr(resource, "setrlimit", lambda _, pair: limits.update(soft=pair[0]))
    benchmark_run._reserve_descriptors(10)
    assert limits["soft"] == 10 + benchmark_run._OWN_DESCRIPTORS
    with pytest.raises(ValueError, match=r"5000 training runs .* the limit is 4000"):
        benchmark_run._reserve_descriptors(5000)
