"""pherl's scenarios as a Gymnasium ``VectorEnv`` with one sub-env per slot.

This is the path to single-agent learners with parameter sharing (CleanRL, and
Stable-Baselines3 through :mod:`pherl.sb3`): SuperSuit's PettingZoo-to-vector wrappers
refuse envs whose agents appear mid-episode, and pherl's agents always do.

``SlotVectorEnv(config, copies=1, threads=0, seed=0)`` runs a :class:`pherl.VecEnv` of
``copies`` copies; sub-env ``n = k * num_slots + s`` is slot ``s`` of copy ``k``, so
``num_envs = copies * num_slots``. A sub-env's life:

- while its slot is empty (before its vehicle enters, after it finished, and across the
  copy's reset) it reports a zero observation, reward 0, ``terminated = truncated =
  False`` and ``infos["active"][n] = False``; its action is ignored;
- the step its vehicle enters, the agent's first observation (reward 0,
  ``infos["active"][n]`` true from then on);
- the step the agent arrives (``terminated``) or is cut off by the step limit
  (``truncated``): its final observation and last reward.

That is Gymnasium's ``AutoresetMode.NEXT_STEP`` exactly (pherl's own semantics): the
step after ``terminated`` / ``truncated`` ignores the action and returns the next
"episode"'s first observation (the empty slot's zeros). Learners should mask the
inactive rows out of their losses with ``infos["active"]``; ``infos["action_mask"]``
(``int8 [num_envs, A]``) holds the legal actions.

Returned arrays are copies (safe to keep); use :class:`pherl.VecEnv` directly for the
zero-copy batch API.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ._agents import check_not_masked
from ._pherl import VecEnv

__all__ = ["SlotVectorEnv"]


class SlotVectorEnv(VectorEnv):
    """One Gymnasium sub-env per slot of ``copies`` copies of a pherl scenario."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, config, copies=1, threads=0, seed=0, scenario=None, name=None):
        self._venv = VecEnv(config, copies, threads, seed, scenario, name)
        spec = self._venv.spec()
        self.spec_dict = spec
        self._threads_arg = threads
        self.copies = copies
        self.num_slots = spec["num_slots"]
        self.num_envs = copies * self.num_slots
        self._dim = spec["obs_dim"]
        self._n_act = spec["action_count"]
        self.single_observation_space = spaces.Box(
            np.asarray(spec["obs_low"], np.float32),
            np.asarray(spec["obs_high"], np.float32),
            dtype=np.float32,
        )
        self.single_action_space = spaces.Discrete(self._n_act)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self.closed = False

    @property
    def pherl_vec_env(self) -> VecEnv:
        """The underlying :class:`pherl.VecEnv` (its arrays are this step's outputs)."""
        return self._venv

    def _infos(self):
        v = self._venv
        return {
            "active": v.active.reshape(self.num_envs).copy(),
            "action_mask": v.action_mask.reshape(self.num_envs, self._n_act).copy(),
            "action_pheromone": v.action_pheromone.reshape(self.num_envs, self._n_act).copy(),
        }

    def reset(self, *, seed=None, options=None):
        """Resets every copy (with ``seed``: the base seed of :class:`pherl.VecEnv`)."""
        if seed is not None and (
            isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer))
        ):
            raise TypeError(
                "seed must be one int (the base seed of every copy's episodes), "
                f"got {type(seed).__name__}"
            )
        self._venv.reset(None if seed is None else int(seed))
        obs = self._venv.obs.reshape(self.num_envs, self._dim).copy()
        return obs, self._infos()

    def step(self, actions):
        check_not_masked("actions", actions)
        a = np.asarray(actions)
        if a.shape != (self.num_envs,):
            raise ValueError(f"actions must have shape ({self.num_envs},), got {a.shape}")
        v = self._venv
        v.step(a)
        n = self.num_envs
        obs = v.obs.reshape(n, self._dim).copy()
        rewards = v.reward.reshape(n).astype(np.float64)
        terminated = v.terminated.reshape(n).copy()
        truncated = v.truncated.reshape(n).copy()
        return obs, rewards, terminated, truncated, self._infos()

    def render(self):
        return None

    def close_extras(self, **kwargs):
        # Ends the helper threads; `reset` / `step` raise afterwards.
        self._venv.close()

    def __reduce__(self):
        v = self._venv
        return (_rebuild, (v.config_yaml, v.copies, self._threads_arg, v.seed, v.name))

    def __repr__(self):
        return f"SlotVectorEnv({self._venv!r}, num_envs={self.num_envs})"


def _rebuild(config_yaml, copies, threads, seed, name):
    return SlotVectorEnv(config_yaml, copies, threads, seed, None, name)
