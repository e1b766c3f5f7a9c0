"""`render_mode="rgb_array"` frames, drawn in Rust (`Env.render`): shape and dtype,
vehicles' pixels where their positions say and coloured by who drives them, frames that
change as the vehicles move, the pheromone tint, the PettingZoo env's frames, bad sizes
(the ego env's frames: `test_ego.py`)."""

from __future__ import annotations

import numpy as np
import pytest

import pherl
from pherl.pettingzoo import parallel_env

EGO, AGENT, BUILTIN, BACKGROUND = (255, 170, 0), (40, 110, 255), (235, 235, 235), (34, 68, 34)
FLAT = "kind: highway\nlanes: 2\nmax_agents: 6\ndemand: {vehicles: 6}\nblockage: {count: 0}\npheromone: {in_observation: false}\n"


def colour(frame, at):
    return tuple(int(c) for c in frame[at[0], at[1]])


def test_builtin_drivers_and_agents_have_their_colours():
    e = pherl.Env(FLAT, ego=0)
    e.reset(0)
    for _ in range(6):
        e.step(np.zeros(6, np.int64))
    f = e.render(600, 200, field=False)
    assert colour(f, e.render_pixel_of(0, 600, 200)) == EGO
    assert colour(f, e.render_pixel_of(1, 600, 200)) == BUILTIN
    m = pherl.Env(FLAT)
    m.reset(0)
    for _ in range(6):
        m.step(np.zeros(6, np.int64))
    g = m.render(600, 200, field=False)
    assert colour(g, m.render_pixel_of(1, 600, 200)) == AGENT
    assert (g == AGENT).all(axis=-1).sum() > 0 and not (g == EGO).all(axis=-1).any()
    # Nothing is drawn outside the road: the frame's corners are background.
    assert colour(g, (0, 0)) == BACKGROUND and colour(g, (199, 599)) == BACKGROUND


def test_a_vehicle_moves_along_the_frame():
    e = pherl.Env(FLAT)
    e.reset(0)
    e.step(np.zeros(6, np.int64))
    a = e.render_pixel_of(0, 600, 200)
    f0 = e.render(600, 200, field=False)
    for _ in range(5):
        e.step(np.zeros(6, np.int64))
    b = e.render_pixel_of(0, 600, 200)
    f1 = e.render(600, 200, field=False)
    assert b[1] > a[1] + 20, (a, b)  # eastward, 5 s at ~20 m/s over a 1000 m road
    assert colour(f1, b) == AGENT and colour(f1, a) != AGENT
    assert colour(f0, a) == AGENT


def test_the_field_tints_the_lanes():
    e = pherl.Env("highway")
    e.reset(0)
    for _ in range(30):
        e.step(np.zeros(e.num_slots, np.int64))
    with_field = e.render(600, 200, field=True)
    without = e.render(600, 200, field=False)
    assert not np.array_equal(with_field, without)
    assert np.array_equal(without, e.render(600, 200, field=False)), "not deterministic"


def test_parallel_env_renders():
    env = parallel_env("intersection", render_mode="rgb_array", render_width=320, render_height=240)
    obs, infos = env.reset(seed=0)
    f0 = env.render()
    assert f0.shape == (240, 320, 3) and f0.dtype == np.uint8
    for _ in range(5):
        env.step({a: 1 for a in env.agents})
    f1 = env.render()
    assert not np.array_equal(f0, f1)
    assert (f1 == AGENT).all(axis=-1).sum() > 0
    assert parallel_env("intersection").render() is None
    with pytest.raises(ValueError, match="render_mode must be None or 'rgb_array'"):
        parallel_env("intersection", render_mode="human")


def test_bad_frame_sizes():
    e = pherl.Env("highway")
    for w, h, msg in [(0, 10, "width must be in 1..=4096 pixels, got 0"),
                      (10, 5000, "height must be in 1..=4096 pixels, got 5000")]:
        with pytest.raises(ValueError, match=msg):
            e.render(w, h)
    with pytest.raises(TypeError, match="width must be an integer, not bool"):
        e.render(True, 10)
