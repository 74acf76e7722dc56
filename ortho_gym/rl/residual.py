"""The residual policy: its initialisation at the zero action, and loading it for evaluation.

The env's action is a residual torque added to the base controller's, and the zero action is
exactly the base controller. A residual learner should therefore *start* as the analytic
controller: :func:`init_residual_policy` zeroes the last layer of the policy's mean, so the
deterministic action of the untrained policy is exactly 0 for every observation
(SAC, CrossQ: tanh(μ) with μ ≡ 0; TD3: tanh of a zero layer; PPO: a zero Gaussian mean,
clipped to the bounds), while the gradients still reach that layer (its input features are
not zero).
The exploration noise starts at ``initial_std`` (SAC, CrossQ: the bias of the log σ head,
with its weights zeroed; PPO: the state-independent log σ). Torch and JAX models are reached
through one interface, :func:`~ortho_gym.rl.algorithms.actor_access`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: Suffix of the learned policy's controller name in result files: ``hybrid+residual``.
RESIDUAL_SUFFIX = "+residual"
#: File of the observation normalisation statistics next to a model.
VECNORMALIZE_FILE = "vecnormalize.pkl"


def residual_name(base: str) -> str:
    """The name of a residual policy on ``base`` in result files (``"hybrid+residual"``)."""
    return f"{base}{RESIDUAL_SUFFIX}"


def init_residual_policy(model: Any, algo: str, initial_std: float | None) -> None:
    """Make the deterministic action of ``model`` exactly zero; set the initial noise.

    Parameters
    ----------
    model
        A freshly built model of ``algo`` (torch or JAX, through
        :func:`~ortho_gym.rl.algorithms.actor_access`).
    algo
        Its registry name (:data:`~ortho_gym.rl.algorithms.ALGORITHMS`), checked.
    initial_std
        Initial standard deviation of the exploration Gaussian (before the tanh), or None
        to keep the library's initialisation of it. Unused by TD3 (its noise is
        ``noise_std``).
    """
    from .algorithms import actor_access, algorithm

    algorithm(algo)
    actor_access(model).zero_residual(model, initial_std)


@dataclass(frozen=True)
class LoadedPolicy:
    """A trained residual ready to act: the SB3 model and its observation normalisation.

    Parameters
    ----------
    model
        The SB3 model (``SAC``, ``TD3`` or ``PPO``), on the CPU.
    obs_rms
        ``VecNormalize`` statistics to apply to observations, or None.
    model_path
        The file it was loaded from.
    """

    model: Any
    obs_rms: Any
    clip_obs: float
    epsilon: float
    model_path: Path

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic residual action for one observation."""
        x = np.asarray(obs, dtype=np.float32)
        if self.obs_rms is not None:
            x = np.clip(
                (x - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon),
                -self.clip_obs,
                self.clip_obs,
            ).astype(np.float32)
        action, _ = self.model.predict(x, deterministic=True)
        return np.asarray(action, dtype=np.float32)


def load_policy(model_path: Path, algo: str, vecnormalize_path: Path | None) -> LoadedPolicy:
    """Load a saved residual policy (CPU) and, when given, its ``VecNormalize`` statistics."""
    import pickle

    from .algorithms import algorithm_class

    model = algorithm_class(algo).load(str(model_path), device="cpu")
    obs_rms = None
    clip_obs, epsilon = 10.0, 1e-8
    if vecnormalize_path is not None:
        with open(vecnormalize_path, "rb") as handle:
            vec_normalize = pickle.load(handle)  # written by VecNormalize.save
        if vec_normalize.norm_obs:
            obs_rms = vec_normalize.obs_rms
            clip_obs = float(vec_normalize.clip_obs)
            epsilon = float(vec_normalize.epsilon)
    return LoadedPolicy(model, obs_rms, clip_obs, epsilon, Path(model_path))


@dataclass(frozen=True)
class ResidualPolicySource:
    """A saved residual as a contender (:class:`~ortho_gym.evaluation.PolicySource`).

    Picklable: worker processes load the model themselves, once (:meth:`load`).

    name: the label of its rows (``"<controller>+residual"``); controller: the base
    controller it acts on; model_path, algo, vecnormalize_path: what :func:`load_policy`
    loads; sha256: the model file's hash, which makes two sources the same policy.
    """

    name: str
    controller: str
    model_path: str
    algo: str
    vecnormalize_path: str | None
    sha256: str

    def identity(self) -> dict[str, Any]:
        """The model's hash and algorithm (what a resumed run must match)."""
        return {"model_sha256": self.sha256, "algo": self.algo}

    def load(self) -> Callable[[np.ndarray], np.ndarray]:
        """The deterministic residual action of the loaded policy."""
        stats = Path(self.vecnormalize_path) if self.vecnormalize_path else None
        return load_policy(Path(self.model_path), self.algo, stats).act
