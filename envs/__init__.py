"""Gymnasium environments of ortho-gym (registered on ``import ortho_gym``)."""

from .registration import ENV_IDS, SUITE, register_envs

__all__ = ["ENV_IDS", "SUITE", "register_envs"]
