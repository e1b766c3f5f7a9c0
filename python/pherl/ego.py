"""pherl's scenarios as single-agent Gymnasium envs: one learning vehicle, the *ego*,
among vehicles driven by the simulator's built-in models (as highway-env's ego), and the
ids registered for ``gymnasium.make``.

>>> import gymnasium, pherl
>>> env = gymnasium.make("pherl/Highway-v0")            # or EgoEnv("highway")
>>> obs, info = env.reset(seed=0)
>>> while True:
...     action = env.action_space.sample(info["action_mask"])
...     obs, reward, terminated, truncated, info = env.step(action)
...     if terminated or truncated:
...         break

``EgoEnv(config="highway", ego=0, scenario=None, render_mode=None, render_width=640,
render_height=320, render_field=True)``:

- ``config``: what :class:`pherl.Env` takes (a shipped config's name such as
  ``"highway"``, a path, YAML text); ``ego``: the slot of the learning vehicle, i.e.
  vehicle ``ego`` of the demand (default 0: the first vehicle the demand schedules,
  which departs at time 0). Every other vehicle drives with the built-in models (lane
  changing on the highway, right of way at junctions, as under ``control: builtin``);
  observations and rewards are the multi-agent env's for the ego's slot.
- Spaces: ``Box(obs_low, obs_high, float32)`` and ``Discrete(action_count)`` of the
  env's spec; ``info["action_mask"]`` (``int8``, 1 = legal) and
  ``info["action_pheromone"]`` each step. An illegal action is executed as the neutral
  one and penalised, as in the multi-agent env.
- ``reset(seed=s)`` runs pherl's episode of seed ``s`` (the one ``pherl eval`` runs for
  that seed); ``reset()`` draws the episode seed from the env's ``np_random``. Reset
  steps the simulation (with every vehicle on built-in models) until the ego's vehicle
  enters, and returns its first observation; ``info["steps_before_entry"]`` says how
  many steps that took. If the episode ends before it enters (its departure was never
  possible within ``max_steps``), ``reset`` raises :class:`EgoNeverEntered` (a
  ``RuntimeError``) naming the slot and the seed.
- ``terminated`` when the ego arrives; ``truncated`` at the scenario's step limit
  (``max_steps``) while it drives. ``step`` after either raises ``RuntimeError``.
- ``render_mode="rgb_array"``: ``render()`` returns a ``uint8 [render_height,
  render_width, 3]`` frame drawn in Rust (the ego orange, built-in vehicles white, zones
  tinted by pheromone with ``render_field``).

Registered ids (on ``import pherl`` when Gymnasium is installed; kwargs of
``gymnasium.make`` go to ``EgoEnv``): ``pherl/Highway-v0``, ``pherl/Intersection-v0``,
``pherl/Grid-v0`` and ``pherl/Merge-v0``, on the shipped ``configs/highway.yaml``,
``intersection.yaml``, ``grid.yaml`` and ``merge.yaml``; and ``pherl/Signals-v0``, one
traffic light of a ``kind: signals`` config (:class:`pherl.signal_env.SignalEnv`, sumo-rl's
single-agent form; ``config=`` is required: no network ships with pherl).
"""

from __future__ import annotations

import operator

import numpy as np
import gymnasium as gym
from gymnasium import spaces

from ._pherl import Env

__all__ = ["EgoEnv", "EgoNeverEntered", "IDS", "SIGNALS_ID", "register_envs"]

#: Registered id → shipped config name.
IDS = {
    "pherl/Highway-v0": "highway",
    "pherl/Intersection-v0": "intersection",
    "pherl/Grid-v0": "grid",
    "pherl/Merge-v0": "merge",
}


class EgoNeverEntered(RuntimeError):
    """The episode ended before the ego's vehicle entered the road."""


class EgoEnv(gym.Env):
    """One learning vehicle among built-in drivers (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(
        self,
        config="highway",
        ego=0,
        scenario=None,
        render_mode=None,
        render_width=640,
        render_height=320,
        render_field=True,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self._env = Env(config, scenario, None, ego)
        spec = self._env.spec()
        self.spec_dict = spec
        self.ego = self._env.ego
        self.render_mode = render_mode
        self._render_args = (render_width, render_height, bool(render_field))
        if render_mode is not None:
            self._env.render(*self._render_args)  # bad sizes raise here, not at render()
        self.metadata = dict(self.metadata, render_fps=max(1, round(1.0 / spec["step_length"])))
        self.observation_space = spaces.Box(
            np.asarray(spec["obs_low"], np.float32),
            np.asarray(spec["obs_high"], np.float32),
            dtype=np.float32,
        )
        self.action_space = spaces.Discrete(spec["action_count"])
        self._neutral = np.full(spec["num_slots"], spec["neutral_action"], np.int64)
        self._actions = self._neutral.copy()
        self._live = False

    @property
    def pherl_env(self) -> Env:
        """The underlying :class:`pherl.Env` (every slot's arrays, ``trip_records()``)."""
        return self._env

    def _info(self, **extra):
        e, s = self._env, self.ego
        return {
            "action_mask": e.action_mask[s].copy(),
            "action_pheromone": e.action_pheromone[s].copy(),
            **extra,
        }

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(0, 2**63))
        e, s = self._env, self.ego
        e.reset(episode_seed)
        steps = 0
        while not e.active[s]:
            if bool(e.episode_done):
                self._live = False
                raise EgoNeverEntered(
                    f"the ego (slot {s}) never entered the road in the episode of seed "
                    f"{episode_seed}: it ended after {steps} steps (max_steps "
                    f"{self.spec_dict['max_steps']}) with vehicle {s} still waiting; pick "
                    "another ego slot or raise max_steps"
                )
            e.step(self._neutral)
            steps += 1
        self._live = True
        return e.obs[s].copy(), self._info(episode_seed=episode_seed, steps_before_entry=steps)

    def step(self, action):
        if not self._live:
            raise RuntimeError("step after the ego's episode ended (or before reset): call reset")
        e, s = self._env, self.ego
        if isinstance(action, np.ndarray) and action.shape == ():
            action = action[()]
        if isinstance(action, (bool, np.bool_)):
            raise TypeError("action must be an integer, not bool")
        try:
            a = operator.index(action)
        except TypeError:
            raise TypeError(f"action must be an integer, got {type(action).__name__}") from None
        if not 0 <= a < self.action_space.n:
            raise ValueError(f"action must be in 0..{self.action_space.n - 1}, got {a}")
        self._actions[s] = a
        e.step(self._actions)
        terminated = bool(e.terminated[s])
        truncated = bool(e.truncated[s])
        self._live = not (terminated or truncated)
        return e.obs[s].copy(), float(e.reward[s]), terminated, truncated, self._info()

    def render(self):
        if self.render_mode is None:
            return None
        return self._env.render(*self._render_args)

    def close(self):
        self._env.close()


#: The single-agent traffic-light id (no default config: no network ships with pherl).
SIGNALS_ID = "pherl/Signals-v0"


def register_envs():
    """Registers :data:`IDS` and :data:`SIGNALS_ID` with Gymnasium (idempotent; ``import
    pherl`` calls it)."""
    registry = gym.envs.registration.registry
    for env_id, name in IDS.items():
        if env_id not in registry:
            gym.register(id=env_id, entry_point="pherl.ego:EgoEnv", kwargs={"config": name})
    if SIGNALS_ID not in registry:
        gym.register(id=SIGNALS_ID, entry_point="pherl.signal_env:SignalEnv")


# `gymnasium.make("pherl.ego:pherl/Highway-v0")` imports this module, then looks the id up.
register_envs()
