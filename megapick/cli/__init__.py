"""The ``megapick`` command line: one module per sub-command in :mod:`megapick.cli.commands`."""

from megapick.cli.app import build_parser, main

__all__ = ["build_parser", "main"]
