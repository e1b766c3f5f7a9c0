"""Fixtures: the `pherl` CLI (for the determinism tests against `pherl eval`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from pherl_cases import pherl_cli


@pytest.fixture(scope="session")
def pherl_bin():
    b = pherl_cli()
    if not Path(b).is_file():
        pytest.fail(f"PHERL_BIN={b} does not exist")
    return b
