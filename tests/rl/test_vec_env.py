"""``ThreadedVecEnv``: the episodes of ``DummyVecEnv``, stepped on threads; errors; the kinds."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from ortho_gym.rl import envs as rl_envs
from ortho_gym.rl.train import TrainConfig
from ortho_gym.rl.vec_env import THREADED_MAX_ENVS, ThreadedVecEnv

#: Short episodes, so that the envs end and reset within the steps compared.
KWARGS = {"duration": 0.3}


def factories(env_id: str, controller: str, n: int) -> list[rl_envs.EnvFactory]:
    return [
        rl_envs.EnvFactory(env_id, controller, KWARGS, seeds=("train", 3, rank))
        for rank in range(n)
    ]


def rollout(vec: Any, steps: int, seed: int = 0) -> list[tuple[Any, ...]]:
    """(obs, rewards, dones, infos) of ``steps`` vector steps of seeded random residuals,
    after the reset's (obs,); the rewards as float64 (``DummyVecEnv`` gives float32)."""
    rng = np.random.default_rng(seed)
    low, high = vec.action_space.low, vec.action_space.high
    out: list[tuple[Any, ...]] = [(vec.reset(),)]
    for _ in range(steps):
        action = rng.uniform(low, high, size=(vec.num_envs, *low.shape)).astype(np.float32)
        obs, rewards, dones, infos = vec.step(0.3 * action)
        if isinstance(vec, DummyVecEnv) and not isinstance(vec, ThreadedVecEnv):
            assert rewards.dtype == np.float32
            rewards = rewards.astype(np.float64)  # the env's float, rounded to float32
        out.append((obs, rewards, dones, infos))
    vec.close()
    return out


#: Monitor's ``info["episode"]["t"]``: the wall time since the env was built.
WALL_CLOCK = "['episode']['t']"


def assert_same(a: Any, b: Any, where: str = "") -> None:
    """Equal bit for bit: arrays element by element (NaN-free), dicts key by key (but the
    wall time of :data:`WALL_CLOCK`)."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            if f"{where}[{key!r}]".endswith(WALL_CLOCK):
                continue
            assert_same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b, where


@pytest.mark.parametrize(
    ("env_id", "controller", "spin"),
    [
        ("OrthoGym/PolishSphere-v2", "hybrid", 0.002),
        ("OrthoGym/GrindCylinder-v2", "adaptive", 0.0),
        ("OrthoGym/PlanarCircle-v2", "ilc", 0.002),
    ],
)
def test_threads_give_the_episodes_of_dummy_vec_env(
    env_id: str, controller: str, spin: float
) -> None:
    """Three envs on threads against the same three stepped one after the other: every
    observation, done and info (terminal observations, the episodes' metrics) equal bit for
    bit, over several episode ends, the rewards once rounded to ``DummyVecEnv``'s float32
    (spin 0 takes the blocking hand-over)."""
    steps = 40
    threaded = rollout(ThreadedVecEnv(list(factories(env_id, controller, 3)), spin=spin), steps)
    serial = rollout(DummyVecEnv(list(factories(env_id, controller, 3))), steps)
    threaded[1:] = [(o, r.astype(np.float32).astype(np.float64), *x) for o, r, *x in threaded[1:]]
    assert_same(threaded, serial)
    ends = sum(int(step[2].sum()) for step in serial[1:])
    assert ends >= 3, ends  # the episodes ended and reset on the threads too


class _Failing(gym.Wrapper[Any, Any, Any, Any]):
    """Raises from ``step`` number ``at`` (1-based)."""

    def __init__(self, env: gym.Env[Any, Any], at: int, message: str) -> None:
        super().__init__(env)
        self._at, self._message, self._count = at, message, 0

    def step(self, action: Any) -> Any:
        self._count += 1
        if self._count == self._at:
            raise RuntimeError(self._message)
        return self.env.step(action)


def _failing(factory: rl_envs.EnvFactory, at: int, message: str) -> Callable[[], gym.Env]:
    return lambda: _Failing(factory(), at, message)


@pytest.mark.parametrize("spin", [0.0, 0.002])
def test_an_env_error_is_raised_after_every_env_stepped(spin: float) -> None:
    """The error of env 2's step (a runner thread) reaches ``step``; env 0's wins when both
    fail in one step; the vector env then still steps and closes."""
    base = factories("OrthoGym/PlanarCircle-v2", "hybrid", 3)
    vec = ThreadedVecEnv(
        [_failing(base[0], 3, "env 0"), base[1], _failing(base[2], 2, "env 2")], spin=spin
    )
    vec.reset()
    zeros = np.zeros((3, *vec.action_space.shape), dtype=np.float32)
    vec.step(zeros)
    with pytest.raises(RuntimeError, match="env 2"):
        vec.step(zeros)
    with pytest.raises(RuntimeError, match="env 0"):
        vec.step(zeros)
    obs, *_ = vec.step(zeros)
    assert obs.shape == (3, *vec.observation_space.shape)
    vec.close()


def _runner_threads() -> int:
    return sum(t.name.startswith("ortho-gym-env-") for t in threading.enumerate())


def test_close_ends_the_runner_threads() -> None:
    before = _runner_threads()
    vec = ThreadedVecEnv(list(factories("OrthoGym/PlanarCircle-v2", "hybrid", 3)))
    assert _runner_threads() == before + 2  # env 0 steps on the calling thread
    vec.reset()
    vec.step(np.zeros((3, *vec.action_space.shape), dtype=np.float32))
    vec.close()
    assert _runner_threads() == before
    vec.close()  # a second close does nothing more


def test_a_dropped_vector_env_is_collected_with_its_threads() -> None:
    """Without close(): the runners do not keep the vector env (and its PyBullet clients)
    alive; they end when it is collected."""
    import gc
    import weakref

    before = _runner_threads()
    vec = ThreadedVecEnv(list(factories("OrthoGym/PlanarCircle-v2", "hybrid", 2)), spin=0.0)
    vec.reset()
    vec.step(np.zeros((2, *vec.action_space.shape), dtype=np.float32))
    world = weakref.ref(vec.envs[1].unwrapped.world)
    del vec
    gc.collect()
    assert _runner_threads() == before
    assert world() is None


def test_bad_spin_is_refused() -> None:
    with pytest.raises(ValueError, match="spin must be ≥ 0"):
        ThreadedVecEnv(list(factories("OrthoGym/PlanarCircle-v2", "hybrid", 2)), spin=-1.0)


def test_training_vec_env_kinds() -> None:
    env_id = "OrthoGym/PlanarCircle-v2"

    def build(n: int, kind: str) -> Any:
        return rl_envs.make_training_vec_env(env_id, "hybrid", KWARGS, n, 0, vec_env=kind)

    for n, kind, expected in [
        (1, "thread", DummyVecEnv),
        (2, "auto", ThreadedVecEnv),
        (THREADED_MAX_ENVS, "auto", ThreadedVecEnv),
        (2, "thread", ThreadedVecEnv),
    ]:
        vec = build(n, kind)
        assert type(vec) is expected, (n, kind)
        vec.close()
    with pytest.raises(ValueError, match="unknown vec env 'pool'; valid: auto, thread, process"):
        build(2, "pool")
    with pytest.raises(ValueError, match="unknown vec env 'pool'"):
        TrainConfig(env_id=env_id, out_dir=".", vec_env="pool").validate()


def test_process_and_thread_training_envs_give_the_same_episodes() -> None:
    """The training's two kinds of vector env (workers spawned: ~10 s) step the same
    episodes, bit for bit (the rewards float64 in both): the kind changes the wall time
    only."""
    env_id = "OrthoGym/PlanarCircle-v2"
    built = {
        kind: rl_envs.make_training_vec_env(env_id, "hybrid", KWARGS, 2, 5, vec_env=kind)
        for kind in ("thread", "process")
    }
    assert isinstance(built["process"], SubprocVecEnv)
    threaded, processes = (rollout(built[kind], 25) for kind in ("thread", "process"))
    assert_same(threaded, processes)
