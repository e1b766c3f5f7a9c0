"""``python -m pherl ARGS...`` and the ``pherl`` console script: the ``pherl`` command
line, the same Rust entry point as the ``pherl`` binary (``pherl::run`` of
``crates/pherl``), compiled into the package's extension module."""

from __future__ import annotations

import signal
import sys


def main(argv=None):
    """Runs ``pherl ARGS...`` (``argv``: the arguments after the program name; default
    ``sys.argv[1:]``) and exits with its status."""
    from ._pherl import cli

    # The command runs in Rust without the GIL: Ctrl-C must stop it as it stops the
    # binary, not wait for a Python signal handler that only runs once it returns.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    args = sys.argv[1:] if argv is None else list(argv)
    sys.stdout.flush()
    sys.exit(cli(["pherl", *args]))


if __name__ == "__main__":
    main()
