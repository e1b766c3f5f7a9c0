"""Slots as named agents: the dict-per-agent view of one :class:`pherl.Env` shared by
the PettingZoo and RLlib adapters.

Semantics (PettingZoo's ``ParallelEnv`` contract, checked by its ``parallel_api_test``):

- agent ``f"{name}_{s}"`` is slot ``s``; ``possible_agents`` is every slot, fixed;
  ``agents`` is the slots active after the last ``reset`` / ``step``;
- the dicts a ``step`` returns hold exactly the *live set* of that step: the agents that
  acted, including those that finished in it (``terminated`` / ``truncated`` true, with
  their final observation), plus the agents that appeared in it (``terminated =
  truncated = False``, reward 0);
- a finished agent never returns (pherl never reuses a slot within an episode);
- the arrays in a step's dicts are new every step (row views of one fresh array per
  output: observations, masks, pheromone levels), never written afterwards, so what a
  caller keeps stays as it was; Rust reads the actions and builds the dicts
  (``Env._step_agents``), the Python checks below giving every error;
- steps in which no agent exists (before the first vehicle enters, or a gap in the
  demand) are run inside ``reset`` / ``step`` with no actions, so that ``agents`` is empty
  only once the episode is over. They are steps of the simulation like any other (they
  count towards ``max_steps``, and ``pherl eval`` runs the same steps); no agent acts or
  is rewarded in them.
"""

from __future__ import annotations

import operator
from collections.abc import Mapping

import numpy as np

from ._pherl import Env, episode_seed


def check_seed(seed) -> int:
    """``seed`` as a Python int in ``0..2**64`` (numpy integers too), or a clear error; the
    one check of every adapter's seed argument. A ``bool`` is refused: Python counts it as
    an int, but ``seed=True`` is a mistake, not seed 1."""
    if isinstance(seed, (bool, np.bool_)):
        raise TypeError("seed must be an integer or None, got bool")
    try:
        seed = operator.index(seed)
    except TypeError:
        raise TypeError(f"seed must be an integer or None, got {type(seed).__name__}") from None
    if not 0 <= seed < 2**64:
        raise ValueError(f"seed must be in 0..2**64, got {seed}")
    return seed


def check_not_masked(name: str, a) -> None:
    """Refuses a NumPy masked array for ``name``: ``numpy.asarray`` (and pherl) would read
    its data and drop the mask, so the masked entries' hidden values would be used."""
    if isinstance(a, np.ma.MaskedArray):
        raise TypeError(
            f"{name} must not be a numpy masked array (its mask would be ignored); "
            "pass a plain array, e.g. a.filled(value)"
        )


class SlotAgents:
    """One :class:`pherl.Env` seen as a dict of named agents."""

    def __init__(self, env: Env, mask_in_obs: bool = False):
        if not isinstance(mask_in_obs, (bool, np.bool_)):
            raise TypeError(f"mask_in_obs must be a bool, got {type(mask_in_obs).__name__}")
        self.env = env
        self.mask_in_obs = bool(mask_in_obs)
        spec = env.spec()
        self.spec = spec
        self.num_slots = spec["num_slots"]
        self.neutral = spec["neutral_action"]
        self.action_count = spec["action_count"]
        self.ids = [f"{env.name}_{s}" for s in range(self.num_slots)]
        self.index = {a: s for s, a in enumerate(self.ids)}
        self._ids = tuple(self.ids)
        self.agents: list[str] = []
        self._acts = np.full(self.num_slots, self.neutral, np.int64)
        self._neutral = np.full(self.num_slots, self.neutral, np.int64)
        self._base_seed: int | None = None
        self._episode = 0
        self.episode_seed: int | None = None
        self.done = True

    # -- episode seeds -----------------------------------------------------------------
    def next_seed(self, seed: int | None) -> int:
        """``seed`` itself; without one, episode ``e`` after the last explicit seed ``b``
        runs on ``episode_seed(b, 0, e)`` (an OS-random ``b`` when never seeded)."""
        if seed is not None:
            seed = check_seed(seed)
            self._base_seed, self._episode = seed, 1
            return seed
        if self._base_seed is None:
            self._base_seed = int(np.random.SeedSequence().entropy) % 2**64
            self._episode = 0
        s = episode_seed(self._base_seed, 0, self._episode)
        self._episode += 1
        return s

    # -- stepping --------------------------------------------------------------------
    def _skip_empty(self) -> None:
        env = self.env
        while not env.episode_done and not env.active.any():
            env.step(self._neutral)

    def reset(self, seed: int | None):
        s = self.next_seed(seed)
        self.episode_seed = s
        self.env.reset(s)
        self._skip_empty()
        obs, infos, self.agents = self.env._agent_dicts(self._ids, self.mask_in_obs, False)
        self.done = bool(self.env.episode_done)
        return obs, infos

    def step(self, actions: dict):
        if self.episode_seed is None:  # set by every reset
            raise RuntimeError("step() before reset(): call reset() first")
        if self.done:
            raise RuntimeError("the episode is over (no agents left); call reset() first")
        env = self.env
        # Rust reads a dict of known ids to legal integer actions, steps and builds the
        # dicts (pherl._pherl's agents.rs); anything else comes back as None, unstepped,
        # for the checks below to raise their error.
        out = env._step_agents(actions, self._ids, self.index, self.mask_in_obs)
        if out is None:
            self._read_actions(actions)
            env.step(self._acts)
            out = env._agent_dicts(self._ids, self.mask_in_obs, True)
        obs, rewards, terms, truncs, infos, self.agents = out
        if not self.agents and not env.episode_done:
            self._skip_empty()
            nobs, ninfos, self.agents = env._agent_dicts(self._ids, self.mask_in_obs, False)
            obs.update(nobs)
            infos.update(ninfos)
            for a in nobs:
                rewards[a] = 0.0
                terms[a] = False
                truncs[a] = False
        self.done = bool(env.episode_done)
        return obs, rewards, terms, truncs, infos

    def _read_actions(self, actions) -> None:
        """``actions`` into ``self._acts``, or the error that says what is wrong with it."""
        if not isinstance(actions, Mapping):
            raise TypeError(
                f"actions must be a dict of agent name to action, got {type(actions).__name__}"
            )
        acts = self._acts
        acts[:] = self.neutral
        index, live, n = self.index, self.env.active, self.action_count
        for a, act in actions.items():
            try:
                s = index[a]
            except KeyError:
                raise ValueError(f"unknown agent {a!r}; agents are {self.ids[0]!r}..") from None
            if live[s]:  # actions of agents that are gone are ignored
                try:
                    v = operator.index(act)
                except TypeError:
                    raise TypeError(
                        f"the action of {a!r} must be an integer, got {type(act).__name__}"
                    ) from None
                if not 0 <= v < n:
                    raise ValueError(f"the action of {a!r} must be in 0..{n - 1}, got {v}")
                acts[s] = v

    def all_arrived(self) -> bool:
        return bool(self.env.stats()["all_arrived"])
