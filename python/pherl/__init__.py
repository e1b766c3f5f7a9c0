"""pherl from Python: the thesis's traffic scenarios as fast multi-agent environments.

The batch API (this module) is the primary one:

- ``pherl.Env(config, scenario=None)``: one scenario. ``config`` is a path (``str`` or
  ``os.PathLike``) or YAML text holding a run config (``scenario:``, as
  ``configs/highway.yaml``), a reproduce config (``scenarios:``; pick one with
  ``scenario=NAME``) or a bare scenario section (``kind: highway ...``).
- ``pherl.VecEnv(config, copies, threads=0, seed=0)``: ``copies`` independent copies
  stepped in parallel on Rust threads (``threads=0``: one per core, at most one per copy),
  with next-step auto-reset: the step after a copy's ``episode_done`` resets that copy
  (its actions are ignored) and sets ``just_reset``. Copy ``i``'s episode ``e`` runs on
  ``pherl.episode_seed(seed, i, e)``, whatever the thread count.

Both own preallocated NumPy arrays that Rust overwrites in place after every ``reset`` /
``step`` (``VecEnv`` shapes; ``Env`` drops the leading ``K``):

=====================  =================  =================================================
``obs``                ``[K, S, D]`` f32  observation rows (zero for empty slots)
``action_mask``        ``[K, S, A]`` i8   1 = legal
``action_pheromone``   ``[K, S, A]`` f32  pheromone level each action leads to (eq. 6.1/6.2)
``active``             ``[K, S]`` bool    slot holds an agent that acts in the next step
``reward``             ``[K, S]`` f32     reward of the action just taken
``terminated``         ``[K, S]`` bool    the slot's agent arrived in this step
``truncated``          ``[K, S]`` bool    the slot's agent was cut off by the step limit
``episode_done``       ``[K]`` bool       the copy's episode ended in this step
``just_reset``         ``[K]`` bool       the copy's rows are a new episode's first ones
``step_count``         ``[K]`` u32        steps since the copy's last reset
=====================  =================  =================================================

**Contract: the arrays are overwritten by the next ``reset`` / ``step``. Copy what you
keep** (``env.obs.copy()``). Do not resize or retype them, and do not read them from
another thread while ``step`` runs (it releases the GIL).

Actions are an integer array of shape ``[K, S]`` (or ``[K * S]``; ``[S]`` for ``Env``),
any integer dtype, read by position whatever their memory layout; every entry must be in
``0..A`` (give empty slots ``spec()["neutral_action"]``). A C-contiguous array of native
byte order (what NumPy makes) is read in place, without a copy; any other array-like is
converted first. An illegal action (mask 0) is executed as the neutral
action and penalised (thesis §5.4.3).

Slots: slot ``s`` is vehicle ``s`` of the demand. An agent exists from the step its
vehicle enters (``reset`` reports none: vehicles enter during steps) until it arrives
(``terminated``) or the step limit (``truncated``); a slot is never reused within an
episode.

Errors: a config error raises :class:`ConfigError` (a ``ValueError``) with pherl's
message naming the key; a wrong actions shape raises ``ValueError``, a non-integer dtype
``TypeError``, an out-of-range action ``ValueError``, stepping before ``reset`` (or an
``Env`` after ``episode_done``) ``RuntimeError``. A NumPy masked array (its mask would be
ignored) and a ``bool`` where an integer is expected (``reset(True)``, ``copies=True``)
raise ``TypeError``. An env is not shared between threads: ``reset`` / ``step`` while
another thread is inside one of them on the same env raise ``RuntimeError`` saying so.

Watching an episode: ``pherl.record(config, policy, "episode.ndjson", seed=0,
html="episode.html")`` runs one episode under ``policy`` — a callable
``policy(obs, action_mask, active) -> actions`` called once per step with the ``Env``
arrays' shapes (e.g. ``lambda obs, mask, active: model.predict(obs)[0]`` for a trained
SB3 model), or ``"builtin"``, ``"neutral"``, ``"heuristic"`` — and writes the replay
viewer's recording (``pherl-replay/1``, as ``pherl record`` writes it) and, with
``html``, the self-contained page. An exception in the policy, or actions of the wrong
shape or range, raise from ``record`` and nothing is written.
``pherl.replay_html(recording, html)`` turns a recording into that page.

Shipped configs: ``config`` may also name one of the repository's ``configs/*.yaml``,
which the package carries (``pherl.Env("highway")``); ``pherl.config_path(name)``
returns its path and ``pherl.config_names()`` lists them. ``Env(config, ego=SLOT)``
makes slot ``SLOT`` the only agent, every other vehicle driving with the built-in
models (:mod:`pherl.ego`, the single-agent Gymnasium env registered as
``pherl/Highway-v0`` etc. on ``import pherl`` when Gymnasium is installed).
``Env.render(width, height, field=True)`` draws the current state as a ``uint8 [height,
width, 3]`` array.

Envs pickle by their scenario's YAML (``config_yaml``); a pickled env comes back fresh
(reset it). Adapters: :mod:`pherl.pettingzoo` (``ParallelEnv``),
:mod:`pherl.gymnasium` (``SlotVectorEnv``), :mod:`pherl.rllib` (RLlib ``MultiAgentEnv``)
and :mod:`pherl.sb3` (Stable-Baselines3 ``VecEnv``); they import their framework only
when imported themselves.
"""

import importlib.util as _importlib_util

from ._agents import check_not_masked as _check_not_masked
from ._configs import config_names, config_path
from ._pherl import ConfigError, Env, VecEnv, __version__, episode_seed, record, replay_html

ConfigError.__module__ = "pherl"

if _importlib_util.find_spec("gymnasium") is not None:
    # Gymnasium is optional: with it, `gymnasium.make("pherl/Highway-v0")` etc.
    from .ego import register_envs as _register_envs

    _register_envs()

__all__ = [
    "ConfigError",
    "Env",
    "VecEnv",
    "config_names",
    "config_path",
    "episode_seed",
    "heuristic_actions",
    "record",
    "replay_html",
    "__version__",
]


def heuristic_actions(action_pheromone, action_mask, active, neutral_action):
    """The pheromone heuristic (thesis §6.2.2, ``pherl eval --policy heuristic``).

    Per active slot, the legal action with the highest ``action_pheromone`` (ties to the
    lower index); the neutral action for empty slots and slots with no legal action.
    Works on ``Env`` (``[S, A]``) and ``VecEnv`` (``[K, S, A]``) arrays; returns int64.
    """
    import operator

    import numpy as np

    for name, a in (
        ("action_pheromone", action_pheromone),
        ("action_mask", action_mask),
        ("active", active),
    ):
        _check_not_masked(name, a)
    action_pheromone = np.asarray(action_pheromone)
    action_mask = np.asarray(action_mask)
    active = np.asarray(active)
    # The same [.., S, A] shape for the two per-action arrays and [.., S] for `active`:
    # numpy would otherwise broadcast one copy's values over all copies without a word.
    if action_pheromone.ndim < 2 or action_pheromone.shape != action_mask.shape:
        raise ValueError(
            "action_pheromone and action_mask must have the same shape [S, A] or [K, S, A], "
            f"got {list(action_pheromone.shape)} and {list(action_mask.shape)}"
        )
    if active.shape != action_mask.shape[:-1]:
        raise ValueError(
            f"active must have shape {list(action_mask.shape[:-1])} (the masks' without A), "
            f"got {list(active.shape)}"
        )
    try:
        neutral_action = operator.index(neutral_action)
    except TypeError:
        raise TypeError(f"neutral_action must be an integer, got {type(neutral_action).__name__}") from None
    if not 0 <= neutral_action < action_mask.shape[-1]:
        raise ValueError(f"neutral_action must be in 0..{action_mask.shape[-1] - 1}, got {neutral_action}")
    legal = action_mask.astype(bool)
    values = np.where(legal, action_pheromone, -np.inf)
    best = np.argmax(values, axis=-1)
    ok = active & legal.any(axis=-1)
    return np.where(ok, best, neutral_action).astype(np.int64)
