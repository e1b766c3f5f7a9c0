"""pherl's scenarios as a Stable-Baselines3 ``VecEnv`` (one sub-env per slot).

Importing this module imports Stable-Baselines3 (and torch); ``import pherl`` does not.
Built on :class:`pherl.gymnasium.SlotVectorEnv` (same sub-envs, same semantics), adapted
to SB3's same-step auto-reset: when a slot's agent finishes, ``dones[n]`` is true, the
returned observation is the empty slot's zeros (what the next step shows anyway) and
``infos[n]["terminal_observation"]`` holds the final one (``"TimeLimit.truncated"`` marks
a step-limit cut, which SB3 bootstraps). ``infos[n]["active"]`` tells whether slot ``n``
holds an agent; SB3 trains on empty slots' rows too (zero observation, reward 0, action
ignored), which costs samples but biases nothing the policy controls.
``action_masks()`` is the ``[num_envs, A]`` mask (empty slots: all legal). sb3-contrib's
``MaskablePPO`` asks for it per sub-env, as of any VecEnv: ``has_attr("action_masks")``
and ``env_method("action_masks", indices=...)`` answer with each sub-env's row of it
(``get_attr("action_masks")`` gives each sub-env's callable); no other method is per
sub-env, the slots being one simulation. ``set_attr`` / ``get_attr`` honour ``indices``:
an attribute set for every sub-env is the shared VecEnv's; one set for some sub-envs is
kept for those only.
"""

from __future__ import annotations

import functools

import numpy as np

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv as _SB3VecEnv
except ImportError as e:  # pragma: no cover - exercised only without SB3
    raise ImportError("pherl.sb3 needs Stable-Baselines3: pip install stable-baselines3") from e

from ._agents import check_not_masked, check_seed
from .gymnasium import SlotVectorEnv

__all__ = ["SB3VecEnv"]

# The methods each sub-env answers on its own (`get_attr`, `has_attr`, `env_method`).
_SUB_ENV_METHODS = ("action_masks",)


class SB3VecEnv(_SB3VecEnv):
    """``copies`` copies of a pherl scenario, one SB3 sub-env per slot."""

    def __init__(self, config, copies=1, threads=0, seed=0, scenario=None, name=None):
        self.venv = SlotVectorEnv(config, copies, threads, seed, scenario, name)
        # Attributes set for some sub-envs only (`set_attr(..., indices=...)`): the slots
        # share one VecEnv, so those live here, per sub-env, over the VecEnv's own. Made
        # before SB3's `__init__`, which reads `get_attr("render_mode")`.
        self._sub_attrs = [{} for _ in range(self.venv.num_envs)]
        super().__init__(
            self.venv.num_envs, self.venv.single_observation_space, self.venv.single_action_space
        )
        self._next_seed = None
        self._actions = None
        self._infos = None

    def reset(self):
        obs, info = self.venv.reset(seed=self._next_seed)
        self._next_seed = None
        self._infos = info
        self.reset_infos = [{"active": bool(x)} for x in info["active"]]
        return obs

    def step_async(self, actions):
        check_not_masked("actions", actions)
        a = np.asarray(actions)
        if a.size != self.num_envs:
            raise ValueError(
                f"actions must have one entry per sub-env ({self.num_envs}), got shape {list(a.shape)}"
            )
        self._actions = a.reshape(self.num_envs)

    def step_wait(self):
        obs, rew, term, trunc, info = self.venv.step(self._actions)
        self._infos = info
        dones = term | trunc
        active = info["active"]
        infos = [{"active": bool(a)} for a in active]
        for n in np.flatnonzero(dones):
            infos[n]["terminal_observation"] = obs[n].copy()
            infos[n]["TimeLimit.truncated"] = bool(trunc[n] and not term[n])
            obs[n] = 0.0
        return obs, rew.astype(np.float32), dones, infos

    def action_masks(self):
        if self._infos is None:
            raise RuntimeError("call reset() before action_masks()")
        m = self._infos["action_mask"].astype(bool)
        m[~self._infos["active"]] = True
        return m

    def seed(self, seed=None):
        if seed is not None:
            # Checked now, not at the next reset (which would fail at every reset after).
            seed = check_seed(seed)
        self._next_seed = seed
        return [seed] * self.num_envs

    def close(self):
        self.venv.close()

    def get_attr(self, attr_name, indices=None):
        """The attribute of each sub-env of ``indices``: what ``set_attr`` set for it, else
        a sub-env method (``action_masks``: a callable returning that sub-env's mask row),
        else the shared :class:`pherl.gymnasium.SlotVectorEnv`'s."""
        out = []
        for i in self._idx(indices):
            own = self._sub_attrs[i]
            if attr_name in own:
                out.append(own[attr_name])
            elif attr_name in _SUB_ENV_METHODS:
                out.append(functools.partial(self._sub_env_method, attr_name, i))
            else:
                out.append(getattr(self.venv, attr_name))
        return out

    def set_attr(self, attr_name, value, indices=None):
        """Sets the attribute for the sub-envs of ``indices``: for all of them (``None``, or
        every index) on the shared VecEnv; for some, on those sub-envs only."""
        idx = self._idx(indices)
        if set(idx) == set(range(self.num_envs)):
            setattr(self.venv, attr_name, value)
            for d in self._sub_attrs:
                d.pop(attr_name, None)
        else:
            for i in idx:
                self._sub_attrs[i][attr_name] = value

    def has_attr(self, attr_name):
        """Whether every sub-env has ``attr_name`` (as ``get_attr`` would find it):
        sb3-contrib's test for action masking."""
        try:
            self.get_attr(attr_name)
        except AttributeError:
            return False
        return True

    def env_method(self, method_name, *args, indices=None, **kwargs):
        """Calls ``method_name`` of each sub-env of ``indices``: ``action_masks`` (each
        one's mask row, what ``MaskablePPO`` stacks), or a callable set for it with
        ``set_attr``. Nothing else is per sub-env: the slots are one simulation."""
        idx = self._idx(indices)
        if method_name in _SUB_ENV_METHODS:
            if args or kwargs:
                raise TypeError(f"{method_name}() takes no arguments")
            return list(self.action_masks()[idx])
        if all(callable(self._sub_attrs[i].get(method_name)) for i in idx):
            return [self._sub_attrs[i][method_name](*args, **kwargs) for i in idx]
        raise NotImplementedError(
            f"env_method({method_name!r}): pherl's sub-envs are slots of one simulation; only "
            f"{', '.join(_SUB_ENV_METHODS)} is per sub-env (call the VecEnv or pherl directly)"
        )

    def _sub_env_method(self, method_name, i):
        """Sub-env ``i``'s answer to ``method_name``, one of ``_SUB_ENV_METHODS``."""
        if method_name != "action_masks":
            raise AttributeError(method_name)
        return self.action_masks()[i]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._idx(indices))

    def _idx(self, indices):
        """``indices`` (``None``: all, one int, or an iterable of ints; negative ones count
        from the end, as SB3's ``DummyVecEnv``) as a list in ``0..num_envs``."""
        n = self.num_envs
        if indices is None:
            return list(range(n))
        if isinstance(indices, (int, np.integer)) and not isinstance(indices, (bool, np.bool_)):
            indices = [indices]
        out = []
        for i in indices:
            if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
                raise TypeError(f"indices must be integers, got {type(i).__name__}")
            if not -n <= i < n:
                raise IndexError(f"sub-env index {i} out of range 0..{n}")
            out.append(int(i) % n)
        return out
