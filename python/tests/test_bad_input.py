"""Bad input from Python raises a Python exception with pherl's message; it never
crashes the interpreter (nor raises pyo3's PanicException)."""

from __future__ import annotations

import numpy as np
import pytest

import pherl
from pherl_cases import SMALL


@pytest.fixture
def env():
    e = pherl.Env(SMALL["highway"])
    e.reset(0)
    return e


@pytest.fixture
def venv():
    v = pherl.VecEnv(SMALL["intersection"], 2)
    v.reset()
    return v


def test_wrong_shape(env, venv):
    with pytest.raises(ValueError, match=r"actions must have shape \[30\].*got \[29\]"):
        env.step(np.zeros(29, np.int64))
    with pytest.raises(ValueError, match=r"shape \[2, 24\] or \[48\]"):
        venv.step(np.zeros((24, 2), np.int64))
    with pytest.raises(ValueError):
        venv.step([[0, 1], [1]])  # ragged


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.bool_, np.complex64])
def test_wrong_dtype(env, dtype):
    with pytest.raises(TypeError, match="integer array"):
        env.step(np.zeros(30, dtype))


def test_non_array(env):
    with pytest.raises(TypeError):
        env.step("stay")
    with pytest.raises(TypeError):
        env.step(None)


@pytest.mark.parametrize("dtype", [np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16,
                                   np.uint32, np.uint64])
def test_every_integer_dtype_works(env, dtype):
    env.step(np.zeros(30, dtype))
    env.step(list(range(3)) * 10)  # a list of ints too
    env.step(np.zeros(60, dtype)[::2])  # not contiguous


@pytest.mark.parametrize("bad", [3, -1, 2**31, 2**32 + 1])
def test_action_out_of_range(env, bad):
    a = np.zeros(30, np.int64)
    a[4] = bad
    with pytest.raises(ValueError, match=rf"action {bad} of copy 0 slot 4 is out of range: actions are 0..3 \(stay, left, right\)"):
        env.step(a)
    # the env is untouched by a refused step
    assert env.step_count == 0


INTS = [np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16, np.uint32, np.uint64]


@pytest.mark.parametrize("dtype", INTS)
@pytest.mark.parametrize("layout", ["contiguous", "strided", "byteswapped", "unaligned"])
def test_out_of_range_in_every_dtype_and_layout(env, dtype, layout):
    """Every integer width is range-checked in place (contiguous, aligned, native byte
    order) or through a conversion (the other layouts), with the same message: the first
    bad entry's value, copy and slot."""
    info = np.iinfo(dtype)
    bads = [3, info.max] + ([-1, info.min] if info.min < 0 else [])
    for bad in bads:
        a = np.zeros(30, dtype)
        a[7] = 2  # in range: fine
        a[9] = bad
        a[20] = 3  # a later bad entry: the message names the first
        a = relayout(a, layout)
        with pytest.raises(ValueError, match=rf"^action {bad} of copy 0 slot 9 is out of range: actions are 0\.\.3 "):
            env.step(a)
    assert env.step_count == 0  # refused steps leave the env untouched
    good = relayout(np.arange(30, dtype=dtype) % 3, layout)
    env.step(good)
    assert env.step_count == 1


def relayout(a, layout):
    """`a` (1-D) as an array of the same values in another memory layout."""
    if layout == "strided":
        b = np.zeros(2 * len(a), a.dtype)
        b[::2] = a
        return b[::2]
    if layout == "byteswapped":
        return a.astype(a.dtype.newbyteorder())
    if layout == "unaligned":
        if a.dtype.itemsize == 1:
            return a
        raw = np.zeros(a.nbytes + 1, np.uint8)[1:]
        b = raw.view(a.dtype)
        b[:] = a
        assert not b.flags.aligned
        return b
    return a


def test_uint64_beyond_int64(env):
    a = np.zeros(30, np.uint64)
    a[0] = 2**63 + 5
    with pytest.raises(ValueError, match=f"action {2**63 + 5} of copy 0 slot 0 is out of range"):
        env.step(a)


def test_out_of_range_vec(venv):
    a = np.full((2, venv.num_slots), venv.neutral_action)
    a[1, 3] = 2
    with pytest.raises(ValueError, match=r"action 2 of copy 1 slot 3 is out of range: actions are 0..2 \(yield, go\)"):
        venv.step(a)


def test_step_before_reset_and_after_done():
    e = pherl.Env(SMALL["grid"])
    with pytest.raises(RuntimeError, match=r"reset\(seed\) before step"):
        e.step(np.zeros(e.num_slots, np.int64))
    v = pherl.VecEnv(SMALL["grid"], 2)
    with pytest.raises(RuntimeError, match=r"reset\(\) before step"):
        v.step(np.zeros((2, v.num_slots), np.int64))
    e.reset(1)
    while not e.episode_done:
        e.step(np.full(e.num_slots, e.neutral_action))
    with pytest.raises(RuntimeError, match="episode is over"):
        e.step(np.full(e.num_slots, e.neutral_action))


@pytest.mark.parametrize(
    "text, message",
    [
        ("scenario:\n  kind: highway\n  lanes: 0\n", r"scenario: highway.lanes: must be"),
        ("scenario:\n  kind: highway\n  lanez: 2\n", r"unknown field `lanez`"),
        ("scenario:\n  kind: motorway\n", r"motorway"),
        ("scenario:\n  lanes: 2\n  kind: highway\n", r"first key of a scenario must be `kind`"),
        ("foo: 1\n", r"expected a run config"),
        ("kind: highway\ndemand: {vehicles: 200}\n", r"max_agents|vehicles"),
        ("[1, 2", r"scenario config"),
        # Keys the CLI refuses are refused here too (the binding reads only the scenario).
        ("scenario:\n  kind: highway\ndemand: {vehicles: 5}\n", r"unknown field `demand`"),
        ("scenario: {kind: grid}\nkind: highway\n", r"has both `kind:` .* and `scenario:`"),
        ("scenarios: []\n", r"scenarios: the list is empty"),
        (
            "scenarios:\n - {name: a, scenario: {kind: highway}, trails: [1]}\n",
            r"unknown field `trails`",
        ),
        (
            "scenarios:\n - {name: a, scenario: {kind: highway}}\n - {name: a, scenario: {kind: grid}}\n",
            r"scenarios\[1\].name: `a` is already the name of scenarios\[0\]",
        ),
        ("seeds: [1]\nscenarios:\n - {name: a, scenario: {kind: highway}}\nbogus: 1\n", r"unknown field `bogus`"),
    ],
)
def test_config_errors(text, message):
    with pytest.raises(pherl.ConfigError, match=message):
        pherl.Env(text)
    with pytest.raises(ValueError):  # ConfigError is a ValueError
        pherl.VecEnv(text, 2)


def test_config_file_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="cannot read config file .*nope.yaml"):
        pherl.Env(tmp_path / "nope.yaml")
    with pytest.raises(FileNotFoundError):
        pherl.Env("nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("scenario:\n  kind: grid\n  rows: 0\n")
    with pytest.raises(pherl.ConfigError, match=r"bad.yaml: scenario: grid.rows"):
        pherl.Env(bad)
    with pytest.raises(TypeError, match="config must be YAML text, a path"):
        pherl.Env(42)
    # A one-line str naming a path that is not a file is not read as YAML.
    with pytest.raises(FileNotFoundError, match="config `configs/highway`: no such file"):
        pherl.Env("configs/highway")
    with pytest.raises(IsADirectoryError, match="is a directory"):
        pherl.Env(str(tmp_path))


def test_every_config_file_loads(tmp_path):
    """Every scenario config of configs/ loads, every plan of every reproduce config
    too: the binding's lists of the CLI's keys (crates/py/src/config.rs) stay in step
    with the configs the CLI reads. Every sweep file plans its cells."""
    import re

    from pherl_cases import CONFIGS

    files = sorted(p for p in CONFIGS.glob("*.yaml") if p.name != "field-demo.yaml")
    sweeps = [p for p in files if p.name.startswith("sweep-")]
    assert len(sweeps) >= 2
    for path in sweeps:
        plan = pherl._pherl.sweep_plan(str(path), str(tmp_path / path.stem))
        assert plan["cells"] and not any(c["done"] for c in plan["cells"]), path
    files = [p for p in files if p not in sweeps]
    assert len(files) >= 7
    for path in files:
        names = re.findall(r"^  - name: (\S+)", path.read_text(), re.M)
        for name in names or [None]:
            env = pherl.Env(path, name)
            assert env.num_slots > 0, (path, name)


def test_scenario_selection_errors():
    from pherl_cases import CONFIGS

    with pytest.raises(pherl.ConfigError, match="several scenarios .*highway, intersection, grid"):
        pherl.Env(CONFIGS / "reproduce-quick.yaml")
    with pytest.raises(pherl.ConfigError, match="`nope` is not in the config"):
        pherl.Env(CONFIGS / "reproduce-quick.yaml", "nope")
    with pytest.raises(pherl.ConfigError, match="of kind `highway`"):
        pherl.Env(CONFIGS / "highway.yaml", "grid")


def test_vec_env_arguments():
    with pytest.raises(ValueError, match="copies must be in 1..=4096"):
        pherl.VecEnv(SMALL["grid"], 0)
    with pytest.raises(ValueError, match="copies must be in 1..=4096, got -1"):
        pherl.VecEnv(SMALL["grid"], -1)
    with pytest.raises(ValueError, match="threads must be in 0..=1024"):
        pherl.VecEnv(SMALL["grid"], 2, threads=-1)
    with pytest.raises(ValueError, match=r"seed must be a whole number in 0..=18446744073709551615 .*got -1"):
        pherl.VecEnv(SMALL["grid"], 2, seed=-1)
    with pytest.raises(ValueError, match=rf"seed must be a whole number .*got {2**64}"):
        pherl.Env(SMALL["grid"]).reset(2**64)
    with pytest.raises(ValueError, match="episode must be a whole number"):
        pherl.episode_seed(0, 0, -1)
    with pytest.raises(IndexError, match="copy -1 out of range 0..2"):
        pherl.VecEnv(SMALL["grid"], 2).stats(-1)
    # Valid on their own, too many slots together: refused before anything is allocated
    # (an allocation failure would abort the interpreter).
    huge = "kind: highway\nmax_agents: 100000\ndemand: {vehicles: 1}\n"
    with pytest.raises(pherl.ConfigError, match=r"4096 copies × 100000 agent slots each exceed"):
        pherl.VecEnv(huge, 4096, threads=1)
    with pytest.raises(ValueError, match="seed must be a whole number"):
        pherl.Env(SMALL["grid"]).reset(-1)


def test_arrays_are_read_only_outputs(env):
    """The arrays are outputs (overwritten by the next step): writing them is refused."""
    with pytest.raises(ValueError, match="read-only"):
        env.obs[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        env.active[:] = True
    kept = env.obs.copy()  # copies are the user's
    kept[0, 0] = 1.0


def test_arrays_changed_in_place_are_reported(env):
    env.obs.shape = (env.num_slots * env.obs_dim,)  # a reshape in place keeps the count
    env.step(np.zeros(30, np.int64))
    env.obs.dtype = np.int16  # a retype in place changes it
    with pytest.raises(RuntimeError, match="cannot write the `obs` array: it was changed"):
        env.step(np.zeros(30, np.int64))


def test_bools_are_not_integers():
    # `bool` is a subclass of `int` in Python: `reset(True)` and `copies=True` meant seed
    # 1 and one copy without a word.
    env = pherl.Env(SMALL["grid"])
    with pytest.raises(TypeError, match="seed must be an integer, not bool"):
        env.reset(True)
    with pytest.raises(TypeError, match="copies must be an integer, not bool"):
        pherl.VecEnv(SMALL["grid"], True)
    with pytest.raises(TypeError, match="threads must be an integer, not bool"):
        pherl.VecEnv(SMALL["grid"], 2, threads=False)
    with pytest.raises(TypeError, match="seed must be an integer, not bool"):
        pherl.VecEnv(SMALL["grid"], 2, seed=True)
    v = pherl.VecEnv(SMALL["grid"], 2)
    with pytest.raises(TypeError, match="seed must be an integer, not bool"):
        v.reset(seed=False)
    with pytest.raises(TypeError, match="copy must be an integer, not bool"):
        v.stats(True)
    with pytest.raises(TypeError, match="copy must be an integer, not bool"):
        v.trip_records(False)
    with pytest.raises(TypeError, match="index must be an integer, not bool"):
        pherl.episode_seed(0, True, 0)
    with pytest.raises(TypeError, match="seed must be an integer, not str"):
        env.reset("3")
    from pherl._agents import check_seed

    with pytest.raises(TypeError, match="seed must be an integer or None, got bool"):
        check_seed(True)
    from pherl.gymnasium import SlotVectorEnv

    with pytest.raises(TypeError, match="seed must be one int"):
        SlotVectorEnv(SMALL["grid"], 1).reset(seed=True)
    # Integers of every kind still are.
    env.reset(np.uint64(3))
    v.reset(seed=np.int32(4))
    assert v.stats(np.int64(1))["steps"] == 0


def test_masked_action_arrays_are_refused(env, venv):
    # The mask would be ignored: the masked entries' hidden values would be executed.
    a = np.ma.masked_array(np.zeros(30, np.int64), mask=[False] * 29 + [True])
    with pytest.raises(TypeError, match="masked array"):
        env.step(a)
    with pytest.raises(TypeError, match="masked array"):
        venv.step(np.ma.masked_array(np.zeros((2, venv.num_slots), np.int64)))
    env.step(a.filled(0))  # what the message suggests works


def test_masked_arrays_are_refused_by_the_adapters():
    from pherl.gymnasium import SlotVectorEnv

    g = SlotVectorEnv(SMALL["highway"], 1)
    g.reset(seed=0)
    with pytest.raises(TypeError, match="masked array"):
        g.step(np.ma.masked_array(np.zeros(g.num_envs, np.int64)))
    e = pherl.Env(SMALL["highway"])
    e.reset(0)
    m = np.ma.masked_array(e.action_mask)
    with pytest.raises(TypeError, match="masked array"):
        pherl.heuristic_actions(e.action_pheromone, m, e.active, e.neutral_action)


def test_an_env_shared_by_two_threads_is_a_clear_error():
    import threading

    # Big enough that one step takes a while (it runs without the GIL).
    v = pherl.VecEnv(SMALL["highway"], 64, threads=1)
    v.reset()
    actions = np.full((64, v.num_slots), v.neutral_action, np.int64)
    errors = []

    def run():
        for _ in range(40):
            try:
                v.step(actions)
            except RuntimeError as e:
                errors.append(str(e))

    threads = [threading.Thread(target=run) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors, "the threads never overlapped: nothing was tested"
    for e in errors:
        assert "in use by another thread" in e, e
        assert "borrowed" not in e, e
