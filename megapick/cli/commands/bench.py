"""``megapick bench NAME``: benchmarks (IK, MBM planning, timing, perception, fuzzed files, sweeps, faults)."""

from __future__ import annotations

import argparse
import importlib

HELP = "benchmarks: ik, mbm, timing, perception, build-order, fuzz, sweep, faults, determinism (tables + --json)"
BENCHES = ("ik", "mbm", "timing", "perception", "build_order", "fuzz", "sweep", "faults", "determinism")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bench", metavar="BENCH", required=True)
    for name in BENCHES:
        mod = importlib.import_module(f"megapick.eval.bench.{name}")
        p = sub.add_parser(name.replace("_", "-"), help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_bench_run=mod.run)


def run(args: argparse.Namespace) -> int:
    return int(args._bench_run(args) or 0)
