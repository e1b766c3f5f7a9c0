"""Type stubs of the Rust extension (see the `pherl` package docstring for the contract)."""

from os import PathLike
from typing import Any, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

Config = Union[str, PathLike]

class ConfigError(ValueError): ...

def episode_seed(base_seed: int, index: int, episode: int) -> int: ...
def cli(args: list[str]) -> int: ...
def record(
    config: Config,
    policy: Any,
    path: Union[str, PathLike],
    seed: int = 0,
    html: Optional[Union[str, PathLike]] = None,
    scenario: Optional[str] = None,
    name: Optional[str] = None,
) -> dict: ...
def replay_html(recording: Union[str, PathLike], html: Union[str, PathLike]) -> int: ...

# The sweep's native half (pherl.sweep): plan, one cell, summary.
def sweep_plan(file: str, out: Optional[str] = None) -> dict: ...
def sweep_run_cell(cell_id: str, label: str, config_yaml: str, dir: str, threads: int = 1) -> int: ...
def sweep_summarize(file: str, out: str) -> dict: ...
def sweep_cell_record() -> str: ...

class Env:
    """One scenario; arrays `[S, ...]` overwritten in place by `reset` / `step`."""

    def __init__(
        self,
        config: Config,
        scenario: Optional[str] = None,
        name: Optional[str] = None,
        ego: Optional[int] = None,
    ) -> None: ...
    def reset(self, seed: int) -> None: ...
    def step(self, actions: npt.ArrayLike) -> None: ...
    # The PettingZoo adapter's fast path (pherl._agents.SlotAgents); not public API.
    def _step_agents(
        self, actions: Any, ids: tuple[str, ...], index: dict[str, int], mask_in_obs: bool
    ) -> Optional[tuple[dict, dict, dict, dict, dict, list[str]]]: ...
    def _agent_dicts(self, ids: tuple[str, ...], mask_in_obs: bool, finished: bool) -> tuple: ...
    def close(self) -> None: ...
    closed: bool
    def __enter__(self) -> "Env": ...
    def __exit__(self, *args: Any) -> bool: ...
    def spec(self) -> dict[str, Any]: ...
    def state(self) -> npt.NDArray[np.float32]: ...
    def trip_records(self) -> dict[str, np.ndarray]: ...
    def render(self, width: int = 640, height: int = 320, field: bool = True) -> npt.NDArray[np.uint8]: ...
    def render_pixel_of(self, slot: int, width: int = 640, height: int = 320) -> Optional[tuple[int, int]]: ...
    @property
    def ego(self) -> Optional[int]: ...
    def stats(self) -> dict[str, Any]: ...
    obs: npt.NDArray[np.float32]
    action_mask: npt.NDArray[np.int8]
    action_pheromone: npt.NDArray[np.float32]
    active: npt.NDArray[np.bool_]
    reward: npt.NDArray[np.float32]
    terminated: npt.NDArray[np.bool_]
    truncated: npt.NDArray[np.bool_]
    episode_done: bool
    step_count: int
    num_slots: int
    obs_dim: int
    action_count: int
    neutral_action: int
    num_zones: int
    name: str
    kind: str
    config_yaml: str

class VecEnv:
    """K copies; arrays `[K, S, ...]` overwritten in place; next-step auto-reset."""

    def __init__(
        self,
        config: Config,
        copies: int,
        threads: int = 0,
        seed: int = 0,
        scenario: Optional[str] = None,
        name: Optional[str] = None,
    ) -> None: ...
    def reset(self, seed: Optional[int] = None) -> None: ...
    def step(self, actions: npt.ArrayLike) -> None: ...
    def close(self) -> None:
        """Ends the helper threads; `reset` / `step` raise afterwards (also on leaving `with`)."""
    closed: bool
    def __enter__(self) -> "VecEnv": ...
    def __exit__(self, *args: Any) -> bool: ...
    def spec(self) -> dict[str, Any]: ...
    def state(self) -> npt.NDArray[np.float32]: ...
    def trip_records(self, copy: int) -> dict[str, np.ndarray]: ...
    def stats(self, copy: int) -> dict[str, Any]: ...
    obs: npt.NDArray[np.float32]
    action_mask: npt.NDArray[np.int8]
    action_pheromone: npt.NDArray[np.float32]
    active: npt.NDArray[np.bool_]
    reward: npt.NDArray[np.float32]
    terminated: npt.NDArray[np.bool_]
    truncated: npt.NDArray[np.bool_]
    episode_done: npt.NDArray[np.bool_]
    just_reset: npt.NDArray[np.bool_]
    step_count: npt.NDArray[np.uint32]
    copies: int
    threads: int
    seed: int
    num_slots: int
    obs_dim: int
    action_count: int
    neutral_action: int
    num_zones: int
    name: str
    kind: str
    config_yaml: str

def is_signals_config(config: Config) -> bool: ...

class SignalsEnv:
    """The ``signals`` scenario (traffic lights as sumo-rl's agents) of the config at a
    path; ``pherl.pettingzoo.parallel_env`` wraps it."""

    def __init__(self, config: Config, seed: int = 0, ts_ids: Optional[List[str]] = None) -> None: ...
    def reset(self, seed: int) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.bool_]]: ...
    def step(
        self, actions: List[int]
    ) -> Tuple[Tuple[npt.NDArray[np.float32], npt.NDArray[np.bool_], npt.NDArray[np.float32]], bool]: ...
    agent_ids: List[str]
    obs_dims: List[int]
    action_counts: List[int]
    max_steps: int
    sim_time: float
