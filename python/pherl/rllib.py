"""pherl's scenarios as an RLlib ``MultiAgentEnv`` (new API stack).

Importing this module imports Ray (``pip install "ray[rllib]"`` and torch); ``import
pherl`` does not. RLlib's generic ``ParallelPettingZooEnv`` is wrong for pherl: it fixes
the agent set at the first ``reset`` and ends the episode when the agents present have
all terminated, while pherl's agents keep arriving. This env has every slot in
``possible_agents``, reports agents as they come and go (the semantics of
:mod:`pherl.pettingzoo`), and sets ``__all__`` from the episode's end: in
``terminateds`` when every vehicle arrived, in ``truncateds`` at the step limit.

Typical use, one shared policy::

    from ray.rllib.algorithms.ppo import PPOConfig
    import pherl.rllib
    pherl.rllib.register()   # env name "pherl"
    config = (PPOConfig().environment("pherl", env_config={"config": "configs/highway.yaml"})
              .multi_agent(policies={"shared"},
                           policy_mapping_fn=lambda aid, ep, **kw: "shared"))

``env_config`` keys: ``config`` (path or YAML text, required), ``scenario``,
``mask_in_obs`` (default false), ``name``. RLlib builds envs in its env runners from the
registered creator, so nothing is pickled but the config dict.
"""

from __future__ import annotations

import numpy as np

try:
    from gymnasium import spaces
    from ray.rllib.env.multi_agent_env import MultiAgentEnv
except ImportError as e:  # pragma: no cover - exercised only without Ray
    raise ImportError(
        'pherl.rllib needs Ray RLlib: pip install "ray[rllib]" (and torch)'
    ) from e

from ._agents import SlotAgents
from ._pherl import Env

__all__ = ["PherlMultiAgentEnv", "env_creator", "register"]


class PherlMultiAgentEnv(MultiAgentEnv):
    """A pherl scenario as an RLlib multi-agent env (see the module docstring)."""

    def __init__(self, config=None):
        super().__init__()
        cfg = dict(config or {})
        if "config" not in cfg:
            raise ValueError(
                "env_config needs `config`: a pherl config path or YAML text, "
                "e.g. {'config': 'configs/highway.yaml'}"
            )
        unknown = set(cfg) - {"config", "scenario", "mask_in_obs", "name"}
        if unknown:
            raise ValueError(f"unknown env_config keys: {sorted(unknown)}")
        self._env_config = {k: cfg[k] for k in cfg}
        env = Env(cfg["config"], cfg.get("scenario"), cfg.get("name"))
        self._core = SlotAgents(env, cfg.get("mask_in_obs", False))
        spec = self._core.spec
        low = np.asarray(spec["obs_low"], np.float32)
        high = np.asarray(spec["obs_high"], np.float32)
        n = spec["action_count"]

        def obs_space():
            box = spaces.Box(low, high, dtype=np.float32)
            if not self._core.mask_in_obs:
                return box
            return spaces.Dict(
                {"observation": box, "action_mask": spaces.Box(0, 1, (n,), np.int8)}
            )

        self.possible_agents = list(self._core.ids)
        self.agents = []
        self.observation_spaces = {a: obs_space() for a in self.possible_agents}
        self.action_spaces = {a: spaces.Discrete(n) for a in self.possible_agents}

    def reset(self, *, seed=None, options=None):
        obs, infos = self._core.reset(seed)
        self.agents = self._core.agents
        return obs, infos

    def step(self, action_dict):
        obs, rewards, terms, truncs, infos = self._core.step(action_dict)
        self.agents = self._core.agents
        done = self._core.done
        arrived = done and self._core.all_arrived()
        terms["__all__"] = arrived
        truncs["__all__"] = done and not arrived
        return obs, rewards, terms, truncs, infos

    def state(self):
        """The pheromone field (float32 ``[num_zones]``, in [-1, 1])."""
        return self._core.env.state()

    def __reduce__(self):
        env = self._core.env
        cfg = dict(self._env_config, config=env.config_yaml, scenario=None, name=env.name)
        return (PherlMultiAgentEnv, (cfg,))


def env_creator(env_config):
    """RLlib env creator: ``env_config`` as for :class:`PherlMultiAgentEnv`."""
    return PherlMultiAgentEnv(env_config)


def register(name: str = "pherl") -> str:
    """Registers :func:`env_creator` with Ray Tune under ``name``; returns ``name``."""
    from ray.tune.registry import register_env

    register_env(name, env_creator)
    return name
