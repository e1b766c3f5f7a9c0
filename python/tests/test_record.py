"""`pherl.record` and `pherl.replay_html`: an episode driven from Python, recorded for the
replay viewer exactly as the policy chose it, and every bad input refused."""

from __future__ import annotations

import json

import numpy as np
import pytest

import pherl
from pherl_cases import SMALL

LEFT = 1  # highway actions: stay, left, right


def lines(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def always_left(obs, mask, active):
    assert obs.dtype == np.float32 and mask.dtype == np.bool_ and active.dtype == np.bool_
    assert obs.shape[0] == mask.shape[0] == active.shape[0]
    return np.full(active.shape[0], LEFT, dtype=np.int64)


def test_a_python_policy_is_recorded_as_it_chose(tmp_path):
    out, page = tmp_path / "ep.ndjson", tmp_path / "ep.html"
    calls = []

    def policy(obs, mask, active):
        calls.append(int(active.sum()))
        return always_left(obs, mask, active)

    r = pherl.record(SMALL["highway"], policy, out, seed=3, html=page)
    rec = lines(out)
    header, steps, end = rec[0], [x for x in rec if x["type"] == "step"], rec[-1]
    assert header["policy"]["name"] == "python" and header["episode_seed"] == 3
    assert header["action_source"] == "policy"
    assert end["type"] == "end" and r["frames"] == end["frames"] == len(steps) == r["steps"] + 1
    assert r["bytes"] == out.stat().st_size and r["html"] == page
    # One call per step the episode ran; every vehicle that acted chose `left`, flagged
    # illegal (4) on the leftmost lane, where the mask forbids it.
    assert len(calls) == r["steps"]
    chosen = [v for s in steps for v in s["veh"] if v[7] is not None]
    assert chosen and all(v[7] == LEFT for v in chosen)
    cols = header["vehicle_columns"]
    lane, flags = cols.index("lane"), cols.index("flags")  # lane ids = indices here
    leftmost = header["scenario"]["config"]["lanes"] - 1
    on_left = [v for v in chosen if v[lane] == leftmost]
    assert on_left and all(v[flags] & 4 for v in on_left)
    assert "pherl-replay" in page.read_text() and page.read_text().count('"type":"step"') == len(steps)
    # The same seed and policy give the same bytes; replay_html makes the same page.
    again = tmp_path / "again.ndjson"
    pherl.record(SMALL["highway"], always_left, again, seed=3)
    assert again.read_bytes() == out.read_bytes()
    page2 = tmp_path / "again.html"
    assert pherl.replay_html(again, page2) == len(steps)
    assert page2.read_bytes() == page.read_bytes()


@pytest.mark.parametrize("method", ["builtin", "neutral", "heuristic"])
def test_methods_by_name_record_a_whole_episode(tmp_path, method):
    out = tmp_path / f"{method}.ndjson"
    r = pherl.record(SMALL["intersection"], method, out)
    rec = lines(out)
    assert rec[0]["policy"]["name"] == method and rec[-1]["type"] == "end"
    assert r["all_arrived"] and rec[-1]["all_arrived"]
    assert rec[0]["action_source"] == ("none" if method == "builtin" else "policy")


def test_a_policy_that_raises_raises_from_record_and_writes_nothing(tmp_path):
    out = tmp_path / "never.ndjson"

    def broken(obs, mask, active):
        raise KeyError("inside the policy")

    with pytest.raises(KeyError, match="inside the policy"):
        pherl.record(SMALL["highway"], broken, out)
    assert not out.exists()


@pytest.mark.parametrize(
    "policy, error, match",
    [
        (lambda o, m, a: np.zeros(3, dtype=np.int64), ValueError, "shape"),
        (lambda o, m, a: np.full(a.shape[0], 7), ValueError, "0..3"),
        (lambda o, m, a: np.zeros(a.shape[0], dtype=np.float32), TypeError, "integer"),
        ("perl", ValueError, "unknown method `perl`"),
        (42, ValueError, "callable"),
    ],
)
def test_bad_policies_are_refused_by_name(tmp_path, policy, error, match):
    out = tmp_path / "bad.ndjson"
    with pytest.raises(error, match=match):
        pherl.record(SMALL["highway"], policy, out)
    assert not out.exists()


def test_bad_arguments_are_refused(tmp_path):
    with pytest.raises(pherl.ConfigError, match="lanes"):
        pherl.record("kind: highway\nlanes: 0\n", "neutral", tmp_path / "x.ndjson")
    with pytest.raises(ValueError, match="seed"):
        pherl.record(SMALL["highway"], "neutral", tmp_path / "x.ndjson", seed=-1)
    with pytest.raises(TypeError):
        pherl.record(SMALL["highway"], "neutral", tmp_path / "x.ndjson", seed=True)
    with pytest.raises(OSError, match="cannot write the recording"):
        pherl.record(SMALL["highway"], "neutral", tmp_path / "no" / "dir" / "x.ndjson")
    bad = tmp_path / "bad.ndjson"
    bad.write_text('{"type": "header"}\n')
    with pytest.raises(ValueError, match="line"):
        pherl.replay_html(bad, tmp_path / "bad.html")
    with pytest.raises(OSError, match="cannot read the recording"):
        pherl.replay_html(tmp_path / "missing.ndjson", tmp_path / "m.html")
