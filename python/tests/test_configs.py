"""The configs the package ships (the repository's `configs/`): by name in `pherl.Env`,
their paths from `pherl.config_path`, every one of them shipped, unknown names."""

from __future__ import annotations

import pytest

import pherl
from pherl_cases import CONFIGS


def test_shipped_configs_by_name():
    # Every config of the repository is shipped (python/pherl/configs/ links each file).
    assert pherl.config_names() == sorted(p.stem for p in CONFIGS.glob("*.yaml"))
    assert {"highway", "intersection", "grid", "merge", "reproduce-quick"} <= set(pherl.config_names())
    p = pherl.config_path("highway")
    assert p.endswith("highway.yaml") and open(p).read().startswith("# Highway")
    assert pherl.Env("highway").config_yaml == pherl.Env(p).config_yaml
    assert pherl.Env("reproduce-quick", scenario="highway").kind == "highway"
    with pytest.raises(ValueError, match="no shipped config 'highwya'; the shipped configs are: .*highway"):
        pherl.config_path("highwya")
    with pytest.raises(pherl.ConfigError, match="config `highwya`: not a file, .*one of: .*highway"):
        pherl.Env("highwya")


def test_a_file_of_that_name_wins(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "highway").write_text("kind: grid\n")
    assert pherl.Env("highway").kind == "grid"
    assert pherl.VecEnv("intersection", copies=2).kind == "intersection"
