"""pherl from Python (placeholder, replaced below)."""
from ._pherl import ConfigError, Env, VecEnv, episode_seed, __version__
