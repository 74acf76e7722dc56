"""A vector env whose envs step at the same time on threads of the training process.

An ortho-gym step spends most of its time in compiled tick loops (``envs/tick_loop.py``)
that call PyBullet's and Pinocchio's C functions and release the GIL (numba ``nogil``), so
envs stepped on threads run their physics in parallel while their Python parts (observation,
reward, info) take turns on the GIL. Each env has its own PyBullet ``DIRECT`` client, robot
model and controller buffers: nothing of one env's tick is shared with another's (PyBullet's
``DIRECT`` clients are independent and may run one per thread).

Against SB3's ``SubprocVecEnv`` it saves, per step and per env, pickling the action and the
step's result, two pipe messages and the wake-ups of sleeping processes; a virtual machine's
CPUs pay a wake-up dearly (0.2–0.5 ms each, measured on the 2-core KVM of the README's
performance table, where one env step is about 2 ms). A thread woken through a lock pays it
too (0.22 ms to start the other env's step, as much again to hand its end back), so the
threads here hand work over through counters they poll for up to ``spin`` seconds
(``time.sleep(0)`` between polls, which gives up the GIL and the CPU to whoever needs them)
before they block on an ``Event``: between the steps of a rollout nobody sleeps, and a
runner waiting longer (the learner's gradient steps) costs nothing after ``spin``.

What it cannot parallelise is the Python part of a step (20–28 % of it), so on many
cores with many envs processes scale further: :func:`ortho_gym.rl.envs.make_training_vec_env`
takes threads for up to :data:`THREADED_MAX_ENVS` envs.

The envs are the ``DummyVecEnv``'s (SB3's in-process vector env), stepped in the same order
of operations each, so every observation, reward and info is the one ``SubprocVecEnv`` (the
training's vector env before this one) gives for the same env factories: only the wall time
differs. The rewards are float64 as ``SubprocVecEnv``'s (it stacks the envs' Python floats),
where ``DummyVecEnv`` stores them in a float32 buffer: the same once stored in SB3's rollout
or replay buffers (float32), but not to ``VecNormalize``'s running return.

Interruptions and other threads
-------------------------------
A ``KeyboardInterrupt`` (Ctrl-C) reaches the calling thread only, anywhere in a step: in env
0's step (then the runners' steps are waited for, and it is raised), or while waiting for a
runner (then it is raised at once and the runner's step goes on). Either way the next call
(``step``, ``reset``, ``close``, ``env_method``…) first waits for every step still under way,
so a runner never has two steps outstanding. As with ``DummyVecEnv``, the interrupted step
returns nothing, the next step steps every env again, and an env interrupted inside its own
``step`` or ``reset`` is in whatever state the interruption left it (an episode ended whose
reset was interrupted is over until a reset, in both).

``close()`` may be called from another thread: it takes the lock that every step holds, so
it waits for the step under way (at most one step, ~2 ms) and the stepping thread's next step
finds the envs closed; the runners are never stopped under a submitted step (which left the
caller waiting forever for a step that no thread would run). A closed vector env steps as a
``DummyVecEnv`` does, on the calling thread: its closed envs raise, naming it.
"""

from __future__ import annotations

import contextlib
import threading
import time
import weakref
from collections.abc import Callable, Iterator, Sequence
from copy import deepcopy
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

#: ``make_training_vec_env`` steps up to this many envs on threads, more in processes. With
#: a step of P = 0.35 ms of Python and K = 1.25 ms of compiled ticks (PolishSphere here), k
#: threads take about k·P + K a vector step, k worker processes (0.7× the env in the main
#: process each, plus ~0.1 ms of the main's per worker) about (P + K)/0.7 + 0.1 k: threads
#: are ahead up to 3 envs and the two break even near 4, given as many cores as envs
#: (measured on 2 cores: 4 envs on threads 1.31–1.39× one env, in processes 1.13–1.17×).
THREADED_MAX_ENVS = 4
#: Seconds a thread polls for its next step (or the caller for a step's end) before it blocks.
DEFAULT_SPIN_S = 0.002
#: The ``go`` counter's value that ends a runner thread.
_STOP = -1


def _poll(read: Callable[[], int], value: int, spin: float) -> bool:
    """Poll ``read()`` for up to ``spin`` seconds until it equals ``value``, yielding the GIL
    and the CPU in between; whether it did."""
    if read() == value:
        return True
    end = time.perf_counter() + spin
    while time.perf_counter() < end:
        time.sleep(0)
        if read() == value:
            return True
    return False


class _Runner:
    """A thread that runs ``work()`` each time :meth:`submit` is called.

    ``go`` counts the submitted runs and ``done`` the finished ones (ints, assigned under the
    GIL); the events wake a thread that stopped polling. One run is outstanding at a time.
    """

    def __init__(self, work: Callable[[], None], spin: float, name: str) -> None:
        self._work = work
        self._spin = spin
        self._go = 0
        self._done = 0
        self._go_event = threading.Event()
        self._done_event = threading.Event()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        seen = 0
        while True:
            # The caller submits run seen + 1, or _STOP.
            if not (_poll(self._read_go, seen + 1, self._spin) or self._go == _STOP):
                while self._go == seen:
                    self._go_event.wait()
                    self._go_event.clear()
            seen = self._go
            if seen == _STOP:
                return
            try:
                self._work()
            except BaseException as exc:  # handed to the caller by wait()
                self.error = exc
            self._done = seen
            self._done_event.set()

    def _read_go(self) -> int:
        return self._go

    def _read_done(self) -> int:
        return self._done

    def submit(self) -> None:
        """Start one run of ``work`` (the previous one must have been waited for: see
        :meth:`wait`, which a caller interrupted before it returned calls again)."""
        self.error = None
        self._done_event.clear()
        self._go += 1
        self._go_event.set()

    def wait(self) -> BaseException | None:
        """Wait for the submitted run to finish; the exception it raised, if any. Returns at
        once when it has finished already (so it may be called again after an interrupt)."""
        target = self._go
        if not _poll(self._read_done, target, self._spin):
            # wake the runner: a submit() interrupted between its count and its event
            # would leave it asleep on a run it has not seen
            self._go_event.set()
            while self._done != target:
                self._done_event.wait()
                self._done_event.clear()  # (a set left over from the previous run)
        return self.error

    def stop(self) -> None:
        """End the thread (after the run under way, if any), and wait for it unless called
        on it (a garbage collection there). A run submitted but not started is dropped, so
        wait for it first (as ``ThreadedVecEnv.close`` does)."""
        self._go = _STOP
        self._go_event.set()
        if threading.current_thread() is not self._thread:
            self._thread.join()


def _stop_runners(runners: Sequence[_Runner]) -> None:
    for runner in runners:
        runner.stop()


class ThreadedVecEnv(DummyVecEnv):
    """SB3's ``DummyVecEnv`` with its envs' steps run concurrently: env 0 on the calling
    thread, every other env on a runner thread of its own.

    Parameters
    ----------
    env_fns
        Functions that build the envs, as for ``DummyVecEnv``.
    spin
        Seconds a thread polls before it blocks (:data:`DEFAULT_SPIN_S`; 0 = block at
        once, as a thread pool does).

    ``step_wait`` returns when every env has stepped (and reset, where its episode ended);
    an exception raised by an env's step is raised there once every env has finished its
    step (the first env's in index order). ``reset``, ``get_attr``, ``env_method`` and the
    rest are ``DummyVecEnv``'s, run on the calling thread while the runners wait. Every
    call holds a lock (``close()`` from another thread waits for the step under way) and
    first waits for any step left under way by an interrupt (see the module's notes).
    """

    def __init__(
        self, env_fns: list[Callable[[], gym.Env[Any, Any]]], spin: float = DEFAULT_SPIN_S
    ) -> None:
        if not spin >= 0:
            raise ValueError(f"spin must be ≥ 0 seconds, got {spin!r}")
        self._lock = threading.RLock()  # (before VecEnv's __init__, which calls get_attr)
        # Python's locks are not fair: close() says it is waiting first, and step_wait and
        # reset let it go before they take the lock again (as ContactEnv does).
        self._close_pending = threading.Event()
        self._close_finished = threading.Event()
        self._closed = False
        self._runners: list[_Runner] = []
        super().__init__(env_fns)
        self.buf_rews = np.zeros((self.num_envs,), dtype=np.float64)  # as SubprocVecEnv's
        self._runners = [
            _Runner(self._stepper(i), spin, f"ortho-gym-env-{i}") for i in range(1, self.num_envs)
        ]
        # The runners hold the vector env weakly: one dropped without close() is collected,
        # and its runners end with it (its envs then close as a DummyVecEnv's do).
        self._stop = weakref.finalize(self, _stop_runners, self._runners)

    def _stepper(self, env_idx: int) -> Callable[[], None]:
        """``_step_env(env_idx)`` of this vector env, without a reference to it."""
        vec = weakref.ref(self)

        def step() -> None:
            alive = vec()
            if alive is not None:
                alive._step_env(env_idx)

        return step

    def _step_env(self, env_idx: int) -> None:
        """``DummyVecEnv.step_wait``'s body for one env: step, reset at an episode's end,
        store into the buffers at ``env_idx`` (each env writes only its own entries)."""
        obs, reward, terminated, truncated, info = self.envs[env_idx].step(self.actions[env_idx])
        self.buf_rews[env_idx] = reward
        self.buf_infos[env_idx] = info
        self.buf_dones[env_idx] = terminated or truncated
        info["TimeLimit.truncated"] = truncated and not terminated
        if self.buf_dones[env_idx]:
            info["terminal_observation"] = obs
            obs, self.reset_infos[env_idx] = self.envs[env_idx].reset()
        self._save_obs(env_idx, obs)

    @contextlib.contextmanager
    def _idle(self) -> Iterator[None]:
        """Hold the lock, with no runner step under way (one left by an interrupt is waited
        for, its outcome dropped: the step it belonged to raised)."""
        with self._lock:
            for runner in self._runners:
                runner.wait()
            yield

    def step_wait(self) -> VecEnvStepReturn:
        if self._close_pending.is_set():
            self._close_finished.wait()
        with self._lock:  # (_idle(), without a generator's cost on every step)
            for runner in self._runners:
                runner.wait()
            if self._closed:  # no runners: DummyVecEnv's steps, whose closed envs raise
                return super().step_wait()
            return self._threaded_step()

    def _threaded_step(self) -> VecEnvStepReturn:
        """:meth:`step_wait` with the runners: env 0 here, the others on their threads."""
        for runner in self._runners:
            runner.submit()
        errors: list[BaseException | None] = []
        try:
            self._step_env(0)
            errors.append(None)
        except BaseException as exc:  # raised once every env has stepped
            errors.append(exc)
        errors.extend(runner.wait() for runner in self._runners)
        for error in errors:
            if error is not None:
                raise error
        return (
            self._obs_from_buf(),
            np.copy(self.buf_rews),
            np.copy(self.buf_dones),
            deepcopy(self.buf_infos),
        )

    def reset(self) -> VecEnvObs:
        if self._close_pending.is_set():
            self._close_finished.wait()
        with self._idle():
            return super().reset()

    def get_images(self) -> Sequence[np.ndarray | None]:
        with self._idle():
            return super().get_images()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        with self._idle():
            return super().get_attr(attr_name, indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        with self._idle():
            super().set_attr(attr_name, value, indices)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        with self._idle():
            return super().env_method(method_name, *method_args, indices=indices, **method_kwargs)

    def close(self) -> None:
        """Stop the runners and close the envs; from another thread, once the step under
        way has ended (and before the stepping thread's next step). A second call closes the
        envs again (a no-op for ours)."""
        self._close_pending.set()
        try:
            with self._idle():
                self._closed = True
                self._stop()  # once: a second close() finds the runners ended
                self._runners = []
                super().close()
        finally:
            self._close_finished.set()
