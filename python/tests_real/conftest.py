"""The real-library smoke tests' shared setup: python/tests on the path (its pherl_cases
holds the repository's configs and the small ones), and a local Ray for RLlib, bound to
127.0.0.1 with few CPUs. These tests run only in the venv of scripts/real-venv (torch,
SB3, sb3-contrib, RLlib), never skipped: scripts/test installs what they import."""

from __future__ import annotations

import os
import secrets
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

# Ray's settings, before any test module imports Ray (it reads them once): no usage
# stats, and token authentication with a token of this run, in the environment. Left
# unset, a local `ray.init` writes a token to ~/.ray/auth_token, and every later `ray
# start` on the machine (test_sweep_ray.py's cluster, a user's) then turns
# authentication on for its head while its workers have no token.
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
os.environ["RAY_AUTH_MODE"] = "token"
os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)


@pytest.fixture(scope="session")
def local_ray():
    """A Ray instance of this process alone (`address="local"`: never a cluster that
    another run's `ray start` left in /tmp/ray, as test_sweep_ray.py starts), 2 CPUs, no
    dashboard, every service on 127.0.0.1 (Ray would otherwise swap a loopback address
    for the machine's outward one, as python/tests/test_sweep_ray.py explains), shut
    down at the end."""
    import ray
    import ray._private.services as services

    services.resolve_ip_for_localhost = lambda host: host
    ray.init(
        address="local",
        num_cpus=2,
        include_dashboard=False,
        _node_ip_address="127.0.0.1",
        object_store_memory=200 * 1024 * 1024,
        log_to_driver=False,
    )
    try:
        yield ray
    finally:
        ray.shutdown()
