"""``ThreadedVecEnv`` under a ``close()`` from another thread and under Ctrl-C: no deadlock, no
hang, and after an interrupted step the next one behaves as ``DummyVecEnv``'s does.

Most tests use :class:`Counter`, a tiny env whose step sleeps (releasing the GIL as the
compiled tick loops do) and whose observation counts its steps, so that many rounds run in a
few seconds and the two vector envs can be compared value by value. Every wait is bounded:
joins have timeouts, and the tests that send real signals run in a subprocess with a timeout
(a KeyboardInterrupt escaping into the test runner would end the whole run).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv

from ortho_gym.rl.vec_env import ThreadedVecEnv

#: Seconds any join or step may take before the test calls it a hang.
HANG_S = 20.0
#: Steps of a Counter episode.
EPISODE = 4


class Counter(gym.Env):
    """An env of ``EPISODE`` steps: observation rank·1000 + steps taken + the action, reward
    the steps taken. Like the ortho-gym envs it refuses a step after the end of its episode
    or after ``close()``, and it records a ``close()`` that came during a step."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, rank: int, work_s: float = 0.0005) -> None:
        self.rank, self.work_s = rank, work_s
        self.t, self.over, self.closed, self.stepping = 0, False, False, False
        self.closed_during_step = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.t, self.over = 0, False
        return np.array([1000.0 * self.rank]), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.closed:
            raise RuntimeError(f"Counter {self.rank} is closed")
        if self.over:
            raise RuntimeError("the episode is over; call reset()")
        self.stepping = True
        time.sleep(self.work_s)
        self.stepping = False
        self.t += 1
        self.over = self.t >= EPISODE
        obs = np.array([1000.0 * self.rank + self.t + float(action[0])])
        return obs, float(self.t), False, self.over, {}

    def close(self) -> None:
        self.closed_during_step |= self.stepping
        self.closed = True


class InterruptOn(gym.Wrapper):
    """Raise ``KeyboardInterrupt`` instead of the ``step``-th step (or ``reset``-th reset),
    before the wrapped env sees it, as a Ctrl-C landing there would."""

    def __init__(self, env: gym.Env, step: int = 0, reset: int = 0) -> None:
        super().__init__(env)
        self.at_step, self.at_reset, self.steps, self.resets = step, reset, 0, 0

    def step(self, action: np.ndarray) -> Any:
        self.steps += 1
        if self.steps == self.at_step:
            raise KeyboardInterrupt
        return self.env.step(action)

    def reset(self, **kwargs: Any) -> Any:
        self.resets += 1
        if self.resets == self.at_reset:
            raise KeyboardInterrupt
        return self.env.reset(**kwargs)


def counters(n: int, interrupted: int = -1, **at: int) -> list[Any]:
    """Factories of ``n`` Counters, env ``interrupted`` wrapped in :class:`InterruptOn`."""

    def make(rank: int) -> gym.Env:
        env = Counter(rank)
        return InterruptOn(env, **at) if rank == interrupted else env

    return [lambda rank=rank: make(rank) for rank in range(n)]


def _bounded(call: Any) -> Any:
    """``call()`` on a thread, its result or its error; a test failure if it takes longer
    than :data:`HANG_S`."""
    out: dict[str, Any] = {}

    def run() -> None:
        try:
            out["value"] = call()
        except BaseException as err:  # handed back to the test
            out["error"] = err

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(HANG_S)
    assert not thread.is_alive(), f"{call} hung for {HANG_S} s"
    if "error" in out:
        raise out["error"]
    return out.get("value")


ACTIONS = np.full((3, 1), 0.25, dtype=np.float32)


def _steps(vec: DummyVecEnv, count: int) -> list[tuple[np.ndarray, ...]]:
    return [tuple(np.asarray(x) for x in vec.step(ACTIONS)[:3]) for _ in range(count)]


# ------------------------------------------------------------------ close from another thread


def _close_during_steps(vec: ThreadedVecEnv, delay_s: float) -> str:
    """Step ``vec`` on a thread until a step raises, close it from this thread after
    ``delay_s``; the stepping thread's last outcome (both joins bounded)."""
    outcome: list[str] = []

    def stepping() -> None:
        try:
            for _ in range(10_000):
                vec.step(ACTIONS[: vec.num_envs])
            outcome.append("never closed")
        except Exception as err:
            outcome.append(f"{type(err).__name__}: {err}")

    stepper = threading.Thread(target=stepping, daemon=True)
    stepper.start()
    time.sleep(delay_s)
    _bounded(vec.close)
    stepper.join(HANG_S)
    assert not stepper.is_alive(), "the stepping thread hung after close()"
    return outcome[0]


@pytest.mark.parametrize("spin", [0.002, 0.0])
def test_close_from_another_thread_during_steps_never_hangs(spin: float) -> None:
    """Before the lock, the runners were stopped under a submitted step: the stepping thread
    waited forever in ``_Runner.wait`` (3 runs in 4 of the issue's probe), and ``close()``
    could hang in the join when the stop's count was overwritten by a submit."""
    rng = np.random.default_rng(0)
    for _ in range(40):
        vec = ThreadedVecEnv(counters(3), spin=spin)
        vec.reset()
        threads = [runner._thread for runner in vec._runners]
        outcome = _close_during_steps(vec, float(rng.uniform(0.0, 0.004)))
        # the step after the close runs on the caller as DummyVecEnv's: env 0 refuses
        assert outcome == "RuntimeError: Counter 0 is closed", outcome
        assert not any(env.closed_during_step for env in vec.envs)  # (the lock)
        assert not any(thread.is_alive() for thread in threads)


def test_a_closed_vector_env_steps_as_dummy_vec_env_and_raises_naming_the_env() -> None:
    vec = ThreadedVecEnv(counters(3))
    vec.reset()
    vec.step(ACTIONS)
    vec.close()
    with pytest.raises(RuntimeError, match="Counter 0 is closed"):
        _bounded(lambda: vec.step(ACTIONS))
    _bounded(vec.close)  # a second close: nothing to wait for


# ------------------------------------------------------------------ KeyboardInterrupt


def _interrupted_run(vec_type: type, steps_before: int, after: int, **at: Any) -> Any:
    """Reset, ``steps_before`` steps, the interrupted step (a ``KeyboardInterrupt`` that
    must propagate), then ``after`` steps: their (obs, rewards, dones)."""
    vec = vec_type(counters(3, **at))
    try:
        vec.reset()
        _steps(vec, steps_before)
        with pytest.raises(KeyboardInterrupt):
            _bounded(lambda: vec.step(ACTIONS))
        return _bounded(lambda: _steps(vec, after))
    finally:
        vec.close()


def test_an_interrupt_in_env_0s_step_propagates_and_the_next_steps_are_dummy_vec_envs() -> None:
    """Ctrl-C in env 0's step (the caller's thread): raised once the runners' steps ended;
    the next steps step every env, env 0's values equal to DummyVecEnv's."""
    dummy = _interrupted_run(DummyVecEnv, 2, 6, interrupted=0, step=3)
    threaded = _interrupted_run(ThreadedVecEnv, 2, 6, interrupted=0, step=3)
    for (d_obs, d_rew, d_done), (t_obs, t_rew, t_done) in zip(dummy, threaded, strict=True):
        np.testing.assert_array_equal(t_obs[0], d_obs[0])
        assert (t_rew[0], t_done[0]) == (d_rew[0], d_done[0])
    # the other envs continue their episodes (threads: they had stepped in the interrupted
    # step, DummyVecEnv had not reached them): one step ahead of DummyVecEnv's
    for k in range(len(dummy) - 1):
        np.testing.assert_array_equal(threaded[k][0][1:], dummy[k + 1][0][1:])


def test_an_interrupt_in_a_runners_env_propagates_and_the_next_steps_are_dummy_vec_envs() -> None:
    dummy = _interrupted_run(DummyVecEnv, 2, 6, interrupted=1, step=3)
    threaded = _interrupted_run(ThreadedVecEnv, 2, 6, interrupted=1, step=3)
    for (d_obs, d_rew, _), (t_obs, t_rew, _) in zip(dummy, threaded, strict=True):
        np.testing.assert_array_equal(t_obs[:2], d_obs[:2])  # env 0 and env 1 alike
        np.testing.assert_array_equal(t_rew[:2].astype(np.float32), d_rew[:2])


def test_an_interrupted_auto_reset_leaves_the_env_over_as_dummy_vec_env_does() -> None:
    """Ctrl-C in env 0's reset at its episode's end (the second reset): its episode is over
    until a reset, in DummyVecEnv as here; a vector reset starts every env again."""
    for vec_type in (DummyVecEnv, ThreadedVecEnv):
        vec = vec_type(counters(3, interrupted=0, reset=2))
        vec.reset()
        _steps(vec, EPISODE - 1)
        with pytest.raises(KeyboardInterrupt):
            _bounded(lambda vec=vec: vec.step(ACTIONS))
        with pytest.raises(RuntimeError, match="the episode is over"):
            _bounded(lambda vec=vec: vec.step(ACTIONS))
        _bounded(vec.reset)
        (obs, _, _), = _bounded(lambda vec=vec: _steps(vec, 1))  # fmt: skip
        np.testing.assert_array_equal(obs[:, 0], [1.25, 1001.25, 2001.25])
        vec.close()


# ------------------------------------------------------------------ real signals (subprocess)


def interrupt_while_waiting(rounds: int) -> dict[str, int]:
    """``rounds`` times: a runner's env sends SIGINT to the main thread while the main thread
    waits for it (the Ctrl-C lands in the wait, not in env 0's step); then ten steps must
    run. Counts: interrupts raised, rounds whose next steps all ran."""
    main = threading.main_thread().ident
    counts = {"interrupted": 0, "stepped_on": 0}

    class Signalling(Counter):
        armed = False

        def step(self, action: np.ndarray) -> Any:
            if Signalling.armed:
                Signalling.armed = False
                signal.pthread_kill(main, signal.SIGINT)
                time.sleep(0.02)  # the caller is in the wait meanwhile
            return super().step(action)

    for _ in range(rounds):
        vec = ThreadedVecEnv([lambda: Counter(0, 0.0), lambda: Signalling(1)])
        vec.reset()
        Signalling.armed = True
        try:
            vec.step(ACTIONS[:2])
        except KeyboardInterrupt:
            counts["interrupted"] += 1
        for _ in range(10):  # an episode's end and reset included
            vec.step(ACTIONS[:2])
        counts["stepped_on"] += 1
        vec.close()
    return counts


def _real_envs(n: int) -> list[Any]:
    """Factories of ``n`` short PolishSphere envs under the hybrid law (the training's)."""
    from ortho_gym.rl.envs import EnvFactory

    short = {"duration": 0.3, "settle_time": 0.1}
    return [EnvFactory("OrthoGym/PolishSphere-v2", "hybrid", short, seeds=("train", 3, r))
            for r in range(n)]  # fmt: skip


def random_interrupts(rounds: int, seed: int, real: int = 0) -> dict[str, int]:
    """SIGINTs at random times into a stepping main thread; after each, ten steps (a vector
    reset first when an env was left over, as DummyVecEnv would need). Counts.

    An interrupter thread sends each signal once the main thread is inside its ``try`` and
    says so after; the main thread leaves the ``try`` only after that (and an interruptible
    sleep), so every signal lands inside it."""
    rng = np.random.default_rng(seed)
    main = threading.main_thread().ident
    counts = {"interrupted": 0, "over": 0, "stepped_on": 0}
    ready, sent = threading.Semaphore(0), threading.Event()

    def interrupter() -> None:
        for _ in range(rounds):
            ready.acquire()
            time.sleep(float(rng.uniform(0.0, 0.01)))
            signal.pthread_kill(main, signal.SIGINT)
            sent.set()

    vec = ThreadedVecEnv(_real_envs(3) if real else counters(3))
    actions = np.zeros((3, *vec.action_space.shape), dtype=np.float32) if real else ACTIONS
    vec.reset()
    threading.Thread(target=interrupter, daemon=True).start()
    for _ in range(rounds):
        try:
            ready.release()
            while not sent.is_set():
                vec.step(actions)
            time.sleep(0.05)
        except KeyboardInterrupt:
            counts["interrupted"] += 1
            while not sent.is_set():  # (interrupted in release(): not sent yet)
                time.sleep(0.001)
        sent.clear()
        try:
            vec.step(actions)
        except RuntimeError as err:
            assert "episode is over" in str(err), err
            counts["over"] += 1
            vec.reset()
        for _ in range(10):
            vec.step(actions)
        counts["stepped_on"] += 1
    vec.close()
    return counts


def _probe(name: str, *args: int) -> dict[str, int]:
    """Run the function ``name`` of this file in a subprocess with a watchdog: it ends the
    process (exit 3) when it hangs."""
    script = (
        f"import sys, threading, os; sys.path.insert(0, {os.path.dirname(__file__)!r})\n"
        # Ctrl-C raises KeyboardInterrupt even where the parent ignores SIGINT (a job a
        # non-interactive shell started in the background inherits SIG_IGN, which Python keeps)
        "import signal; signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        f"threading.Timer({4 * HANG_S}, lambda: os._exit(3)).start()\n"
        f"import json, test_vec_env_reliability as t\n"
        f"print(json.dumps(t.{name}(*{args!r}))); os._exit(0)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=10 * HANG_S)  # fmt: skip
    assert done.returncode == 0, f"exit {done.returncode} (3: hung):\n{done.stdout}{done.stderr}"
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_ctrl_c_during_the_wait_for_a_runner_leaves_no_step_outstanding() -> None:
    """Before: the runner's step stayed outstanding, and the next step submitted another
    (its wait could never be met: the next step hung)."""
    counts = _probe("interrupt_while_waiting", 5)
    assert counts == {"interrupted": 5, "stepped_on": 5}


def test_random_ctrl_c_never_hangs_the_next_steps() -> None:
    counts = _probe("random_interrupts", 30, 1)
    assert counts["stepped_on"] == 30
    assert counts["interrupted"] == 30


def test_the_render_mode_is_read_from_the_envs() -> None:
    """VecEnv's ``__init__`` asks ``get_attr("render_mode")``, which holds the lock: the lock
    exists before (else the render mode fell back to None with a warning)."""

    class Rendering(Counter):
        render_mode = "rgb_array"

    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        vec = ThreadedVecEnv([lambda: Rendering(0), lambda: Rendering(1)])
    assert vec.render_mode == "rgb_array"
    vec.close()
