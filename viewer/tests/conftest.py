"""Fixtures of the viewer's browser tests; they live in replay_helpers.py."""

from replay_helpers import browser, highway, intersection, page, pherl_bin  # noqa: F401
