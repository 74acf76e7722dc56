"""``ortho-gym benchmark --ray`` on a two-node Ray cluster started on this machine.

A head (``ray start --head``) and a worker node (``ray start --address``), one CPU each, run
the tiny suite: its tasks run on both nodes (each task's ``benchmark.json`` names the node
that ran it) and ``aggregate.json`` holds the numbers of ``--workers 2``. A worker node
killed in the middle of a run loses no finished task, and the same command run again on a
new worker node completes with those numbers.

Each node is one ``ray start`` in a session of its own (``start_new_session``), with its own
temporary directory and free ports; every process of a node (GCS, raylet, agents, the Ray
workers) stays in that session, so a node is stopped by killing exactly the processes of its
session (``ray stop`` would end every Ray process of the machine, other clusters' included),
and the teardown checks that none is left. The nodes and the driver share a token of their
own (``RAY_AUTH_MODE=token``, ``RAY_AUTH_TOKEN``: Ray refuses a node or a driver whose mode
differs from the head's). Every command has a timeout, and a watchdog ends the nodes and
the drivers when the module overruns :data:`WATCHDOG_S`.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from ortho_gym.benchmark import BenchmarkOptions, load_suite, run_benchmark
from ortho_gym.benchmark.run import DONE_FILE

from .conftest import REPS, numbers
from .suites import write_suite

pytest.importorskip("ray", reason="the 'ray' extra is not installed")
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")

#: The ``ray`` command of this interpreter's environment.
RAY = Path(sys.executable).with_name("ray")
#: Seconds a ``ray start`` may take (10-30 s on a busy 2-core machine).
START_TIMEOUT_S = 180.0
#: Seconds a benchmark run of the tiny suite may take on the cluster.
RUN_TIMEOUT_S = 600.0
#: Seconds the processes of a killed node have to disappear.
STOP_TIMEOUT_S = 30.0
#: Seconds the whole module may take before the watchdog ends every process it started.
WATCHDOG_S = 1500.0
#: A Ray worker's process title while it runs a benchmark task (``ray::IDLE`` otherwise).
TASK_TITLE = b"ray::_run_on_ray"


# ---------------------------------------------------------------------------- processes
def _free_port() -> int:
    """A TCP port free on this machine now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def _state_and_session(pid: int) -> tuple[str, int] | None:
    """``(state, session id)`` of ``pid`` from ``/proc``; None when it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return fields[0], int(fields[3])


def session_processes(session: int) -> list[int]:
    """The live (not zombie) processes of ``session``."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            stat = _state_and_session(int(entry.name))
            if stat is not None and stat[1] == session and stat[0] != "Z":
                found.append(int(entry.name))
    return found


def _title(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def kill_session(session: int, timeout: float = STOP_TIMEOUT_S) -> list[int]:
    """SIGKILL every process of ``session`` (as ``ray stop --force`` does, for this session
    only) until none is left or ``timeout`` s passed; the survivors."""
    deadline = time.monotonic() + timeout
    while True:
        left = session_processes(session)
        for pid in left:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.2)


# ---------------------------------------------------------------------------- the cluster
@dataclass
class RayNode:
    """One ``ray start``: its session (the ``ray start`` process's id) and temporary dir."""

    name: str
    session: int
    temp_dir: Path

    def busy(self) -> bool:
        """Whether one of this node's Ray workers is running a benchmark task."""
        return any(_title(pid).startswith(TASK_TITLE) for pid in session_processes(self.session))


@dataclass
class TwoNodeCluster:
    """A head and worker nodes on this machine, one CPU each, and the drivers run on it."""

    port: int = field(default_factory=_free_port)
    env: dict[str, str] = field(default_factory=dict)
    nodes: list[RayNode] = field(default_factory=list)
    drivers: list[subprocess.Popen[str]] = field(default_factory=list)

    @property
    def address(self) -> str:
        """The ``--ray`` address of the head."""
        return f"127.0.0.1:{self.port}"

    def start_node(self, head: bool) -> RayNode:
        """``ray start`` a head (``head``) or a worker node joining it; free ports all."""
        name = "head" if head else f"worker{len(self.nodes)}"
        temp_dir = Path(tempfile.mkdtemp(prefix=f"og_ray_{name}_", dir="/tmp"))
        where = (
            [
                "--head",
                "--port",
                str(self.port),
                "--include-dashboard=false",
                "--dashboard-port",
                str(_free_port()),
                "--ray-client-server-port",
                str(_free_port()),
            ]
            if head
            else ["--address", self.address]
        )
        ports = [
            "--node-manager-port",
            "--object-manager-port",
            "--dashboard-agent-listen-port",
            "--dashboard-agent-grpc-port",
            "--runtime-env-agent-port",
            "--metrics-export-port",
        ]
        command = [str(RAY), "start", *where, "--num-cpus", "1", "--disable-usage-stats"]
        command += ["--temp-dir", str(temp_dir)]
        command += [arg for flag in ports for arg in (flag, str(_free_port()))]
        starter = subprocess.Popen(
            command,
            env=self.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        node = RayNode(name, starter.pid, temp_dir)
        self.nodes.append(node)
        try:
            output, _ = starter.communicate(timeout=START_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            kill_session(node.session)
            output, _ = starter.communicate()
            pytest.fail(f"ray start of the {name} took over {START_TIMEOUT_S} s:\n{output}")
        assert starter.returncode == 0, f"ray start of the {name} failed:\n{output}"
        return node

    def benchmark(self, suite: Path, out: Path, *extra: str) -> subprocess.Popen[str]:
        """Start ``ortho-gym benchmark --ray`` on this cluster (in a session of its own)."""
        command = [sys.executable, "-m", "ortho_gym.cli", "benchmark", "--suite", str(suite)]
        command += ["--out", str(out), "--ray", self.address, "--reps", str(REPS), "--no-plots"]
        driver = subprocess.Popen(
            [*command, *extra],
            env=self.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        self.drivers.append(driver)
        return driver

    def kill(self) -> list[int]:
        """End every driver and node; the processes left (none, normally)."""
        for driver in self.drivers:
            kill_session(driver.pid)
        return [pid for node in self.nodes for pid in kill_session(node.session)]


def finish(driver: subprocess.Popen[str], timeout: float = RUN_TIMEOUT_S) -> tuple[int, str]:
    """Wait for ``driver``: its exit status and its stderr (ended, and failed, on timeout)."""
    try:
        _, err = driver.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        kill_session(driver.pid)
        _, err = driver.communicate()
        pytest.fail(f"the benchmark took over {timeout} s on the cluster:\n{err[-3000:]}")
    return driver.returncode, err


@pytest.fixture(scope="module")
def cluster() -> Iterator[TwoNodeCluster]:
    """A head and a worker node, one CPU each; always stopped, and checked gone, after."""
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    env |= {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    made = TwoNodeCluster(env=env)
    watchdog = threading.Timer(WATCHDOG_S, made.kill)
    watchdog.daemon = True
    watchdog.start()
    try:
        made.start_node(head=True)
        made.start_node(head=False)
        yield made
    finally:
        watchdog.cancel()
        left = made.kill()
        for node in made.nodes:
            shutil.rmtree(node.temp_dir, ignore_errors=True)
    assert not left, f"Ray processes left after the test: {left}"
    assert not [n.name for n in made.nodes if session_processes(n.session)]


@pytest.fixture(scope="module")
def suite_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny suite, written once."""
    return write_suite(tmp_path_factory.mktemp("ray_cluster"))


@pytest.fixture(scope="module")
def pool_numbers(suite_file: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """``aggregate.json`` of the tiny suite run with ``--workers 2``."""
    out = tmp_path_factory.mktemp("pool") / "out"
    options = BenchmarkOptions(out_dir=out, workers=2, reps=REPS, plots=False)
    run_benchmark(load_suite(suite_file), options, log=lambda _: None)
    return numbers(out)


def markers(out: Path) -> dict[str, bytes]:
    """Every finished task's marker in ``out``, by task directory."""
    return {str(path.parent.relative_to(out)): path.read_bytes() for path in out.rglob(DONE_FILE)}


# ---------------------------------------------------------------------------- the tests
@pytest.mark.slow  # ~2-3 min on 2 cores: .ci/run runs it after the default run
def test_two_nodes_run_the_tasks_and_give_the_numbers_of_a_pool(
    cluster: TwoNodeCluster, suite_file: Path, pool_numbers: dict, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    status, err = finish(cluster.benchmark(suite_file, out))
    assert status == 0, err[-3000:]
    done = markers(out)
    assert len(done) == 6  # 2 trainings, 2 residual and 2 analytic evaluations
    nodes = {json.loads(text)["info"]["ray_node"] for text in done.values()}
    assert len(nodes) == 2, f"the tasks ran on {len(nodes)} node(s) of 2: {nodes}"
    assert numbers(out) == pool_numbers


@pytest.mark.slow
def test_a_worker_node_killed_mid_suite_loses_no_finished_task(
    cluster: TwoNodeCluster, suite_file: Path, pool_numbers: dict, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    worker = cluster.nodes[-1]
    driver = cluster.benchmark(suite_file, out)
    deadline = time.monotonic() + RUN_TIMEOUT_S
    # a task finished, and the worker node inside another one
    while not (markers(out) and worker.busy()):
        assert driver.poll() is None, "the run ended before the worker node could be killed"
        assert time.monotonic() < deadline, "no task finished with the worker node busy"
        time.sleep(0.2)
    before = markers(out)
    assert not kill_session(worker.session), "the worker node's processes survived SIGKILL"
    status, err = finish(driver)
    assert status == 1, err[-3000:]  # the task on the killed node failed, the others ran
    assert "task(s) failed" in err, err[-3000:]
    after = markers(out)
    assert {k: after.get(k) for k in before} == before  # nothing finished is lost or redone
    assert len(after) < 6

    cluster.start_node(head=False)
    status, err = finish(cluster.benchmark(suite_file, out))
    assert status == 0, err[-3000:]
    assert f"{len(after)} task(s) finished before" in err
    final = markers(out)
    assert len(final) == 6 and {k: final[k] for k in after} == after
    assert numbers(out) == pool_numbers
