"""Shared test data: the repository's configs, small configs for quick episodes, and
where the `pherl` CLI is (for the determinism tests against `pherl eval`). A module of
its own, not `conftest` (imported by name, that could be the viewer tests' conftest)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
SCENARIOS = {
    "highway": CONFIGS / "highway.yaml",
    "intersection": CONFIGS / "intersection.yaml",
    "grid": CONFIGS / "grid.yaml",
}

# Small configs for quick episodes (each a run config, as `pherl eval` reads them).
SMALL = {
    "highway": """
scenario:
  kind: highway
  max_agents: 30
  max_steps: 400
  demand: {vehicles: 30, depart_speed: 15}
""",
    "intersection": """
scenario:
  kind: intersection
  max_agents_per_flow: 12
  max_steps: 400
  demand: {vehicles_per_flow: 12, depart_speed: 15}
""",
    "grid": """
scenario:
  kind: grid
  max_agents_per_flow: 8
  max_steps: 400
  demand: {vehicles_per_flow: 8, depart_speed: 15}
""",
}


def pherl_cli() -> str:
    """The `pherl` binary of this checkout: $PHERL_BIN (scripts/test sets it), else
    target/debug/pherl (under $CARGO_TARGET_DIR when set), built with `cargo build -p
    pherl` first, so that the determinism tests always have the CLI they compare with
    (never a skip, never an unrelated `pherl` on PATH)."""
    env = os.environ.get("PHERL_BIN")
    if env:
        return env
    subprocess.run(["cargo", "build", "--quiet", "-p", "pherl"], cwd=ROOT, check=True)
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return str(target / "debug" / "pherl")
