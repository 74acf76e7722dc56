"""ortho-gym: contact-rich force-control benchmarks with orthogonalization-principle baselines.

``import ortho_gym`` registers every environment; :data:`ENV_IDS` lists their ids.
"""

__version__ = "0.1.0"

from ortho_gym.envs.registration import ENV_IDS, register_envs

register_envs()

__all__ = ["ENV_IDS", "__version__", "register_envs"]
