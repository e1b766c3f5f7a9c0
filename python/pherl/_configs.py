"""The configs shipped inside the package (``pherl/configs/*.yaml``, the repository's
``configs/``), by name: ``pherl.config_path("highway")``, ``pherl.config_names()``, and
the name lookup behind ``pherl.Env("highway")``."""

from __future__ import annotations

import os

_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "configs")


def config_names():
    """The names of the shipped configs (``highway``, ``intersection``, ``grid``,
    ``merge``, ``reproduce-quick``, ...), sorted."""
    try:
        files = os.listdir(_DIR)
    except OSError:
        return []
    return sorted(f[: -len(".yaml")] for f in files if f.endswith(".yaml"))


def shipped_path(name):
    """The path of shipped config ``name``, or ``None`` if there is none by that name."""
    if not isinstance(name, str) or name not in config_names():
        return None
    return os.path.join(_DIR, name + ".yaml")


def config_path(name):
    """The path of the shipped config ``name`` (one of :func:`config_names`: the
    repository's ``configs/NAME.yaml``, inside the installed package). An unknown name
    raises ``ValueError`` listing the names."""
    if not isinstance(name, str):
        raise TypeError(f"name must be a str, got {type(name).__name__}")
    path = shipped_path(name)
    if path is None:
        raise ValueError(f"no shipped config {name!r}; the shipped configs are: {', '.join(config_names())}")
    return path
