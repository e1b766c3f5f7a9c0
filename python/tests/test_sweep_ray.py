"""`pherl sweep` on a real Ray cluster: a head and a worker node started with `ray start`
on 127.0.0.1 (as a user would on two machines), an 8-cell sweep run on it through
`pherl sweep --ray` and on this machine with `pherl sweep`, and the two result tables
byte-identical. The cluster is stopped afterwards whatever happens. Also: an address
nobody answers at fails fast and clearly, and a killed cell is not half-stored.
"""

from __future__ import annotations

import os
import re
import secrets
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pherl import sweep as pherl_sweep

# `ray start` on Linux replaces a loopback --node-ip-address by the machine's outward IP
# (Ray's multi-machine default) and then binds every node there. Tests bind to loopback
# only, so the nodes are started with that replacement turned off: the head and the
# worker then listen on 127.0.0.1 alone and reach each other there.
RAY_START = (
    "import sys; import ray._private.services as s; "
    "s.resolve_ip_for_localhost = lambda host: host; "
    "from ray.scripts.scripts import main; sys.argv = ['ray'] + sys.argv[1:]; main()"
)

# The base config the Rust sweep tests use too (crates/pherl/tests/it/sweep.rs).
BASE = (Path(__file__).resolve().parents[2] / "crates/pherl/tests/it/data/sweep-base.yaml").read_text()

SWEEP = """\
base: base.yaml
axes:
  - {key: scenarios.*.scenario.pheromone.evaporation, name: evaporation, values: [0.25, 0.75]}
  - {key: scenarios.*.scenario.pheromone.diffusion, name: diffusion, values: [0.25, 0.75]}
  - {key: scenarios.intersection.scenario.pheromone.beta, name: beta, values: [0.5, 1.0]}
report: {metrics: [simulation_time, mean_travel_time, mean_waiting_time]}
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    # Authentication as the `ray_cluster` fixture set it in os.environ (token mode with a
    # token of its own), never left to whatever ~/.ray holds.
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    return subprocess.run(
        [sys.executable, "-c", RAY_START, *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _ray_stop() -> None:
    try:
        _ray("stop", "--force", timeout=60)
    except subprocess.TimeoutExpired:
        subprocess.run(["pkill", "-9", "-f", "ray::|raylet|gcs_server"], check=False)


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory):
    # Ray 2.59+ turns token authentication on for a head whenever ~/.ray/auth_token
    # exists (any earlier local `ray.init()`, e.g. RLlib's, writes one), but a joining
    # `ray start --address` does not then send it, and the worker is refused. The cluster
    # gets its own token, explicitly, for every process of the test (head, worker, the
    # clients and `pherl sweep --ray`), whatever the home directory holds.
    token = tmp_path_factory.mktemp("ray-auth") / "auth_token"
    token.write_text(secrets.token_hex(32))
    token.chmod(0o600)
    saved = {k: os.environ.get(k) for k in ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")}
    os.environ.pop("RAY_AUTH_TOKEN", None)
    os.environ["RAY_AUTH_MODE"] = "token"
    os.environ["RAY_AUTH_TOKEN_PATH"] = str(token)
    port = _free_port()
    address = f"127.0.0.1:{port}"
    common = ["--num-cpus", "1", "--object-store-memory", str(100 * 1024 * 1024), "--node-ip-address", "127.0.0.1"]
    try:
        head = _ray("start", "--head", "--port", str(port), "--include-dashboard", "false",
                    "--disable-usage-stats", *common)
        assert head.returncode == 0, head.stdout + head.stderr
        worker = _ray("start", "--address", address, *common)
        assert worker.returncode == 0, worker.stdout + worker.stderr
        yield address, _alive_nodes(address, 2)
    finally:
        _ray_stop()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


NODES = (
    "import os, sys, time; os.environ['RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER'] = '0'; import ray; "
    "ray.init(address=sys.argv[1], log_to_driver=False, logging_level='ERROR'); "
    "end = time.monotonic() + 60\n"
    "while True:\n"
    "    ids = sorted(n['NodeID'] for n in ray.nodes() if n['Alive'])\n"
    "    if len(ids) >= int(sys.argv[2]) or time.monotonic() > end: break\n"
    "    time.sleep(0.5)\n"
    "print(' '.join(ids))"
)


def _alive_nodes(address: str, want: int) -> list[str]:
    """The cluster's alive node ids, once `want` of them have registered (at most 60 s)."""
    r = subprocess.run([sys.executable, "-c", NODES, address, str(want)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    ids = r.stdout.split()
    assert len(ids) == want, f"the cluster has {len(ids)} node(s), not {want}: {r.stdout} {r.stderr}"
    return ids


def _write(dir: Path) -> Path:
    (dir / "base.yaml").write_text(BASE)
    f = dir / "sweep.yaml"
    f.write_text(SWEEP)
    return f


def test_a_sweep_on_a_two_node_ray_cluster_matches_the_local_run(tmp_path, ray_cluster, pherl_bin):
    address, cluster_nodes = ray_cluster
    f = _write(tmp_path)
    local, on_ray = tmp_path / "local", tmp_path / "ray"
    env = {**os.environ, "PHERL_PYTHON": sys.executable}
    r = subprocess.run([pherl_bin, "sweep", str(f), "--out", str(local)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([pherl_bin, "sweep", str(f), "--out", str(on_ray), "--ray", address],
                       capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    # Every cell ran as a task on a node of the two-node cluster (which node takes which
    # cell is Ray's to choose: both, or the head alone when the tasks are short).
    nodes = set(re.findall(r"on Ray node ([0-9a-f]+)", r.stdout))
    assert len(re.findall(r"on Ray node", r.stdout)) == 8, r.stdout
    assert nodes and nodes <= {n[:12] for n in cluster_nodes}, (nodes, cluster_nodes)
    for name in ["sweep.csv", "sweep.md", "plan.json"]:
        assert (on_ray / name).read_bytes() == (local / name).read_bytes(), name
    assert sorted(p.name for p in (on_ray / "plots").iterdir()) == sorted(p.name for p in (local / "plots").iterdir())
    cells = sorted(p.name for p in (local / "cells").iterdir())
    assert len(cells) == 8 and sorted(p.name for p in (on_ray / "cells").iterdir()) == cells
    for c in cells:
        for name in ["results.csv", "summary.csv", "config.yaml", "cell.json"]:
            assert (on_ray / "cells" / c / name).read_bytes() == (local / "cells" / c / name).read_bytes(), (c, name)
    # Rerun on Ray: nothing is submitted again.
    r = subprocess.run([pherl_bin, "sweep", str(f), "--out", str(on_ray), "--ray", address],
                       capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0 and "8 cells (0 computed now, 8 finished before)" in r.stdout, r.stdout + r.stderr


def test_an_address_nobody_answers_at_fails_fast_and_writes_nothing(tmp_path):
    f = _write(tmp_path)
    out = tmp_path / "out"
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "pherl.sweep", str(f), "--out", str(out), "--ray",
                        f"127.0.0.1:{_free_port()}"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert "no Ray cluster answers there" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert time.monotonic() - t0 < 30
    assert not out.exists()
    r = subprocess.run([sys.executable, "-m", "pherl.sweep", str(f), "--out", str(out), "--ray", "nowhere"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "give the head's HOST:PORT" in r.stderr, r.stderr


def test_a_cell_without_its_marker_is_not_stored(tmp_path):
    with pytest.raises(pherl_sweep.SweepError, match="did not finish"):
        pherl_sweep.store_cell(tmp_path, "abc", {"results.csv": b"x"})
    assert not (tmp_path / "cells" / "abc" / "cell.json").exists()


def test_without_ray_installed_the_error_says_what_to_install(tmp_path):
    f = _write(tmp_path)
    code = (
        "import sys; sys.modules['ray'] = None; from pherl.sweep import main; "
        f"sys.exit(main([{str(f)!r}, '--out', {str(tmp_path / 'out')!r}, '--ray', '127.0.0.1:1']))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert "--ray needs Ray, an optional dependency of pherl: pip install 'pherl[ray]'" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()
