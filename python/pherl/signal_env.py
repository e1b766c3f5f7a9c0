"""One traffic light of a ``kind: signals`` config as a single-agent Gymnasium env, as
sumo-rl's ``SumoEnvironment(single_agent=True)``: the light chooses its next green
phase every ``delta_time`` seconds; every other light of the network runs its own
program.

>>> import gymnasium, pherl
>>> env = gymnasium.make("pherl/Signals-v0", config="signals.yaml")   # one-light network
>>> obs, info = env.reset(seed=0)
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample(info["action_mask"]))

``SignalEnv(config, ts_id=None)``:

- ``config``: the path of a ``kind: signals`` config (a run config with ``scenario:`` or
  a bare section; see the README's "Traffic lights as agents"); ``ts_id``: the tlLogic id
  of the light that learns. Without it the config must make exactly one light an agent
  (a one-light network, or ``ts_ids: [id]``); otherwise ``ValueError`` names ``ts_id``
  and lists the lights.
- Spaces: ``Box(0, 1, (obs_dim,), float32)`` (sumo-rl's phase one-hot, min-green flag,
  densities and queues) and ``Discrete(greens)``; ``info["action_mask"]`` (``int8``)
  marks the greens it may switch to now (min green, yellow).
- ``reset(seed=s)`` draws the network's random flows with ``s``; ``reset()`` draws the
  seed from the env's ``np_random``. ``truncated`` at ``num_seconds`` (sumo-rl's
  episodes end only by time), never ``terminated``.
"""

from __future__ import annotations

import operator

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._agents import check_seed
from ._pherl import SignalsEnv

__all__ = ["SignalEnv"]


class SignalEnv(gym.Env):
    """One light of a signals config as a Gymnasium ``Env`` (see the module docstring)."""

    metadata = {"render_modes": []}

    def __init__(self, config, ts_id=None, render_mode=None):
        if render_mode is not None:
            raise ValueError(f"render_mode must be None (signals render no frames), got {render_mode!r}")
        self.render_mode = None
        if ts_id is None:
            env = SignalsEnv(config)
            if len(env.agent_ids) != 1:
                lights = ", ".join(env.agent_ids[:20])
                raise ValueError(
                    f"ts_id: the config makes {len(env.agent_ids)} lights agents ({lights}); "
                    "name the one that learns (the others run their programs)"
                )
        else:
            if not isinstance(ts_id, str):
                raise TypeError(f"ts_id must be a tlLogic id (str), got {type(ts_id).__name__}")
            env = SignalsEnv(config, ts_ids=[ts_id])
        self._env = env
        self.ts_id = env.agent_ids[0]
        self._dim = env.obs_dims[0]
        self._count = env.action_counts[0]
        self.observation_space = spaces.Box(0.0, 1.0, shape=(self._dim,), dtype=np.float32)
        self.action_space = spaces.Discrete(self._count)
        self._running = False

    def _split(self, obs, masks):
        o = np.array(obs[0, : self._dim], dtype=np.float32)
        return o, {"action_mask": masks[0, : self._count].astype(np.int8)}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        episode = check_seed(seed) if seed is not None else int(self.np_random.integers(2**63))
        obs, masks = self._env.reset(episode)
        self._running = True
        return self._split(obs, masks)

    def step(self, action):
        if not self._running:
            raise RuntimeError("step after the episode ended (or before reset): call reset")
        # Python and NumPy integers (0-d arrays too), never a bool.
        if isinstance(action, (bool, np.bool_)):
            raise TypeError(f"action must be an int in 0..{self._count}, got {action!r}")
        try:
            a = operator.index(action)
        except TypeError:
            raise TypeError(f"action must be an int in 0..{self._count}, got {action!r}") from None
        if not 0 <= a < self._count:
            raise ValueError(f"action {a} out of range 0..{self._count}")
        (obs, masks, rewards), done = self._env.step([a])
        o, info = self._split(obs, masks)
        if done:
            self._running = False
        return o, float(rewards[0]), False, bool(done), info

    def close(self):
        self._running = False
