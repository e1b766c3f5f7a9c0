"""Fixtures: the `pherl` CLI (for the determinism tests against `pherl eval`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from pherl_cases import pherl_cli


@pytest.fixture(scope="session")
def pherl_bin():
    b = pherl_cli()
    if b is None:
        # scripts/test sets PHERL_BIN, so there this never skips.
        pytest.skip("no `pherl` binary: build it (cargo build -p pherl) or set PHERL_BIN")
    if not Path(b).is_file():
        pytest.fail(f"PHERL_BIN={b} does not exist")
    return b
