"""The ``megapick`` command line: one module per sub-command in ``megapick/cli/commands/``.

Each command module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``. Heavy imports (pybullet, torch) happen inside ``run`` so
that ``megapick --help`` stays instant. Errors a user can cause are printed as
one line and exit with status 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from megapick.errors import MegapickError

# sub-command -> module in megapick.cli.commands
COMMANDS = {
    "list": "list_",
    "render": "render",
    "run": "run",
    "compare": "compare",
    "bench": "bench",
    "dataset": "dataset",
    "train-detector": "train_detector",
    "train-classifier": "train_classifier",
    "train-segmenter": "train_segmenter",
}


def _user_errors() -> tuple[type[BaseException], ...]:
    from perception.errors import PerceptionError
    from planning.errors import PlanningError

    return (MegapickError, PlanningError, PerceptionError)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="megapick", description="Vision-guided pick-and-place with a UR5 in pybullet."
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logs")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module in COMMANDS.items():
        mod = importlib.import_module(f"megapick.cli.commands.{module}")
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.debug else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except _user_errors() as exc:
        if args.debug:
            raise
        from megapick.console import print_error

        print_error(str(exc))
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
