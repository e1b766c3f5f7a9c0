"""Smoke test of the learning examples and of the script that writes the README's table
(examples/python/learning_table.py): every example (NumPy PPO, SB3 PPO, sb3-contrib
MaskablePPO) trains for a tiny budget with the real libraries, and the record, the
markdown table and the README's marked section come out well formed. The full runs
(minutes each) are not part of the test run; docs/results/learning-table.json is theirs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "examples" / "python" / "learning_table.py"
EXAMPLES = ("cleanrl_ppo", "sb3_ppo", "maskable_ppo")


def run_table(tmp_path, *extra, readme_text=None):
    readme = tmp_path / "README.md"
    readme.write_text(readme_text if readme_text is not None else
                      "before\n<!-- learning-table:begin -->\nstale\n<!-- learning-table:end -->\nafter\n")
    out = tmp_path / "results" / "table"
    cmd = [sys.executable, str(SCRIPT), "--seeds", "3,4", "--eval-seeds", "2",
           "--steps", "cleanrl_ppo=3000", "--steps", "sb3_ppo=10240",
           "--steps", "maskable_ppo=10240", "--out", str(out), "--readme", str(readme), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path), out, readme


def test_every_example_trains_and_the_table_is_written(tmp_path):
    r, out, readme = run_table(tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    rec = json.loads(out.with_suffix(".json").read_text())
    for key in ("date_utc", "machine", "versions", "command", "wall_s", "examples"):
        assert key in rec, key
    assert rec["machine"]["nproc"] >= 1 and rec["machine"]["cpu_model"]
    for lib in ("torch", "stable_baselines3", "sb3_contrib", "numpy", "pherl"):
        assert lib in rec["versions"], lib
    assert list(rec["examples"]) == list(EXAMPLES)
    for name, ex in rec["examples"].items():
        assert [run["seed"] for run in ex["runs"]] == [3, 4], name
        for run in ex["runs"]:
            assert run["steps_done"] >= ex["steps"], (name, run["steps_done"])
            assert run["wall_s"] > 0 and run["train_wall_s"] >= 0
            assert run["eval_seeds"] == [10_000, 10_001]
            for pol in ("trained_greedy", "trained_sampled", "random_legal", "always_stay"):
                per = run["eval"][pol]
                assert len(per["return"]) == len(per["travel"]) == len(per["return_as_printed"]) == 2
                assert per["return_mean"] == pytest.approx(sum(per["return"]) / 2)
            # Staying in a blocked lane costs far more than moving at random (the task's
            # point): a broken evaluation or task shows here.
            ev = run["eval"]
            assert ev["always_stay"]["travel_mean"] > 3 * ev["random_legal"]["travel_mean"]
            assert ev["always_stay"]["return_mean"] < ev["random_legal"]["return_mean"] - 50
        s = ex["summary"]
        assert s["trained_greedy"]["vs_random_legal_return"]["seed_pairs"] == 4
        # Two training seeds give two distinct policies (the seed reaches the learner):
        # their sampled actions, drawn from the same generator, differ.
        a, b = (run["eval"]["trained_sampled"]["return"] for run in ex["runs"])
        assert a != b, f"{name}: training seeds 3 and 4 gave the same policy"

    md = out.with_suffix(".md").read_text()
    for name in EXAMPLES:
        assert f"`{name}.py`" in md
    assert "uniform random legal" in md and "always `stay`" in md
    text = readme.read_text()
    assert text.startswith("before\n<!-- learning-table:begin -->\n| run (budget, seeds)")
    assert text.endswith("<!-- learning-table:end -->\nafter\n")
    assert "stale" not in text
    table_rows = [line for line in text.splitlines() if line.startswith("| `")]
    assert len(table_rows) == 3


def test_a_readme_without_the_markers_is_refused_before_any_training(tmp_path):
    r, out, readme = run_table(tmp_path, readme_text="no markers here\n")
    assert r.returncode == 2, r.stdout + r.stderr
    assert "learning-table:begin" in r.stderr
    assert not out.with_suffix(".json").exists()
    assert readme.read_text() == "no markers here\n"


def test_the_same_seed_reproduces_the_same_run(tmp_path):
    """Seeded end to end: the record of one example, run twice with one seed, agrees."""
    recs = []
    for i in range(2):
        d = tmp_path / str(i)
        d.mkdir()
        r = subprocess.run([sys.executable, str(ROOT / "examples" / "python" / "maskable_ppo.py"),
                            "--seed", "5", "--total-steps", "10240", "--eval-seeds", "2",
                            "--json", str(d / "r.json")], capture_output=True, text=True)
        assert r.returncode == 0, r.stdout + r.stderr
        recs.append(json.loads((d / "r.json").read_text()))
    assert recs[0]["curve"] == recs[1]["curve"]
    assert recs[0]["eval"] == recs[1]["eval"]
