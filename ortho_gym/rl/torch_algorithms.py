"""SAC with the residual anchored at the base controller (torch, the ``rl`` extra).

:class:`ResidualSAC` is stable-baselines3's SAC with one term added to the actor loss:

    L_π = E_s[ α log π(a|s) − min_i Q_i(s, a) ] + β E_s[ ‖μ(s)‖² / n ]

with μ(s) the mean of the Gaussian *before* the tanh squashing and n the action dimension.
The residual is anchored at zero — at the base controller — in the directions where the
critic's action gradient is small (noise, early in training): an actor following an
untrained critic otherwise drives its mean into tanh saturation, where the gradient through
the tanh vanishes and the policy stays at a bang-bang residual that pushes the tool off the
surface (observed on PolishSphere under a payload; see docs/residual_rl.md). Unlike a
penalty on the squashed action, the penalty on μ keeps its gradient in saturation.
``residual_l2`` = β = 0 is SB3's SAC exactly. Everything else (saving, loading,
``SAC.load`` of a saved model) is SB3's.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.utils import polyak_update
from torch.nn import functional as F


class ResidualSAC(SAC):
    """SAC with the residual penalty β E‖μ(s)‖²/n in the actor loss (module docstring).

    Parameters
    ----------
    policy, env
        As for :class:`stable_baselines3.SAC`.
    residual_l2
        β ≥ 0, the weight of the penalty on the pre-tanh mean (0 = plain SAC).
    learning_rate, buffer_size, learning_starts, batch_size, tau, gamma, train_freq,
    gradient_steps, action_noise, replay_buffer_class, replay_buffer_kwargs,
    optimize_memory_usage, n_steps, ent_coef, target_update_interval, target_entropy, use_sde,
    sde_sample_freq, use_sde_at_warmup, stats_window_size, tensorboard_log, policy_kwargs,
    verbose, seed, device, _init_setup_model
        As for :class:`stable_baselines3.SAC` (same defaults).
    """

    def __init__(
        self,
        policy: Any,
        env: Any,
        learning_rate: Any = 3e-4,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: Any = 1,
        gradient_steps: int = 1,
        action_noise: Any = None,
        replay_buffer_class: Any = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        ent_coef: Any = "auto",
        target_update_interval: int = 1,
        target_entropy: Any = "auto",
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        use_sde_at_warmup: bool = False,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: Any = "auto",
        _init_setup_model: bool = True,
        residual_l2: float = 0.0,
    ) -> None:
        if not (np.isfinite(residual_l2) and residual_l2 >= 0):
            raise ValueError(f"residual_l2 must be ≥ 0, got {residual_l2!r}")
        self.residual_l2 = float(residual_l2)
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            ent_coef=ent_coef,
            target_update_interval=target_update_interval,
            target_entropy=target_entropy,
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            use_sde_at_warmup=use_sde_at_warmup,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=_init_setup_model,
        )

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """SB3 2.9's ``SAC.train`` with the residual penalty added to the actor loss."""
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        self._update_learning_rate(optimizers)

        ent_coef_losses, ent_coefs = [], []
        actor_losses, critic_losses, penalties = [], [], []
        beta = getattr(self, "residual_l2", 0.0)

        for gradient_step in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
            if self.use_sde:
                self.actor.reset_noise()

            mean_actions, log_std, kwargs = self.actor.get_action_dist_params(
                replay_data.observations
            )
            actions_pi, log_prob = self.actor.action_dist.log_prob_from_params(
                mean_actions, log_std, **kwargs
            )
            log_prob = log_prob.reshape(-1, 1)

            ent_coef_loss = None
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                ent_coef = th.exp(self.log_ent_coef.detach())
                assert isinstance(self.target_entropy, float)
                ent_coef_loss = -(
                    self.log_ent_coef * (log_prob + self.target_entropy).detach()
                ).mean()
                ent_coef_losses.append(ent_coef_loss.item())
            else:
                ent_coef = self.ent_coef_tensor
            ent_coefs.append(ent_coef.item())
            if ent_coef_loss is not None and self.ent_coef_optimizer is not None:
                self.ent_coef_optimizer.zero_grad()
                ent_coef_loss.backward()
                self.ent_coef_optimizer.step()

            with th.no_grad():
                next_actions, next_log_prob = self.actor.action_log_prob(
                    replay_data.next_observations
                )
                next_q_values = th.cat(
                    self.critic_target(replay_data.next_observations, next_actions), dim=1
                )
                next_q_values, _ = th.min(next_q_values, dim=1, keepdim=True)
                next_q_values = next_q_values - ent_coef * next_log_prob.reshape(-1, 1)
                target_q_values = (
                    replay_data.rewards + (1 - replay_data.dones) * discounts * next_q_values
                )

            current_q_values = self.critic(replay_data.observations, replay_data.actions)
            critic_loss = 0.5 * sum(
                F.mse_loss(current_q, target_q_values) for current_q in current_q_values
            )
            assert isinstance(critic_loss, th.Tensor)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            q_values_pi = th.cat(self.critic(replay_data.observations, actions_pi), dim=1)
            min_qf_pi, _ = th.min(q_values_pi, dim=1, keepdim=True)
            actor_loss = (ent_coef * log_prob - min_qf_pi).mean()
            penalty = (mean_actions**2).mean()
            penalties.append(penalty.item())
            if beta > 0:
                actor_loss = actor_loss + beta * penalty
            actor_losses.append(actor_loss.item())
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()

            if gradient_step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", np.mean(ent_coefs))
        self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        self.logger.record("train/residual_mean_sq", np.mean(penalties))
        if len(ent_coef_losses) > 0:
            self.logger.record("train/ent_coef_loss", np.mean(ent_coef_losses))


def zero_torch_residual(model: Any, initial_std: float | None) -> None:
    """The zero residual of an SB3 / sb3-contrib torch model (module docstring).

    Squashed Gaussian actors (SAC, TQC, CrossQ: ``actor.mu``, ``actor.log_std``): μ's layer
    zeroed, log σ's weights zeroed and its bias log(``initial_std``); TD3: the last layer of
    the actor and of its target zeroed; PPO: the action net zeroed, log σ set.
    """
    import stable_baselines3 as sb3
    from torch import nn

    with th.no_grad():
        if isinstance(model, sb3.TD3):
            for actor in (model.actor, model.actor_target):
                last = [m for m in actor.mu if isinstance(m, nn.Linear)][-1]
                last.weight.zero_()
                last.bias.zero_()
        elif isinstance(model, sb3.PPO):
            policy = model.policy
            policy.action_net.weight.zero_()
            policy.action_net.bias.zero_()
            if initial_std is not None and isinstance(policy.log_std, nn.Parameter):
                policy.log_std.fill_(math.log(initial_std))
        elif hasattr(getattr(model, "actor", None), "mu"):
            actor = model.actor
            mu = actor.mu[0] if isinstance(actor.mu, nn.Sequential) else actor.mu
            mu.weight.zero_()
            mu.bias.zero_()
            if initial_std is not None:
                log_std = actor.log_std
                if isinstance(log_std, nn.Linear):
                    log_std.weight.zero_()
                    log_std.bias.fill_(math.log(initial_std))
                else:  # gSDE: a parameter
                    log_std.fill_(math.log(initial_std))
        else:
            raise ValueError(f"no zero residual known for a {type(model).__name__} model")
