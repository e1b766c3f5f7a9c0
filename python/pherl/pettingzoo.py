"""pherl's scenarios as PettingZoo ``ParallelEnv`` s.

>>> from pherl.pettingzoo import parallel_env
>>> env = parallel_env("configs/highway.yaml")
>>> obs, infos = env.reset(seed=0)
>>> while env.agents:
...     actions = {a: env.action_space(a).sample(infos[a]["action_mask"]) for a in env.agents}
...     obs, rewards, terms, truncs, infos = env.step(actions)

- Agents are slots: ``possible_agents`` is every slot (fixed, ``f"{name}_{s}"``),
  ``agents`` the active ones. An agent that appears mid-episode is in ``agents`` and in
  the step's dicts with ``terminated = truncated = False`` and reward 0; a finished
  agent is in the dicts of the step it finished in, then never again. The dicts of a
  step hold exactly its live set (see :mod:`pherl._agents`). ``agents`` is empty only
  when the episode is over; steps with no agent at all run inside ``reset`` / ``step``.
- ``observation_space(a)`` / ``action_space(a)`` return the same object on every call;
  ``reset(seed)`` seeds every slot's action space with ``seed + s`` (so that agents
  appearing later sample reproducibly too) and observation space likewise.
- Action masks: ``infos[a]["action_mask"]`` (``np.int8``, 1 = legal); with
  ``mask_in_obs=True`` the observation is ``{"observation", "action_mask"}``.
  ``infos[a]["action_pheromone"]`` holds the pheromone level of each action.
- ``state()`` / ``state_space``: the pheromone field (one value in [-1, 1] per zone),
  for centralised critics.
- Observations lie within the bounds of ``observation_space(a)`` (float32, finite).
- Envs pickle by their scenario's YAML; a pickled env comes back un-reset.
- ``render_mode="rgb_array"`` (with ``render_width=640``, ``render_height=320``,
  ``render_field=True``): ``render()`` returns a ``uint8 [H, W, 3]`` frame drawn in
  Rust: lanes, zones tinted by pheromone (blue -1, white 0, red +1), vehicles as
  rotated rectangles (agents blue, built-in drivers white). ``SignalsParallelEnv``
  renders no frames (SUMO's own GUI does).
- Unused slots: a scenario with more slots than vehicles (``max_agents`` above the
  demand), or a truncated episode, leaves slots that never hold an agent. PettingZoo's
  ``parallel_api_test`` then warns "No agents present but not all possible_agents are
  terminated or truncated" at the end of the episode: ``possible_agents`` is fixed on
  purpose (wrappers and RLlib read it once), so that warning is expected.

A config whose scenario is ``kind: signals`` (traffic lights as agents) gives a
:class:`SignalsParallelEnv` instead: sumo-rl's ``parallel_env`` with its agent ids (the
tlLogic ids), each light's own ``Box(0, 1, (n_green + 1 + 2 * lanes,))`` and
``Discrete(n_green)``, rewards every ``delta_time`` s, every agent truncated at the end
of the episode (``num_seconds``), and ``infos[a]["action_mask"]`` (before min green only
the current green is legal; an action sumo-rl would ignore is executed the same way).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ._agents import SlotAgents, check_seed
from ._pherl import Env, SignalsEnv, is_signals_config

__all__ = ["PherlParallelEnv", "SignalsParallelEnv", "parallel_env"]


def parallel_env(config, scenario=None, mask_in_obs=False, **kwargs):
    """A PettingZoo ``ParallelEnv`` of ``config`` (see :class:`pherl.Env` for what
    ``config`` and ``scenario`` may be); a ``kind: signals`` config (a path) gives a
    :class:`SignalsParallelEnv`."""
    if not isinstance(config, str) or "\n" not in config:
        try:
            signals = is_signals_config(config)
        except TypeError:
            signals = False
        if signals:
            if scenario is not None or mask_in_obs:
                raise ValueError("scenario and mask_in_obs do not apply to a signals config")
            return SignalsParallelEnv(config, **kwargs)
    return PherlParallelEnv(config, scenario, mask_in_obs=mask_in_obs, **kwargs)


class SignalsParallelEnv(ParallelEnv):
    """The ``signals`` scenario (traffic lights as sumo-rl's agents) as a PettingZoo
    ``ParallelEnv`` (see the module docstring)."""

    metadata = {"name": "pherl_signals_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, config, render_mode=None):
        if render_mode is not None:
            raise ValueError(f"render_mode must be None (pherl renders no frames), got {render_mode!r}")
        self.render_mode = None
        self._env = SignalsEnv(config)
        self.possible_agents = list(self._env.agent_ids)
        self.agents = []
        self._dims = dict(zip(self.possible_agents, self._env.obs_dims))
        self._counts = dict(zip(self.possible_agents, self._env.action_counts))
        self.observation_spaces = {
            a: spaces.Box(0.0, 1.0, shape=(self._dims[a],), dtype=np.float32) for a in self.possible_agents
        }
        self.action_spaces = {a: spaces.Discrete(self._counts[a]) for a in self.possible_agents}

    def observation_space(self, agent):
        return self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    def _split(self, obs, masks):
        out, infos = {}, {}
        for s, a in enumerate(self.possible_agents):
            out[a] = np.array(obs[s, : self._dims[a]], dtype=np.float32)
            infos[a] = {"action_mask": masks[s, : self._counts[a]].astype(np.int8)}
        return out, infos

    def reset(self, seed=None, options=None):
        seed = 0 if seed is None else check_seed(seed)
        for k, a in enumerate(self.possible_agents):
            self.action_spaces[a].seed(seed + k)
            self.observation_spaces[a].seed(seed + k)
        obs, masks = self._env.reset(seed)
        self.agents = list(self.possible_agents)
        return self._split(obs, masks)

    def step(self, actions):
        if not self.agents:
            raise RuntimeError("step after the episode ended (or before reset): call reset")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions: missing agents {missing[:5]}")
        (obs, masks, rewards), done = self._env.step([int(actions[a]) for a in self.possible_agents])
        o, infos = self._split(obs, masks)
        r = {a: float(rewards[s]) for s, a in enumerate(self.possible_agents)}
        terms = {a: False for a in self.possible_agents}
        truncs = {a: bool(done) for a in self.possible_agents}
        if done:
            self.agents = []
        return o, r, terms, truncs, infos

    def close(self):
        pass


class PherlParallelEnv(ParallelEnv):
    """A pherl scenario as a PettingZoo ``ParallelEnv`` (see the module docstring)."""

    metadata = {"name": "pherl_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(
        self,
        config,
        scenario=None,
        mask_in_obs=False,
        name=None,
        render_mode=None,
        render_width=640,
        render_height=320,
        render_field=True,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self._render_args = (render_width, render_height, bool(render_field))
        self._core = SlotAgents(Env(config, scenario, name), mask_in_obs)
        if render_mode is not None:
            self._core.env.render(*self._render_args)  # bad sizes raise here
        core = self._core
        spec = core.spec
        self.spec_dict = spec
        self.metadata = dict(self.metadata, name=f"pherl_{core.env.name}_v0")
        self.possible_agents = list(core.ids)
        self.agents = []
        low = np.asarray(spec["obs_low"], np.float32)
        high = np.asarray(spec["obs_high"], np.float32)
        n_act = spec["action_count"]

        def obs_space():
            box = spaces.Box(low, high, dtype=np.float32)
            if not core.mask_in_obs:
                return box
            mask = spaces.Box(0, 1, shape=(n_act,), dtype=np.int8)
            return spaces.Dict({"observation": box, "action_mask": mask})

        self.observation_spaces = {a: obs_space() for a in self.possible_agents}
        self.action_spaces = {a: spaces.Discrete(n_act) for a in self.possible_agents}
        self.state_space = spaces.Box(
            np.asarray(spec["state_low"], np.float32),
            np.asarray(spec["state_high"], np.float32),
            dtype=np.float32,
        )

    # -- PettingZoo API ----------------------------------------------------------------
    def observation_space(self, agent):
        return self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    def reset(self, seed=None, options=None):
        if seed is not None:
            # Any integer (numpy's too), checked before the env resets; the spaces get
            # Python ints.
            seed = check_seed(seed)
        obs, infos = self._core.reset(seed)
        if seed is not None:
            for s, a in enumerate(self.possible_agents):
                self.action_spaces[a].seed(seed + s)
                self.observation_spaces[a].seed(seed + s)
        self.agents = self._core.agents
        return obs, infos

    def step(self, actions):
        out = self._core.step(actions)
        self.agents = self._core.agents
        return out

    def state(self):
        """The global state, the pheromone field: float32 ``[state_dim]`` (one value per
        zone, in ``state_space``; a copy)."""
        return self._core.env.state()

    def render(self):
        """With ``render_mode="rgb_array"``, the current state as a ``uint8 [render_height,
        render_width, 3]`` frame drawn in Rust (agents blue, zones tinted by pheromone
        with ``render_field``); else ``None``."""
        if self.render_mode is None:
            return None
        return self._core.env.render(*self._render_args)

    def close(self):
        """Closes the underlying env: ``reset`` / ``step`` raise afterwards."""
        self._core.env.close()

    # -- pherl extras ------------------------------------------------------------------
    @property
    def pherl_env(self) -> Env:
        """The underlying :class:`pherl.Env` (its arrays, ``trip_records()``, ``stats()``)."""
        return self._core.env

    @property
    def episode_seed(self):
        """The seed the current episode was reset with."""
        return self._core.episode_seed

    def __reduce__(self):
        env = self._core.env
        return (_rebuild, (env.config_yaml, self._core.mask_in_obs, env.name))

    def __repr__(self):
        return f"PherlParallelEnv({self._core.env!r}, mask_in_obs={self._core.mask_in_obs})"


def _rebuild(config_yaml, mask_in_obs, name):
    return PherlParallelEnv(config_yaml, None, mask_in_obs=mask_in_obs, name=name)

