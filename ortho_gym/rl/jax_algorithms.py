# ruff: noqa: E402  (jax is imported after the compilation cache's environment is set)
"""The JAX learners (``sbx-rl``, extra ``rl-jax``) with the residual's anchor and access.

sbx's SAC and CrossQ keep their networks as immutable flax parameter trees in
``model.policy.actor_state`` (a ``TrainState``; CrossQ's also carries the batch-renorm
statistics), not as torch modules. :class:`JaxActorAccess` gives the residual's set-up what it
needs from them, as :class:`~ortho_gym.rl.algorithms.TorchActorAccess` does for SB3:

* the zero residual: the mean head (the second last ``Dense`` layer of the squashed Gaussian
  actor: ``mean = Dense(n)(x)``, then ``log_std = Dense(n)(x)``) zeroed, so tanh(μ) ≡ 0;
* the initial noise: the log σ head's kernel zeroed and its bias log(``initial_std``);
* the critic warm-up's snapshot and restore of the actor's parameters (and batch statistics),
  without its optimizer state (as a torch ``state_dict`` of the actor module).

:class:`ResidualCrossQ` and :class:`ResidualSbxSAC` add the anchor β E‖μ(s)‖²/n to the actor
loss (μ the pre-tanh mean, as :class:`~ortho_gym.rl.algorithms.ResidualSAC`). β rides in the
actor's train state (:class:`ResidualTrainState`, a traced leaf), so the jit-compiled update
reads it without a recompile per value and a saved model keeps it.

Import this module only with the extra installed (it imports jax). XLA compiles each update
once per process (10-30 s here); compiled programs are kept on disk in
:data:`COMPILATION_CACHE` (``JAX_COMPILATION_CACHE_DIR`` when set), so the runs of a suite
and the tests compile once.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Any

#: jax's persistent compilation cache, unless ``JAX_COMPILATION_CACHE_DIR`` says otherwise.
COMPILATION_CACHE = Path.home() / ".cache" / "ortho-gym" / "jax"
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(COMPILATION_CACHE))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")

import flax
import jax
import jax.numpy as jnp
import numpy as np
from flax.training.train_state import TrainState
from sbx import SAC as SbxSAC
from sbx import CrossQ
from sbx.common.type_aliases import BatchNormTrainState


class ResidualTrainState(TrainState):
    """sbx's actor ``TrainState`` with β, the weight of the anchor on the pre-tanh mean."""

    residual_l2: jax.Array


class ResidualBatchNormTrainState(BatchNormTrainState):
    """sbx CrossQ's actor state (with batch statistics) with β."""

    residual_l2: jax.Array


def _with_residual_l2(state: Any, beta: float) -> Any:
    """``state`` as a train state that carries β (float32, a pytree leaf)."""
    cls = ResidualBatchNormTrainState if hasattr(state, "batch_stats") else ResidualTrainState
    fields = {f.name: getattr(state, f.name) for f in dataclasses.fields(state)}
    fields["residual_l2"] = jnp.asarray(beta, dtype=jnp.float32)
    return cls(**fields)


def _residual_l2(state: Any) -> jax.Array:
    """β of a train state (0 for one without it: the library's loss exactly)."""
    return getattr(state, "residual_l2", jnp.asarray(0.0, dtype=jnp.float32))


def _check_beta(beta: float) -> float:
    if not (np.isfinite(beta) and beta >= 0):
        raise ValueError(f"residual_l2 must be ≥ 0, got {beta!r}")
    return float(beta)


# ---------------------------------------------------------------------------- learners
class ResidualCrossQ(CrossQ):
    """sbx's CrossQ with the anchor β E‖μ(s)‖²/n in the actor loss (module docstring).

    CrossQ (Bhatt et al., ICLR 2024): no target networks; the critic sees the batch of
    (s, a) and (s', a') concatenated through batch renormalization, so both share the same
    statistics, and the TD target is the critic's own (stop-gradient) value at (s', a').
    ``residual_l2`` = β = 0 is sbx's CrossQ exactly; every other argument is sbx's (same
    defaults).
    """

    def __init__(
        self,
        policy: Any,
        env: Any,
        learning_rate: Any = 1e-3,
        qf_learning_rate: float | None = None,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        gamma: float = 0.99,
        train_freq: Any = 1,
        gradient_steps: int = 1,
        policy_delay: int = 3,
        action_noise: Any = None,
        replay_buffer_class: Any = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        n_steps: int = 1,
        ent_coef: Any = "auto",
        target_entropy: Any = "auto",
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        use_sde_at_warmup: bool = False,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        param_resets: list[int] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: str = "auto",
        _init_setup_model: bool = True,
        residual_l2: float = 0.0,
    ) -> None:
        self.residual_l2 = _check_beta(residual_l2)
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            qf_learning_rate=qf_learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            policy_delay=policy_delay,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            n_steps=n_steps,
            ent_coef=ent_coef,
            target_entropy=target_entropy,
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            use_sde_at_warmup=use_sde_at_warmup,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            param_resets=param_resets,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=_init_setup_model,
        )

    def _setup_model(self) -> None:
        super()._setup_model()
        self.policy.actor_state = _with_residual_l2(self.policy.actor_state, self.residual_l2)

    @staticmethod
    @jax.jit
    def update_actor(
        actor_state: Any,
        qf_state: Any,
        ent_coef_state: TrainState,
        observations: jax.Array,
        key: jax.Array,
    ) -> tuple[Any, Any, jax.Array, jax.Array, jax.Array]:
        """sbx 0.28's ``CrossQ.update_actor`` with β‖μ‖²/n added to the loss."""
        key, dropout_key, noise_key = jax.random.split(key, 3)
        beta = _residual_l2(actor_state)

        def actor_loss(
            params: flax.core.FrozenDict, batch_stats: flax.core.FrozenDict
        ) -> tuple[jax.Array, tuple[jax.Array, Any]]:
            dist, state_updates = actor_state.apply_fn(
                {"params": params, "batch_stats": batch_stats},
                observations,
                mutable=["batch_stats"],
                train=True,
            )
            actor_actions = dist.sample(seed=noise_key)
            log_prob = dist.log_prob(actor_actions).reshape(-1, 1)
            qf_pi = qf_state.apply_fn(
                {"params": qf_state.params, "batch_stats": qf_state.batch_stats},
                observations,
                actor_actions,
                rngs={"dropout": dropout_key},
                train=False,
            )
            min_qf_pi = jnp.min(qf_pi, axis=0)
            ent_coef_value = ent_coef_state.apply_fn({"params": ent_coef_state.params})
            loss = (ent_coef_value * log_prob - min_qf_pi).mean()
            loss = loss + beta * jnp.mean(dist.distribution.mean() ** 2)
            return loss, (-log_prob.mean(), state_updates)

        (loss_value, (entropy, state_updates)), grads = jax.value_and_grad(
            actor_loss, has_aux=True
        )(actor_state.params, actor_state.batch_stats)
        actor_state = actor_state.apply_gradients(grads=grads)
        actor_state = actor_state.replace(batch_stats=state_updates["batch_stats"])
        return actor_state, qf_state, loss_value, key, entropy


class ResidualSbxSAC(SbxSAC):
    """sbx's SAC with the anchor β E‖μ(s)‖²/n in the actor loss (β = 0: sbx's SAC).

    Every other argument is sbx's (same defaults).
    """

    def __init__(
        self,
        policy: Any,
        env: Any,
        learning_rate: Any = 3e-4,
        qf_learning_rate: float | None = None,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: Any = 1,
        gradient_steps: int = 1,
        policy_delay: int = 1,
        action_noise: Any = None,
        replay_buffer_class: Any = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        n_steps: int = 1,
        ent_coef: Any = "auto",
        target_entropy: Any = "auto",
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        use_sde_at_warmup: bool = False,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        param_resets: list[int] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: str = "auto",
        _init_setup_model: bool = True,
        residual_l2: float = 0.0,
    ) -> None:
        self.residual_l2 = _check_beta(residual_l2)
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            qf_learning_rate=qf_learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            policy_delay=policy_delay,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            n_steps=n_steps,
            ent_coef=ent_coef,
            target_entropy=target_entropy,
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            use_sde_at_warmup=use_sde_at_warmup,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            param_resets=param_resets,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=_init_setup_model,
        )

    def _setup_model(self) -> None:
        super()._setup_model()
        self.policy.actor_state = _with_residual_l2(self.policy.actor_state, self.residual_l2)

    @staticmethod
    @jax.jit
    def update_actor(
        actor_state: Any,
        qf_state: Any,
        ent_coef_state: TrainState,
        observations: jax.Array,
        key: jax.Array,
    ) -> tuple[Any, Any, jax.Array, jax.Array, jax.Array]:
        """sbx 0.28's ``SAC.update_actor`` with β‖μ‖²/n added to the loss."""
        key, dropout_key, noise_key = jax.random.split(key, 3)
        beta = _residual_l2(actor_state)

        def actor_loss(params: flax.core.FrozenDict) -> tuple[jax.Array, jax.Array]:
            dist = actor_state.apply_fn(params, observations)
            actor_actions = dist.sample(seed=noise_key)
            log_prob = dist.log_prob(actor_actions).reshape(-1, 1)
            qf_pi = qf_state.apply_fn(
                qf_state.params, observations, actor_actions, rngs={"dropout": dropout_key}
            )
            min_qf_pi = jnp.min(qf_pi, axis=0)
            ent_coef_value = ent_coef_state.apply_fn({"params": ent_coef_state.params})
            loss = (ent_coef_value * log_prob - min_qf_pi).mean()
            loss = loss + beta * jnp.mean(dist.distribution.mean() ** 2)
            return loss, -log_prob.mean()

        (loss_value, entropy), grads = jax.value_and_grad(actor_loss, has_aux=True)(
            actor_state.params
        )
        actor_state = actor_state.apply_gradients(grads=grads)
        return actor_state, qf_state, loss_value, key, entropy


# ---------------------------------------------------------------------------- access
def _layers(params: Any) -> dict[str, Any]:
    """The layer dict of an actor's parameters (SAC nests it under ``"params"``)."""
    return dict(params["params"]) if "params" in params else dict(params)


def _heads(layers: dict[str, Any]) -> tuple[str, str]:
    """Names of the mean and log σ heads: the last two ``Dense`` layers, in that order."""
    dense = sorted((k for k in layers if k.startswith("Dense_")), key=lambda k: int(k[6:]))
    if len(dense) < 2:
        raise ValueError(f"not a squashed Gaussian actor: layers {sorted(layers)}")
    return dense[-2], dense[-1]


def _rebuild(params: Any, layers: dict[str, Any]) -> Any:
    return {**params, "params": layers} if "params" in params else layers


@dataclasses.dataclass(frozen=True)
class JaxActorAccess:
    """What the residual's set-up reads and writes in an sbx model's actor."""

    def zero_residual(self, model: Any, initial_std: float | None) -> None:
        """μ ≡ 0 (mean head zeroed); log σ ≡ log(``initial_std``) when given."""
        state = model.policy.actor_state
        layers = _layers(state.params)
        mean, log_std = _heads(layers)
        layers[mean] = jax.tree_util.tree_map(jnp.zeros_like, layers[mean])
        if initial_std is not None:
            head = dict(layers[log_std])
            head["kernel"] = jnp.zeros_like(head["kernel"])
            head["bias"] = jnp.full_like(head["bias"], math.log(initial_std))
            layers[log_std] = head
        model.policy.actor_state = state.replace(params=_rebuild(state.params, layers))

    def snapshot(self, model: Any) -> Any:
        """The actor's parameters (and batch statistics): immutable arrays, no copy needed."""
        state = model.policy.actor_state
        return (state.params, getattr(state, "batch_stats", None))

    def restore(self, model: Any, saved: Any) -> None:
        """Put the parameters of :meth:`snapshot` back (the optimizer state goes on)."""
        params, batch_stats = saved
        state = model.policy.actor_state.replace(params=params)
        if batch_stats is not None:
            state = state.replace(batch_stats=batch_stats)
        model.policy.actor_state = state

    def mean_head(self, model: Any) -> np.ndarray:
        """The mean head's kernel and bias, flattened (tests: the residual at zero)."""
        layers = _layers(model.policy.actor_state.params)
        head = layers[_heads(layers)[0]]
        return np.concatenate([np.ravel(head["kernel"]), np.ravel(head["bias"])])
