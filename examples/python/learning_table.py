#!/usr/bin/env python3
"""Runs the learning examples with several training seeds and writes the README's table.

Owns the "Training from Python" table: each example (`cleanrl_ppo.py`, `sb3_ppo.py`,
`maskable_ppo.py`) is run once per training seed at its README budget, as a subprocess
with `--json`; every trained policy is evaluated (by the example, through `common.py`)
on the same held-out seeds as uniform-random-legal and always-stay. This script then
writes

- `OUT.json`, the benchmark record: when (UTC), where (`nproc`, `/proc/cpuinfo`'s model
  name, load average before and after), the command, the versions of Python, NumPy,
  pherl, torch, SB3 and sb3-contrib the runs used, each run's budget, wall time and
  per-held-out-seed numbers, and the summary the table shows;
- `OUT.md`, the table (markdown) and a paragraph of what it says;
- with `--readme PATH`, the same table into PATH between the lines
  `<!-- learning-table:begin -->` and `<!-- learning-table:end -->` (never typed by hand).

    PYTHONPATH=target/scripts-test/real-site $(scripts/real-venv)/bin/python \\
        examples/python/learning_table.py --seeds 1,2,3,4,5 --jobs 2 --out docs/results/learning-table \\
        --readme README.md

`--steps EXAMPLE=N` overrides a budget (the smoke test runs tiny ones); `--jobs 2` runs
two examples at a time (wall times then include the contention, and the record says
how many ran at once).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from concurrent.futures import ThreadPoolExecutor

import numpy as np

HERE = Path(__file__).resolve().parent

#: Example -> (its README budget, what the budget counts, a short description).
EXAMPLES = {
    "cleanrl_ppo": (1_000_000, "agent-steps", "NumPy PPO (CleanRL-style), masked"),
    "sb3_ppo": (3_000_000, "sub-env steps", "SB3 PPO, mask in the observation"),
    "maskable_ppo": (1_000_000, "sub-env steps", "sb3-contrib MaskablePPO"),
}
BEGIN, END = "<!-- learning-table:begin -->", "<!-- learning-table:end -->"


def machine():
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"nproc": os.cpu_count(), "cpu_model": model, "platform": platform.platform(),
            "loadavg": list(os.getloadavg())}


def run_one(example, seed, steps, eval_seeds, python, workdir):
    out = Path(workdir) / f"{example}-seed{seed}.json"
    log = Path(workdir) / f"{example}-seed{seed}.log"
    cmd = [python, str(HERE / f"{example}.py"), "--seed", str(seed), "--total-steps", str(steps),
           "--eval-seeds", str(eval_seeds), "--json", str(out)]
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    t0 = time.time()
    with open(log, "w") as f:
        rc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, env=env, cwd=HERE).returncode
    wall = time.time() - t0
    if rc != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited with {rc}; its output:\n{log.read_text()[-3000:]}")
    rec = json.loads(out.read_text())
    rec["wall_s"] = round(wall, 1)
    print(f"  {example} seed {seed}: {rec['train_wall_s']} s training, {wall:.0f} s in all; greedy "
          f"{rec['eval']['trained_greedy']['return_mean']:.2f} vs random legal "
          f"{rec['eval']['random_legal']['return_mean']:.2f}", flush=True)
    return rec


def summarise(runs):
    """Across training seeds: each policy's mean over the held-out seeds, then the mean,
    standard deviation, min and max of those; and paired comparisons with the baselines."""
    out = {}
    for pol in ("trained_greedy", "trained_sampled"):
        r = {}
        for metric in ("return", "return_as_printed", "travel"):
            per_run = np.array([run["eval"][pol][f"{metric}_mean"] for run in runs])
            r[metric] = {"mean": float(per_run.mean()), "sd": float(per_run.std(ddof=1)) if len(per_run) > 1 else 0.0,
                         "min": float(per_run.min()), "max": float(per_run.max())}
        for base in ("random_legal", "always_stay"):
            for metric in ("return", "return_as_printed", "travel"):
                sign = -1 if metric == "travel" else 1
                runs_better = sum(
                    sign * (run["eval"][pol][f"{metric}_mean"] - run["eval"][base][f"{metric}_mean"]) > 0
                    for run in runs)
                seeds_better = sum(int(np.sum(sign * (np.array(run["eval"][pol][metric])
                                                      - np.array(run["eval"][base][metric])) > 0))
                                   for run in runs)
                seeds_total = sum(len(run["eval"][pol][metric]) for run in runs)
                r[f"vs_{base}_{metric}"] = {"runs_better": int(runs_better), "runs": len(runs),
                                            "seed_pairs_better": seeds_better,
                                            "seed_pairs": seeds_total}
        out[pol] = r
    for base in ("random_legal", "always_stay"):
        ev = runs[0]["eval"][base]
        for run in runs[1:]:  # same held-out seeds, same draws: the baselines must agree
            if run["eval"][base]["return"] != ev["return"]:
                raise RuntimeError(f"{base} differs between runs: not the same held-out seeds")
        out[base] = {m: ev[f"{m}_mean"] for m in ("return", "return_as_printed", "travel")}
    out["wall_s"] = [run["wall_s"] for run in runs]
    out["train_wall_s"] = [run["train_wall_s"] for run in runs]
    return out


def fmt(x):
    return f"{x:.2f}".replace("-", "−")


def table(record):
    n_eval = record["eval_seeds"]
    lines = [
        f"| run (budget, seeds) | training time per run | greedy return | beats random legal "
        f"(runs; seed pairs) | greedy travel time | greedy return as printed | sampled return |",
        "|---|---|---|---|---|---|---|",
    ]
    base = None
    for name, ex in record["examples"].items():
        s = ex["summary"]
        g, sm = s["trained_greedy"], s["trained_sampled"]
        vs = g["vs_random_legal_return"]
        t = s["train_wall_s"]
        lines.append(
            f"| `{name}.py` ({ex['description']}, {ex['steps']:,} {ex['unit']}, "
            f"{len(ex['runs'])} seeds) | {min(t):.0f}–{max(t):.0f} s "
            f"| {fmt(g['return']['mean'])} ± {fmt(g['return']['sd'])} "
            f"[{fmt(g['return']['min'])}, {fmt(g['return']['max'])}] "
            f"| {vs['runs_better']}/{vs['runs']}; {vs['seed_pairs_better']}/{vs['seed_pairs']} "
            f"| {fmt(g['travel']['mean'])} s [{fmt(g['travel']['min'])}, {fmt(g['travel']['max'])}] "
            f"| {fmt(g['return_as_printed']['mean'])} ± {fmt(g['return_as_printed']['sd'])} "
            f"| {fmt(sm['return']['mean'])} ± {fmt(sm['return']['sd'])} |")
        base = s
    for b, label in (("random_legal", "uniform random legal"), ("always_stay", "always `stay`")):
        lines.append(f"| {label} (same {n_eval} held-out seeds) | | {fmt(base[b]['return'])} | "
                     f"| {fmt(base[b]['travel'])} s | {fmt(base[b]['return_as_printed'])} | |")
    m = record["machine"]
    lines.append("")
    lines.append(
        f"Measured {record['date_utc']} on {m['nproc']} × {m['cpu_model']} (load "
        f"{m['loadavg'][0]:.1f} before, {record['loadavg_after'][0]:.1f} after; {record['jobs']} "
        f"run(s) at a time), {', '.join(f'{k} {v}' for k, v in record['versions'].items())}; "
        f"return per vehicle on {n_eval} held-out seeds ({record['eval_seed_range']}), "
        "mean ± sd [min, max] across training seeds. Written by "
        "`examples/python/learning_table.py` from the record "
        f"`{record['record_path']}`.")
    return "\n".join(lines)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", default="1,2,3", help="training seeds, comma-separated")
    p.add_argument("--examples", default=",".join(EXAMPLES))
    p.add_argument("--steps", action="append", default=[], metavar="EXAMPLE=N",
                   help="override an example's budget")
    p.add_argument("--eval-seeds", type=int, default=16)
    p.add_argument("--python", default=sys.executable, help="interpreter for the examples")
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--out", default="docs/results/learning-table", help="writes OUT.json, OUT.md")
    p.add_argument("--readme", help="a README to update between the table's markers")
    args = p.parse_args()

    seeds = [int(s) for s in args.seeds.split(",")]
    names = args.examples.split(",")
    unknown = set(names) - set(EXAMPLES)
    if unknown:
        p.error(f"unknown examples {sorted(unknown)}; known: {', '.join(EXAMPLES)}")
    steps = {n: EXAMPLES[n][0] for n in names}
    for s in args.steps:
        n, _, v = s.partition("=")
        if n not in steps:
            p.error(f"--steps {s}: no example {n!r} in this run")
        steps[n] = int(v)
    readme = Path(args.readme) if args.readme else None
    if readme is not None:
        text = readme.read_text()
        if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
            p.error(f"{readme} must hold one {BEGIN} line before one {END} line")

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rec = {"date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "machine": machine(),
           "command": " ".join([Path(sys.argv[0]).name] + sys.argv[1:]), "jobs": args.jobs,
           "eval_seeds": args.eval_seeds, "training_seeds": seeds,
           "record_path": str(out.with_suffix(".json"))}
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix="pherl-learning-") as work:
        jobs = [(n, s) for n in names for s in seeds]
        with ThreadPoolExecutor(args.jobs) as pool:
            results = list(pool.map(
                lambda j: run_one(j[0], j[1], steps[j[0]], args.eval_seeds, args.python, work), jobs))
    rec["wall_s"] = round(time.time() - t0, 1)
    rec["loadavg_after"] = list(os.getloadavg())
    versions = {}
    for r in results:
        versions.update(r["versions"])
    rec["versions"] = versions
    first = results[0]["eval_seeds"]
    rec["eval_seed_range"] = f"{first[0]}..{first[-1]}"
    rec["examples"] = {}
    for n in names:
        runs = [r for r in results if r["example"] in (n, n + "_bare_obs")]
        rec["examples"][n] = {"steps": steps[n], "unit": EXAMPLES[n][1],
                              "description": EXAMPLES[n][2], "summary": summarise(runs),
                              "runs": runs}
    md = table(rec)
    out.with_suffix(".json").write_text(json.dumps(rec, indent=1) + "\n")
    out.with_suffix(".md").write_text(
        "# Learning examples on held-out seeds\n\n"
        "Written by `examples/python/learning_table.py` (do not edit); the record beside it, "
        f"`{out.with_suffix('.json').name}`, holds every run's per-seed numbers.\n\n"
        f"Command: `{rec['command']}`\n\n{md}\n")
    if readme is not None:
        text = readme.read_text()
        a, b = text.index(BEGIN) + len(BEGIN), text.index(END)
        readme.write_text(text[:a] + "\n" + md + "\n" + text[b:])
    print(md)


if __name__ == "__main__":
    main()
